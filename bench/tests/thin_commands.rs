//! The commands are thin: no module under `bench/src/commands/` reaches
//! into another command (`crate::commands::x`, or a `super::` that climbs
//! out of its own command). What two commands share lives in a library
//! (`flexjoint-launch`, `flexjoint-measure`, `flexjoint-study`, `common`)
//! or in one of bench's own shared modules (`render`, `watch`, `point`,
//! `workers`). Read from the sources, as `common/tests/layers.rs` reads
//! the crates from cargo.

use std::path::{Path, PathBuf};

/// One reach into another command: the file, its line, what it named.
#[derive(Debug, PartialEq, Eq)]
struct Reach {
    file: String,
    line: usize,
    path: String,
}

/// The module path of a file under `commands/`: `pair/live.rs` is
/// `[pair, live]`, `pair/mod.rs` and `pair.rs` are `[pair]`.
fn module_of(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// Every path in `source` (the file `rel` under `commands/`) that leaves
/// its command. An inline `mod tests {` adds a level for the lines after
/// it (test modules close their file here).
fn reaches(rel: &Path, source: &str) -> Vec<Reach> {
    let module = module_of(rel);
    let command = module[0].clone();
    let mut depth = module.len();
    let mut found = Vec::new();
    for (i, line) in source.lines().enumerate() {
        let code = line.split("//").next().unwrap_or("");
        if code.trim_start().starts_with("mod ") && code.trim_end().ends_with('{') {
            depth += 1;
        }
        let mut rest = code;
        while let Some(at) = rest.find("crate::commands::") {
            let named = rest[at + "crate::commands::".len()..]
                .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                .next()
                .unwrap_or("");
            if named != command {
                found.push(Reach {
                    file: rel.display().to_string(),
                    line: i + 1,
                    path: format!("crate::commands::{named}"),
                });
            }
            rest = &rest[at + 1..];
        }
        let mut rest = code;
        while let Some(at) = rest.find("super::") {
            let chained = rest[..at].ends_with("super::");
            let mut ups = 0;
            let mut tail = &rest[at..];
            while let Some(t) = tail.strip_prefix("super::") {
                ups += 1;
                tail = t;
            }
            if !chained && ups >= depth {
                found.push(Reach {
                    file: rel.display().to_string(),
                    line: i + 1,
                    path: "super::".repeat(ups),
                });
            }
            rest = &rest[at + "super::".len()..];
        }
    }
    found
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("commands/ is readable") {
        let path = entry.expect("an entry").path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_command_reaches_into_another() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/commands");
    let mut files = Vec::new();
    sources(&root, &mut files);
    // commands/mod.rs only declares the commands.
    files.retain(|f| f != &root.join("mod.rs"));
    assert!(files.len() > 20, "the commands were read: {files:?}");
    let mut all = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        all.extend(reaches(f.strip_prefix(&root).unwrap(), &text));
    }
    assert!(
        all.is_empty(),
        "commands import other commands (move the shared part into a library): {all:#?}"
    );
}

#[test]
fn the_check_finds_each_way_of_reaching_out() {
    let flagged = |rel: &str, src: &str| reaches(Path::new(rel), src);
    // Another command by its crate path, from a one-file command.
    let r = flagged("sweep.rs", "use crate::commands::pair;\n");
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(
        (r[0].line, r[0].path.as_str()),
        (1, "crate::commands::pair")
    );
    // A sibling command through super, from a one-file command ...
    assert_eq!(flagged("vs.rs", "use super::jitter::Args;\n").len(), 1);
    // ... and from a file inside a command folder, two levels up.
    let r = flagged("pair/live.rs", "use super::super::top::Stats;\n");
    assert_eq!(r.len(), 1, "{r:?}");
    assert_eq!(r[0].path, "super::super::");
    // Inside its own command: allowed.
    assert!(flagged("pair/live.rs", "use super::peers::Peer;\n").is_empty());
    assert!(flagged("pair/live.rs", "use crate::commands::pair::X;\n").is_empty());
    assert!(flagged("pair/mod.rs", "mod tests {\n    use super::*;\n}\n").is_empty());
    // A comment is no import.
    assert!(flagged("sweep.rs", "// crate::commands::pair once did this\n").is_empty());
    // Shared modules are not commands.
    assert!(flagged("sweep.rs", "use crate::render::table;\nuse crate::point;\n").is_empty());
}

/// Most non-test lines a command may have: parse, one library call,
/// render. What is longer holds a domain that belongs in a library crate.
const MOST_LINES: usize = 400;

/// The lines of `source` that are not tests: a `*_tests.rs` file counts
/// nothing, and a `#[cfg(test)]` item (a `mod tests { … }` block, to its
/// closing brace at the same indentation, or one line) is left out.
fn non_test_lines(rel: &Path, source: &str) -> usize {
    if rel.to_string_lossy().ends_with("_tests.rs") {
        return 0;
    }
    let mut count = 0;
    let mut lines = source.lines();
    while let Some(line) = lines.next() {
        if line.trim() != "#[cfg(test)]" {
            count += 1;
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let Some(item) = lines.next() else { break };
        if item.trim_end().ends_with('{') {
            let close = format!("{}}}", " ".repeat(indent));
            for l in lines.by_ref() {
                if l.trim_end() == close {
                    break;
                }
            }
        }
    }
    count
}

/// Each command's non-test lines: a folder's files summed, or one file.
fn command_sizes(root: &Path) -> Vec<(String, usize)> {
    let mut sizes = Vec::new();
    for entry in std::fs::read_dir(root).expect("commands/ is readable") {
        let path = entry.expect("an entry").path();
        let name = path.file_stem().unwrap().to_string_lossy().into_owned();
        if name == "mod" {
            continue;
        }
        let mut files = Vec::new();
        if path.is_dir() {
            sources(&path, &mut files);
        } else {
            files.push(path.clone());
        }
        let lines = files
            .iter()
            .map(|f| {
                let text = std::fs::read_to_string(f).unwrap();
                non_test_lines(f.strip_prefix(root).unwrap(), &text)
            })
            .sum();
        sizes.push((name, lines));
    }
    sizes.sort();
    sizes
}

#[test]
fn every_command_is_at_most_400_lines_besides_its_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/commands");
    let sizes = command_sizes(&root);
    assert!(sizes.len() > 15, "the commands were read: {sizes:?}");
    let long: Vec<_> = sizes.iter().filter(|(_, n)| *n > MOST_LINES).collect();
    assert!(
        long.is_empty(),
        "commands over {MOST_LINES} non-test lines (move the domain into a library crate): {long:?}"
    );
}

#[test]
fn the_line_count_leaves_out_tests_only() {
    let count = |rel: &str, src: &str| non_test_lines(Path::new(rel), src);
    assert_eq!(count("a.rs", "fn a() {}\nfn b() {}\n"), 2);
    let with_tests =
        "fn a() {}\n#[cfg(test)]\nmod tests {\n    #[test]\n    fn t() {}\n}\nfn b() {}\n";
    assert_eq!(count("a.rs", with_tests), 2, "the block to its brace");
    assert_eq!(count("a.rs", "#[cfg(test)]\nuse x::y;\nfn a() {}\n"), 1);
    assert_eq!(count("link/stats_tests.rs", "fn a() {}\n"), 0);
    // An inner block's closing brace does not end the test module.
    let nested = "#[cfg(test)]\nmod tests {\n    fn t() {\n    }\n}\nfn a() {}\n";
    assert_eq!(count("a.rs", nested), 1);
}
