//! controller-proc refuses bad arguments and reports a missing plant.

use std::process::Command;

use integration_tests::outcome;

fn run(args: &[&str]) -> (Option<i32>, String) {
    outcome(Command::new(env!("CARGO_BIN_EXE_controller-proc")).args(args))
}

#[test]
fn bad_arguments_exit_2_naming_the_value() {
    integration_tests::assert_refused(
        env!("CARGO_BIN_EXE_controller-proc"),
        &[
            (&["--ko", "-1"], "observer.k"),
            (&["--core", "4096"], "core 4096"),
            (&["--wait-for-plant", "0"], "--wait-for-plant"),
            (&["--wait", "sleepy"], "sleepy"),
        ],
    );
}

#[test]
fn no_plant_is_a_clear_error_not_a_hang() {
    let prefix = format!("lonely-controller-{}", std::process::id());
    let (code, err) = run(&["--prefix", &prefix, "--wait-for-plant", "0.3"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no plant") && err.contains(&prefix), "{err}");
}

#[test]
fn a_spec_file_is_checked_and_never_mixed_with_the_flags_it_replaces() {
    integration_tests::assert_spec_files_are_checked(env!("CARGO_BIN_EXE_controller-proc"));
}
