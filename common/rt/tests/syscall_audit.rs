//! The audit on a real thread: what it catches is what the thread called,
//! each call still does what it did, and nothing is caught once disarmed.

use flexjoint_rt::syscall_audit::{self, AuditError};

#[test]
fn the_audit_catches_each_call_of_its_thread_and_lets_it_run() {
    syscall_audit::install().expect("syscall user dispatch on this kernel");
    assert_eq!(syscall_audit::install(), Err(AuditError::Installed));
    let dir = std::env::temp_dir();
    let (go, wait) = std::sync::mpsc::channel::<()>();
    let (done, finished) = std::sync::mpsc::channel::<()>();
    let other = std::thread::spawn(move || {
        wait.recv().unwrap();
        // SAFETY: getppid has no preconditions.
        unsafe { libc::getppid() };
        done.send(()).unwrap();
    });
    syscall_audit::arm();
    // SAFETY: getpid has no preconditions.
    let pid = unsafe { libc::getpid() };
    let meta = std::fs::metadata(&dir);
    // SAFETY: a valid timespec for nanosleep.
    let slept = unsafe {
        libc::nanosleep(
            &libc::timespec {
                tv_sec: 0,
                tv_nsec: 1000,
            },
            std::ptr::null_mut(),
        )
    };
    // Another thread's call while armed is not this thread's.
    go.send(()).unwrap();
    finished.recv().unwrap();
    syscall_audit::disarm();
    other.join().unwrap();
    let after = unsafe { libc::getppid() };
    let log = syscall_audit::log().unwrap();
    // The calls' results came back through the handler.
    assert_eq!(pid as u32, std::process::id());
    assert!(meta.unwrap().is_dir());
    assert_eq!(slept, 0);
    assert!(after > 0);
    let names: Vec<String> = log
        .calls
        .iter()
        .map(|c| syscall_audit::name(c.nr))
        .collect();
    assert_eq!(
        names.first().map(String::as_str),
        Some("getpid"),
        "{names:?}"
    );
    assert!(
        names.iter().any(|n| n == "statx" || n == "newfstatat"),
        "metadata's stat is caught: {names:?}"
    );
    // glibc's nanosleep is clock_nanosleep.
    assert!(names.iter().any(|n| n == "clock_nanosleep"), "{names:?}");
    assert!(
        !names.iter().any(|n| n == "getppid"),
        "another thread's, or after disarm: {names:?}"
    );
    assert!(log.calls.windows(2).all(|w| w[0].t_ns <= w[1].t_ns));
    assert_eq!((log.dropped, log.gave_up), (0, None));
}
