//! Which transport operations of the cycle allocate: each is counted alone.
//! (The test owns its prefix, so it may run beside any other.)

use common::alloc_count::{allocations, CountingAllocator};
use common::channel::{self, Kind, ServiceNames};
use common::msg::SensorSample;
use libtest_mimic::{Arguments, Trial};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// Calls into the allocator (allocations and frees) inside `f`.
fn count(f: impl FnOnce()) -> u64 {
    let a = allocations();
    f();
    allocations() - a
}

fn transport_allocates_only_iceoryx2s_one_shared_state_per_loan() {
    let prefix = format!("alloc-test-{}", std::process::id());
    let names = ServiceNames::new(&prefix).unwrap();
    let node = channel::node("alloc-test").unwrap();
    let svc = channel::pubsub::<SensorSample>(&node, &names.sensor, Kind::Loop).unwrap();
    let publisher = channel::publisher(&svc).unwrap();
    let subscriber = channel::subscriber(&svc, 1).unwrap();
    let notifier = channel::notifier(&node, &names.sensor_event).unwrap();
    let listener = channel::listener(&node, &names.sensor_event).unwrap();
    // warm up: first sends establish connections
    for _ in 0..10 {
        publisher
            .loan_uninit()
            .unwrap()
            .write_payload(SensorSample::default())
            .send()
            .unwrap();
        let _ = subscriber.receive().unwrap();
        notifier.notify().unwrap();
        listener.try_wait(|_| {}).unwrap();
    }
    let mut report = Vec::new();
    for _ in 0..100 {
        let loan = count(|| drop(publisher.loan_uninit().unwrap()));
        let send = {
            let s = publisher.loan_uninit().unwrap();
            count(|| {
                s.write_payload(SensorSample::default()).send().unwrap();
            })
        };
        let recv = count(|| drop(subscriber.receive().unwrap()));
        let empty = count(|| drop(subscriber.receive().unwrap()));
        let notify = count(|| notifier.notify().map(drop).unwrap());
        let wait = count(|| listener.try_wait(|_| {}).map(drop).unwrap());
        report.push((loan, send, recv, empty, notify, wait));
    }
    // iceoryx2 0.10 heap-allocates one small shared state (an Rc) per loan
    // (ChunkMutSharedState::new) and frees it when the sample is sent or
    // dropped: a loan dropped unsent is two calls into the allocator, a
    // send one (the free); everything else is allocation-free. The loop
    // processes serve that block from their pre-faulted pool
    // (`common::alloc_count`), frees included. If upstream removes the
    // allocation this test fails, and the pool can go.
    for (i, r) in report.iter().enumerate() {
        assert_eq!(
            r.0, 2,
            "iteration {i}: a loan and its drop made {} calls",
            r.0
        );
        assert_eq!(
            r.1, 1,
            "iteration {i}: a send made {} calls (its free)",
            r.1
        );
        assert_eq!(
            (r.2, r.3, r.4, r.5),
            (0, 0, 0, 0),
            "iteration {i}: (receive, receive-empty, notify, try_wait) = {r:?}"
        );
    }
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
        "transport_allocates_only_iceoryx2s_one_shared_state_per_loan",
        || {
            transport_allocates_only_iceoryx2s_one_shared_state_per_loan();
            Ok(())
        },
    )];
    libtest_mimic::run(&args, proofs).exit_code()
}
