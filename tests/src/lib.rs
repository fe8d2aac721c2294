//! Multi-process and command-line integration tests live in `tests/`; this
//! library holds what they share.

use std::path::PathBuf;

/// A workspace binary beside the running test:
/// target/<profile>/deps/this-test -> target/<profile>/<name>.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("tests run from target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} missing: build with cargo build --workspace",
        path.display()
    );
    path
}
