//! logger-proc's refusals: each names the problem and exits 2 before
//! subscribing to anything, or 1 when no loop appears.

use std::process::Command;

use integration_tests::outcome;

fn logger(args: &[&str]) -> (Option<i32>, String) {
    outcome(Command::new(env!("CARGO_BIN_EXE_logger-proc")).args(args))
}

#[test]
fn bad_arguments_are_refused_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("x.csv");
    let csv = csv.to_str().unwrap();
    for (args, expect) in [
        (vec!["--prefix", "has space", "--out", csv], "prefix"),
        (
            // Under a file: the folder cannot be made (a missing one is).
            vec!["--out", "/dev/null/folder/x.csv"],
            "--out /dev/null/folder/x.csv: cannot create the folder /dev/null/folder",
        ),
        (vec!["--duration", "-1", "--out", csv], "--duration"),
        (vec!["--poll-ms", "0", "--out", csv], "--poll-ms"),
        (vec!["--core", "4096", "--out", csv], "core 4096"),
    ] {
        let (code, err) = logger(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}

#[test]
fn no_loop_on_the_prefix_is_an_error_naming_the_service() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("nobody-here-{}", std::process::id());
    let (code, err) = logger(&[
        "--prefix",
        &prefix,
        "--wait-for-loop",
        "0.2",
        "--out",
        dir.path().join("x.csv").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains(&format!("{prefix}/sensor")), "{err}");
}
