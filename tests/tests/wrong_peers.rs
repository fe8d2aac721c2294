//! A second plant on a prefix that already has one is refused, naming the
//! service and why, instead of two plants fighting over the loop.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().unwrap().parent().unwrap().join(name);
    assert!(
        path.is_file(),
        "{} missing: build with cargo build --workspace",
        path.display()
    );
    path
}

#[test]
fn a_second_plant_on_the_same_prefix_is_refused() {
    let prefix = format!("test-two-plants-{}", std::process::id());
    let first = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &prefix,
            "--wait-for-controller",
            "5",
            "--core",
            "none",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let the first one create its publishers.
    std::thread::sleep(Duration::from_millis(500));
    let second = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &prefix,
            "--wait-for-controller",
            "1",
            "--core",
            "none",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("service '{prefix}/sensor'"))
            && err.contains("another process already publishing"),
        "{err}"
    );
    // The first one is unharmed: it still waits for its controller, then
    // says so by name.
    let first = first.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&first.stderr);
    assert_eq!(first.status.code(), Some(1), "{err}");
    assert!(err.contains("no controller on prefix"), "{err}");
}
