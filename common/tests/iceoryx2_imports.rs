//! iceoryx2 is imported by `flexjoint-wire` alone (and the tests): every
//! other crate names its types through `common::channel` and
//! `common::observe`, so that the wire's QoS, names and errors stay in one
//! place. Read from the sources, as `layers.rs` reads the crates from
//! cargo. There are no exceptions: what measures iceoryx2 itself
//! (`flexjoint-measure`'s ping-pong and request-response) opens its ports
//! through `channel` too, and `bench clean` / `bench link-ready` read the
//! machine's nodes and the links through `census` and `link`.

use std::path::{Path, PathBuf};

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Whether a line of code (not a comment) names the iceoryx2 crate.
fn imports_iceoryx2(source: &str) -> Option<usize> {
    source.lines().position(|line| {
        let code = line.split("//").next().unwrap_or("");
        code.contains("iceoryx2::") || code.trim_start().starts_with("use iceoryx2")
    })
}

#[test]
fn only_the_wire_crate_imports_iceoryx2() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let crates = [
        "common/src",
        "common/control/src",
        "common/rt/src",
        "common/report/src",
        "common/runtime/src",
        "common/recording/src",
        "plant-proc/src",
        "controller-proc/src",
        "logger-proc/src",
        "launch/src",
        "measure/src",
        "bench/src",
    ];
    let mut files = Vec::new();
    for c in crates {
        sources(&root.join(c), &mut files);
    }
    assert!(files.len() > 100, "the sources were read: {}", files.len());
    let mut found = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&root).unwrap().display().to_string();
        if let Some(line) = imports_iceoryx2(&std::fs::read_to_string(f).unwrap()) {
            found.push((rel, line + 1));
        }
    }
    assert!(
        found.is_empty(),
        "iceoryx2 imported outside flexjoint-wire (use common::channel, common::observe, common::census or common::link): {found:?}"
    );
}

#[test]
fn the_check_sees_an_import_and_not_a_comment() {
    assert_eq!(imports_iceoryx2("use iceoryx2::prelude::*;\n"), Some(0));
    assert_eq!(
        imports_iceoryx2("fn f(n: iceoryx2::node::Node<Ipc>) {}"),
        Some(0)
    );
    assert_eq!(
        imports_iceoryx2("// iceoryx2::prelude in a comment\n"),
        None
    );
    assert_eq!(imports_iceoryx2("//! through an iceoryx2 link\n"), None);
}
