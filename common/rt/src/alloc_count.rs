//! The loop processes' global allocator: it counts every allocation, and
//! serves small blocks from a pre-faulted pool once a thread has armed it.
//!
//! Why a pool: iceoryx2 0.10 heap-allocates a small shared state per loaned
//! sample (`tests/ipc_alloc.rs`), so every publish allocates, and seven
//! blocks of up to 182 bytes per publisher whenever a port joins the loop
//! (a logger restarted, an observer attached: `Publisher::send` sets up the
//! new connection in the cycle). Once the loop thread has armed the pool,
//! such blocks come from thread-local free lists of memory touched up
//! front, 64-byte and 256-byte blocks: O(1), no lock, no syscall, no page
//! fault. The join's shared-memory syscalls (open, map) stay in that one
//! cycle: iceoryx2 has no way to connect a port off the sending thread.
//!
//! ```text
//! #[global_allocator]
//! static ALLOC: common::alloc_count::CountingAllocator = common::alloc_count::CountingAllocator;
//! // on the loop thread, before it opens its ports (iceoryx2 connects to
//! // the peers already there as they open, and frees that connection in
//! // the cycle if the peer leaves):
//! common::alloc_count::arm_pool();
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// Largest size and alignment the small blocks serve.
pub const BLOCK: usize = 64;
/// Small blocks in the pool (256 KiB).
pub const BLOCKS: usize = 4096;
/// Largest size and alignment the large blocks serve: what iceoryx2 0.10
/// allocates when a port joins the loop (`Sender::create` sets up a
/// connection inside `send`, seven blocks of 73 to 182 bytes each;
/// `tests/tests/peer_churn.rs`).
pub const LARGE_BLOCK: usize = 256;
/// Large blocks in the pool (256 KiB): about 140 joins held at once.
pub const LARGE_BLOCKS: usize = 1024;

#[repr(C, align(64))]
struct Block(UnsafeCell<[u8; BLOCK]>);

#[repr(C, align(256))]
struct LargeBlock(UnsafeCell<[u8; LARGE_BLOCK]>);

struct Pool([Block; BLOCKS]);
struct LargePool([LargeBlock; LARGE_BLOCKS]);

// SAFETY: each block is owned by exactly one free list or one caller at a time.
unsafe impl Sync for Pool {}
// SAFETY: as for Pool.
unsafe impl Sync for LargePool {}

static POOL: Pool = Pool([const { Block(UnsafeCell::new([0; BLOCK])) }; BLOCKS]);
static LARGE_POOL: LargePool =
    LargePool([const { LargeBlock(UnsafeCell::new([0; LARGE_BLOCK])) }; LARGE_BLOCKS]);
static POOL_ARMED: AtomicBool = AtomicBool::new(false);
static SYSTEM_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static POOL_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

static LOOP_SYSTEM_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static LOOP_POOL_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Heads of this thread's free lists, small and large; each free block
    /// holds the next pointer.
    static FREE: [Cell<*mut u8>; 2] = const { [Cell::new(std::ptr::null_mut()), Cell::new(std::ptr::null_mut())] };
    /// This thread runs the cycle (it armed the pool): its allocations are
    /// counted apart from those of the process's non-real-time threads
    /// (the flight recorder's writer, the steal sampler).
    static LOOP_THREAD: Cell<bool> = const { Cell::new(false) };
}

#[inline(always)]
fn on_loop_thread() -> bool {
    LOOP_THREAD.try_with(Cell::get).unwrap_or(false)
}

