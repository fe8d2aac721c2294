//! plant-proc refuses bad arguments before anything starts.

use std::process::Command;

use integration_tests::outcome;

fn run(args: &[&str]) -> (Option<i32>, String) {
    outcome(Command::new(env!("CARGO_BIN_EXE_plant-proc")).args(args))
}

#[test]
fn bad_arguments_exit_2_naming_the_value() {
    integration_tests::assert_refused(
        env!("CARGO_BIN_EXE_plant-proc"),
        &[
            (&["--rate", "0"], "sim.rate"),
            (&["--budget-us", "5000"], "--budget-us"),
            (&["--budget-us", "-1"], "--budget-us"),
            (&["--core", "4096"], "core 4096"),
            (&["--wait", "poll"], "poll"),
            (
                &["--out", "/dev/null/dir"],
                "--out /dev/null/dir: cannot create the folder",
            ),
            (&["--prefix", "bad prefix"], "prefix"),
            (&["--safe-damping", "-1"], "--safe-damping"),
            (&["--safe-damping", "NaN"], "--safe-damping"),
            (&["--resume-after", "0"], "--resume-after"),
            (&["--safe-torque", "brake"], "brake"),
        ],
    );
}

#[test]
fn no_controller_is_a_clear_error_not_a_hang() {
    let prefix = format!("lonely-plant-{}", std::process::id());
    let (code, err) = run(&[
        "--prefix",
        &prefix,
        "--wait-for-controller",
        "0.2",
        "--duration",
        "1",
    ]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("no controller") && err.contains(&prefix),
        "{err}"
    );
}

#[test]
fn a_spec_file_is_checked_and_never_mixed_with_the_flags_it_replaces() {
    integration_tests::assert_spec_files_are_checked(env!("CARGO_BIN_EXE_plant-proc"));
}
