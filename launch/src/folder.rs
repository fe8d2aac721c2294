//! `bench pair` as a child of `sweep`, `soak` and `transports`: one loop
//! spec per point, handed over as a file.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::report::{self, PairSummary};
use common::spec::LoopSpec;

use super::peers::describe;
use crate::Failure;

/// `runs/<kind>-<unix seconds>-<pid>`: a results folder no other run uses.
pub fn fresh_run_dir(kind: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{kind}-{secs}-{}", std::process::id()))
}

/// The default loop at `rate` Hz for `duration` s on `prefix`: what
/// `bench pair --rate R --duration D --prefix P` runs.
pub fn default_spec(prefix: String, rate: f64, duration: f64) -> LoopSpec {
    let mut spec = LoopSpec {
        prefix,
        ..LoopSpec::default()
    };
    spec.scenario.sim.rate = rate;
    spec.scenario.sim.duration = duration;
    spec
}

/// Runs `bench pair --json --out OUT --spec OUT/spec.toml EXTRA…` and
/// returns its summary. The spec is checked here first, as the child would
/// (a bad one is bad input, exit 2). The child's stderr goes to
/// OUT/pair.log; a run that printed no summary is an error naming the log.
pub fn run_child(out: &Path, spec: &LoopSpec, extra: &[String]) -> Result<PairSummary, Failure> {
    spec.scenario.validate()?;
    spec.check()?;
    std::fs::create_dir_all(out).map_err(|e| Failure::io("create", out, e))?;
    let spec_path = out.join(report::SPEC);
    std::fs::write(&spec_path, spec.to_toml()).map_err(|e| Failure::io("write", &spec_path, e))?;
    let exe = std::env::current_exe()
        .map_err(|e| Failure::Run(format!("cannot locate bench itself: {e}")))?;
    let log_path = out.join(report::PAIR_LOG);
    let log = File::create(&log_path).map_err(|e| Failure::io("create", &log_path, e))?;
    let output = Command::new(exe)
        .args(["pair", "--json", "--out"])
        .arg(out)
        .arg("--spec")
        .arg(&spec_path)
        .args(extra)
        .stdin(Stdio::null())
        .stderr(log)
        .output()
        .map_err(|e| Failure::Run(format!("cannot start bench pair: {e}")))?;
    let what = format!(
        "bench pair --spec {} {}",
        spec_path.display(),
        extra.join(" ")
    );
    let summary = PairSummary::from_json(&output.stdout).map_err(|e| {
        let why = if output.stdout.is_empty() {
            describe(&output.status)
        } else {
            format!("{}: {e}", describe(&output.status))
        };
        Failure::Run(format!(
            "{} printed no summary ({why}); see {}",
            what.trim_end(),
            log_path.display()
        ))
    })?;
    if !output.status.success() {
        eprintln!(
            "bench: warning: {} ended with {} (see {})",
            what.trim_end(),
            describe(&output.status),
            log_path.display()
        );
    }
    Ok(summary)
}