#[inline(always)]
fn count_system() {
    SYSTEM_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    if on_loop_thread() {
        LOOP_SYSTEM_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

/// The size class a pool block belongs to (0 small, 1 large), if it is one.
fn class_of(ptr: *mut u8) -> Option<usize> {
    let p = ptr as usize;
    let small = POOL.0.as_ptr() as usize;
    let large = LARGE_POOL.0.as_ptr() as usize;
    if p >= small && p < small + BLOCKS * BLOCK {
        Some(0)
    } else if p >= large && p < large + LARGE_BLOCKS * LARGE_BLOCK {
        Some(1)
    } else {
        None
    }
}

/// The smallest size class that serves `layout`, if one does.
fn class_for(layout: &Layout) -> Option<usize> {
    let need = layout.size().max(layout.align());
    if need <= BLOCK {
        Some(0)
    } else if need <= LARGE_BLOCK {
        Some(1)
    } else {
        None
    }
}

fn pop(class: usize) -> Option<*mut u8> {
    FREE.try_with(|heads| {
        let head = &heads[class];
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

fn push(class: usize, p: *mut u8) {
    // A block freed after this thread's locals are gone is leaked: harmless.
    let _ = FREE.try_with(|heads| {
        let head = &heads[class];
        // SAFETY: p is a pool block no one else holds.
        unsafe { *(p as *mut *mut u8) = head.get() };
        head.set(p);
    });
}

/// A pool block for `layout`, counted, if one fits and is free. A large
/// request never takes a small block, and a small one falls back to a
/// large block only when the small ones run out.
#[inline]
fn pool_block(layout: &Layout) -> Option<*mut u8> {
    let class = class_for(layout)?;
    let p = pop(class).or_else(|| if class == 0 { pop(1) } else { None })?;
    POOL_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    // Another thread is served too once it frees a block the loop thread
    // handed it (a block goes to the free list of the thread that frees
    // it): std's new thread cloning its name, say. Not the cycle's.
    if on_loop_thread() {
        LOOP_POOL_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
    Some(p)
}

/// Hands the whole pool to the calling thread, touching every block now so
/// that the cycle never faults a page in. Returns the blocks handed over,
/// small and large (0 if some thread armed it already).
pub fn arm_pool() -> usize {
    let _ = LOOP_THREAD.try_with(|l| l.set(true));
    if POOL_ARMED.swap(true, Ordering::AcqRel) {
        return 0;
    }
    for block in POOL.0.iter() {
        push(0, block.0.get() as *mut u8);
    }
    for block in LARGE_POOL.0.iter() {
        push(1, block.0.get() as *mut u8);
    }
    BLOCKS + LARGE_BLOCKS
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
        if let Some(class) = class_of(ptr) {
            let new_layout = Layout::from_size_align_unchecked(new_size, layout.align());
            let new = self.alloc(new_layout);
            if !new.is_null() {
                std::ptr::copy_nonoverlapping(ptr, new, layout.size().min(new_size));
                push(class, ptr);
            }
            return new;
        }
        count_system();
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if let Some(class) = class_of(ptr) {
            push(class, ptr);
        } else {
            // A free is a call into the system allocator too: glibc's free
            // takes arena locks and may trim the heap (a syscall).
            count_system();
            System.dealloc(ptr, layout)
        }
    }
}

/// Calls into the allocator so far in this process, all threads: the
/// system's (frees included) and the pool's blocks served.
pub fn allocations() -> u64 {
    system_allocations() + pool_allocations()
}

/// Calls into the system allocator so far (allocations, reallocations
/// and frees alike).
pub fn system_allocations() -> u64 {
    SYSTEM_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Calls into the system allocator so far from the thread(s) that armed
/// the pool: the cycle's.
pub fn loop_system_allocations() -> u64 {
    LOOP_SYSTEM_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Blocks served from the pre-faulted pool so far, all threads.
pub fn pool_allocations() -> u64 {
    POOL_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Of those, the blocks served to the thread(s) that armed the pool.
pub fn loop_pool_allocations() -> u64 {
    LOOP_POOL_ALLOCATIONS.load(Ordering::Relaxed)
}

/// Both counters at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AllocCount {
    /// Calls into the system allocator, all threads.
    pub system: u64,
    /// Of those, the calls from the loop thread (the one that armed the pool).
    pub loop_thread: u64,
    /// Blocks served by the pool, all threads.
    pub pool: u64,
    /// Of those, the blocks served to the loop thread.
    pub loop_pool: u64,
}

impl AllocCount {
    pub fn now() -> Self {
        Self {
            system: system_allocations(),
            loop_thread: loop_system_allocations(),
            pool: pool_allocations(),
            loop_pool: loop_pool_allocations(),
        }
    }

    /// What was allocated since `self` was taken.
    pub fn since(&self) -> Self {
        let now = Self::now();
        Self {
            system: now.system - self.system,
            loop_thread: now.loop_thread - self.loop_thread,
            pool: now.pool - self.pool,
            loop_pool: now.loop_pool - self.loop_pool,
        }
    }
}

/// The proofs' allocator: counts the calls into the allocator
/// (allocations, reallocations and frees) of the threads that armed it,
/// and only while they do ([`count_in`]); everything else goes to the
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
        count_armed();
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_armed();
        System.realloc(ptr, layout, new_size)
    }
}

/// The allocations, reallocations and frees this thread made inside `f`,
/// as [`ThreadCounting`] counts them: 0 unless it is the global allocator.
pub fn count_in(f: impl FnOnce()) -> usize {
    let before = ARMED_ALLOCATIONS.with(Cell::get);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ARMED_ALLOCATIONS.with(Cell::get) - before
}
