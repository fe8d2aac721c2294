//! The loop processes' global allocator: it counts every allocation, and
//! serves small blocks from a pre-faulted pool once a thread has armed it.
//!
//! Why a pool: iceoryx2 0.10 heap-allocates a small shared state per loaned
//! sample (`tests/ipc_alloc.rs`), so every publish allocates. Once the loop
//! thread has armed the pool, such blocks come from a thread-local free list
//! of memory touched up front: O(1), no lock, no syscall, no page fault.
//!
//! ```text
//! #[global_allocator]
//! static ALLOC: common::alloc_count::CountingAllocator = common::alloc_count::CountingAllocator;
//! // ... set up, then, on the loop thread, just before the first cycle:
//! common::alloc_count::arm_pool();
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Largest size and alignment the pool serves.
pub const BLOCK: usize = 64;
/// Blocks in the pool (256 KiB).
pub const BLOCKS: usize = 4096;

#[repr(C, align(64))]
struct Block(UnsafeCell<[u8; BLOCK]>);

struct Pool([Block; BLOCKS]);

// SAFETY: each block is owned by exactly one free list or one caller at a time.
unsafe impl Sync for Pool {}

static POOL: Pool = Pool([const { Block(UnsafeCell::new([0; BLOCK])) }; BLOCKS]);
static POOL_ARMED: AtomicBool = AtomicBool::new(false);
static SYSTEM_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static POOL_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

static LOOP_SYSTEM_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Head of this thread's free list; each free block holds the next pointer.
    static FREE: Cell<*mut u8> = const { Cell::new(std::ptr::null_mut()) };
    /// This thread runs the cycle (it armed the pool): its allocations are
    /// counted apart from those of the process's non-real-time threads
    /// (the flight recorder's writer, the steal sampler).
    static LOOP_THREAD: Cell<bool> = const { Cell::new(false) };
}

#[inline(always)]
fn count_system() {
    SYSTEM_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    if LOOP_THREAD.try_with(Cell::get).unwrap_or(false) {
        LOOP_SYSTEM_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

fn in_pool(ptr: *mut u8) -> bool {
    let start = POOL.0.as_ptr() as usize;
    let p = ptr as usize;
    p >= start && p < start + BLOCKS * BLOCK
}

fn fits(layout: &Layout) -> bool {
    layout.size() <= BLOCK && layout.align() <= BLOCK
}

fn pop() -> Option<*mut u8> {
    FREE.try_with(|head| {
        let p = head.get();
        if p.is_null() {
            return None;
        }
        // SAFETY: p is a free pool block; its first word is the next pointer.
        head.set(unsafe { *(p as *mut *mut u8) });
        Some(p)
    })
    .ok()
    .flatten()
}

fn push(p: *mut u8) {
    // A block freed after this thread's locals are gone is leaked: harmless.
    let _ = FREE.try_with(|head| {
        // SAFETY: p is a pool block no one else holds.
        unsafe { *(p as *mut *mut u8) = head.get() };
        head.set(p);
    });
}

/// A pool block for `layout`, counted, if it fits and one is free.
#[inline]
fn pool_block(layout: &Layout) -> Option<*mut u8> {
    if !fits(layout) {
        return None;
    }
    let p = pop()?;
    POOL_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    Some(p)
}

/// Hands the whole pool to the calling thread, touching every block now so
/// that the cycle never faults a page in. Returns the blocks handed over
/// (0 if some thread armed it already).
pub fn arm_pool() -> usize {
    let _ = LOOP_THREAD.try_with(|l| l.set(true));
    if POOL_ARMED.swap(true, Ordering::AcqRel) {
        return 0;
    }
    for block in POOL.0.iter() {
        push(block.0.get() as *mut u8);
    }
    BLOCKS
}

/// The system allocator, plus a counter, plus the small-block pool.
pub struct CountingAllocator;

// SAFETY: pool blocks are BLOCK-aligned and BLOCK long, handed out to one
// owner at a time; everything else goes to the system allocator unchanged.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if let Some(p) = pool_block(&layout) {
            return p;
        }
        count_system();
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if let Some(p) = pool_block(&layout) {
            p.write_bytes(0, layout.size());
            return p;
        }
        count_system();
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if in_pool(ptr) {
            let new_layout = Layout::from_size_align_unchecked(new_size, layout.align());
            let new = self.alloc(new_layout);
            if !new.is_null() {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                push(ptr);
            }
            return new;
        }
        count_system();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if in_pool(ptr) {
            push(ptr);
        } else {
            System.dealloc(ptr, layout)
        }
    }
}

/// Allocations so far in this process, all threads, pool and system.
pub fn allocations() -> u64 {
    system_allocations() + pool_allocations()
}

/// Calls into the system allocator so far.
pub fn system_allocations() -> u64 {
    SYSTEM_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Calls into the system allocator so far from the thread(s) that armed
/// the pool: the cycle's.
pub fn loop_system_allocations() -> u64 {
    LOOP_SYSTEM_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Blocks served from the pre-faulted pool so far.
pub fn pool_allocations() -> u64 {
    POOL_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Both counters at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AllocCount {
    /// Calls into the system allocator, all threads.
    pub system: u64,
    /// Of those, the calls from the loop thread (the one that armed the pool).
    pub loop_thread: u64,
    /// Blocks served by the pool.
    pub pool: u64,
}

impl AllocCount {
    pub fn now() -> Self {
        Self {
            system: system_allocations(),
            loop_thread: loop_system_allocations(),
            pool: pool_allocations(),
        }
    }

    /// What was allocated since `self` was taken.
    pub fn since(&self) -> Self {
        let now = Self::now();
        Self {
            system: now.system - self.system,
            loop_thread: now.loop_thread - self.loop_thread,
            pool: now.pool - self.pool,
        }
    }
}

/// The proofs' allocator: counts the allocations of the threads that armed
/// it, and only while they do ([`count_in`]); everything else goes to the
/// system allocator untouched. Per thread, so that tests running in
/// parallel threads never count each other's allocations. The loop
/// processes use [`CountingAllocator`] instead (process-wide, with the pool).
///
/// ```text
/// #[global_allocator]
/// static ALLOC: flexjoint_rt::alloc_count::ThreadCounting = flexjoint_rt::alloc_count::ThreadCounting;
///
/// let n = flexjoint_rt::alloc_count::count_in(|| { /* the cycle */ });
/// assert_eq!(n, 0);
/// ```
pub struct ThreadCounting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ARMED_ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_armed() {
    // try_with: a thread's locals may be gone while it exits.
    let _ = ARMED.try_with(|a| {
        if a.get() {
            ARMED_ALLOCATIONS.with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is forwarded to System as it came.
unsafe impl GlobalAlloc for ThreadCounting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_armed();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_armed();
        System.realloc(ptr, layout, new_size)
    }
}

/// The allocations (and reallocations) this thread made inside `f`, as
/// [`ThreadCounting`] counts them: 0 unless it is the global allocator.
pub fn count_in(f: impl FnOnce()) -> usize {
    let before = ARMED_ALLOCATIONS.with(Cell::get);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ARMED_ALLOCATIONS.with(Cell::get) - before
}
