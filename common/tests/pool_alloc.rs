//! The pool of the loop processes' allocator: small blocks come from it once
//! armed, are reused, and never reach the system allocator; large ones do.

use common::alloc_count::{self, pool_allocations, system_allocations, CountingAllocator};
use libtest_mimic::{Arguments, Trial};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// A free of the system's block is a call into it too.
fn a_system_free_is_counted() {
    let big = std::hint::black_box(vec![1u8; 4096]);
    let before_free = system_allocations();
    drop(big);
    assert_eq!(
        system_allocations() - before_free,
        1,
        "a system free is counted"
    );
}

/// A block the loop thread handed to another thread goes to that
/// thread's free list when freed there, and serves its next small
/// allocation: a pool block, but not the loop's (std's new thread clones
/// its name so; pair.rs saw it as one block more than loans).
fn a_block_freed_by_another_thread_serves_that_thread() {
    let (pool, mine) = (pool_allocations(), alloc_count::loop_pool_allocations());
    let handed = Box::new([3u8; 13]);
    let served = std::thread::spawn(move || {
        drop(std::hint::black_box(handed));
        let own = std::hint::black_box(Box::new([4u8; 13]));
        own[0]
    })
    .join()
    .unwrap();
    assert_eq!(served, 4);
    // The loop thread's count has `handed` and the spawn's own blocks.
    let loop_served = alloc_count::loop_pool_allocations() - mine;
    assert_eq!(
        pool_allocations() - pool - loop_served,
        1,
        "the other thread's pool block is not the loop's ({loop_served} were)"
    );
}

fn armed_pool_serves_small_blocks_without_the_system_allocator() {
    let before_arm = system_allocations();
    drop(std::hint::black_box(Box::new([7u8; 32])));
    assert!(
        system_allocations() > before_arm,
        "unarmed: small blocks go to the system"
    );
    a_system_free_is_counted();

    assert_eq!(
        alloc_count::arm_pool(),
        alloc_count::BLOCKS + alloc_count::LARGE_BLOCKS
    );
    assert_eq!(alloc_count::arm_pool(), 0, "the pool is handed out once");

    let (sys, pool) = (system_allocations(), pool_allocations());
    let mut kept = Vec::with_capacity(100); // one system allocation (800 bytes)
    for i in 0..100u64 {
        let b = Box::new([i; 4]); // 32 bytes: pool
        assert_eq!(b[3], i);
        kept.push(b);
    }
    for _ in 0..10_000 {
        drop(std::hint::black_box(std::rc::Rc::new((1u64, 2u64, 3u64)))); // like iceoryx2's shared state
    }
    assert_eq!(
        system_allocations() - sys,
        1,
        "only the Vec's buffer went to the system"
    );
    assert_eq!(pool_allocations() - pool, 100 + 10_000);
    assert!(
        kept.iter().enumerate().all(|(i, b)| b[0] == i as u64),
        "blocks are not shared"
    );

    // grown out of the pool and back: contents survive, large goes to the system
    let mut v: Vec<u8> = Vec::with_capacity(16);
    v.extend(0..16);
    v.reserve(1000);
    assert_eq!(&v[..16], &(0..16).collect::<Vec<u8>>()[..]);
    // a zeroed pool block really is zero after reuse (LIFO: same block)
    drop(std::hint::black_box(vec![0xffu8; 48]));
    let z = std::hint::black_box(vec![0u8; 48]);
    assert!(z.iter().all(|&b| b == 0));

    // A port joining the loop: iceoryx2 0.10 allocates seven blocks of 73
    // to 182 bytes per publisher (peer_churn.rs). They come from the large
    // blocks, are given back when the port leaves, and so a hundred joins
    // and leaves cost the system allocator nothing.
    let sys = system_allocations();
    for join in 0..100usize {
        let connection: Vec<Box<[u8]>> = [132usize, 73, 73, 73, 73, 73, 182]
            .iter()
            .map(|&n| vec![join as u8; n].into_boxed_slice())
            .collect::<Vec<_>>();
        assert!(connection
            .iter()
            .all(|b| b.iter().all(|&x| x == join as u8)));
        drop(std::hint::black_box(connection));
    }
    assert_eq!(
        system_allocations() - sys,
        0,
        "joins reached the system allocator"
    );
    // The large blocks run out after LARGE_BLOCKS held at once; past
    // 256 bytes it is the system's.
    let sys = system_allocations();
    let held: Vec<Box<[u8; 200]>> = (0..alloc_count::LARGE_BLOCKS + 3)
        .map(|_| Box::new([1u8; 200]))
        .collect();
    let big = std::hint::black_box(vec![0u8; 257]);
    // the Vec of boxes itself (system), three boxes past the pool, the 257 bytes
    assert_eq!(system_allocations() - sys, 1 + 3 + 1);
    drop((held, big));

    // The loop thread's count leaves out the process's other threads (a
    // writer, a sampler) and keeps its own.
    let (sys, mine) = (system_allocations(), alloc_count::loop_system_allocations());
    std::thread::spawn(|| drop(std::hint::black_box(vec![1u8; 4096])))
        .join()
        .unwrap();
    let after_thread = alloc_count::loop_system_allocations();
    assert!(system_allocations() > sys, "the other thread allocated");
    drop(std::hint::black_box(vec![2u8; 4096]));
    assert_eq!(
        (
            after_thread - mine,
            alloc_count::loop_system_allocations() - mine
        ),
        (0, 2),
        "only the loop thread's own allocation and free are the loop's"
    );
    a_block_freed_by_another_thread_serves_that_thread();
}

/// The counters are process-wide, so the proof runs on this, the main,
/// thread with no harness thread beside it (`harness = false`): libtest's
/// thread books the test it started while the test already runs, 4 calls
/// into the allocator inside a stretch that makes none (8 of 300 runs of
/// blackbox_alloc under load on the 2-core VM).
fn main() -> std::process::ExitCode {
    let mut args = Arguments::from_args();
    args.test_threads = Some(1);
    let proofs = vec![Trial::test(
        "armed_pool_serves_small_blocks_without_the_system_allocator",
        || {
            armed_pool_serves_small_blocks_without_the_system_allocator();
            Ok(())
        },
    )];
    libtest_mimic::run(&args, proofs).exit_code()
}
