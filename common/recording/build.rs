//! The commit this build was made from, if git can tell (a source tarball
//! has none): `FLEXJOINT_GIT_COMMIT`, with `-dirty` for uncommitted changes.

use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    if let Some(commit) = git(&["rev-parse", "--short=12", "HEAD"]) {
        // --no-optional-locks: a plain `git status` rewrites .git/index to
        // refresh its stat data, which the rerun-if-changed below then saw
        // as a change: every cargo call rebuilt this crate, bench and
        // logger-proc (88 s of the test command's build on a fresh clone).
        let dirty = git(&[
            "--no-optional-locks",
            "status",
            "--porcelain",
            "--untracked-files=no",
        ])
        .is_some_and(|s| !s.is_empty());
        let suffix = if dirty { "-dirty" } else { "" };
        println!("cargo:rustc-env=FLEXJOINT_GIT_COMMIT={commit}{suffix}");
    }
    // Rebuild when HEAD moves (a commit, a checkout), not on every edit.
    for path in [
        git(&["rev-parse", "--git-path", "HEAD"]),
        git(&["rev-parse", "--symbolic-full-name", "HEAD"])
            .and_then(|r| git(&["rev-parse", "--git-path", &r])),
        git(&["rev-parse", "--git-path", "index"]),
    ]
    .into_iter()
    .flatten()
    {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-changed=build.rs");
}
