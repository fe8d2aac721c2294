//! The instructions of one law step, counted by callgrind: the counting
//! program (bench's hidden `laws --count-steps FILE`) runs the closed loop
//! with each period's law called through
//! [`flexjoint_control::law::measured_step`], and callgrind collects only
//! inside that function, so its total over the run, divided by the
//! periods, is one step's mean. Callgrind counts what the CPU would
//! execute, not how long it takes: the same on any run of the same build,
//! whatever the VM's neighbours do.

use std::path::Path;
use std::process::Command;

use flexjoint_control::config::Config;

use crate::StudyError;

/// The simulated length of a counted run (s): callgrind runs the
/// program some 50 times slower.
pub const COUNTED_S: f64 = 2.0;

/// One step's mean instructions for `cfg`, counted by running `program`
/// under callgrind; its files are left in `out` as `callgrind-<label>.*`.
pub fn per_step(program: &Path, cfg: &Config, out: &Path, label: &str) -> Result<f64, StudyError> {
    let mut counted = cfg.clone();
    counted.sim.duration = COUNTED_S.min(cfg.sim.duration);
    counted.sim.settle = None;
    let stem: String = label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let toml = out.join(format!("callgrind-{stem}.toml"));
    std::fs::write(&toml, counted.to_toml()).map_err(StudyError::io("write", &toml))?;
    let file = out.join(format!("callgrind-{stem}.out"));
    let run = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg("--collect-atstart=no")
        .arg("--toggle-collect=*measured_step*")
        .arg(format!("--callgrind-out-file={}", file.display()))
        .arg(program)
        .args(["laws", "--count-steps"])
        .arg(&toml)
        .output()
        .map_err(|e| StudyError::Tool {
            what: "valgrind".into(),
            why: format!("cannot run it ({e}): install valgrind, or leave --instructions out"),
        })?;
    if !run.status.success() {
        return Err(StudyError::Tool {
            what: format!("valgrind on {}", program.display()),
            why: format!(
                "{}: {}",
                run.status,
                String::from_utf8_lossy(&run.stderr)
                    .lines()
                    .last()
                    .unwrap_or("")
            ),
        });
    }
    let text = std::fs::read_to_string(&file).map_err(StudyError::io("read", &file))?;
    let total = totals(&text).ok_or_else(|| StudyError::Tool {
        what: format!("callgrind's {}", file.display()),
        why: "has no totals: line".into(),
    })?;
    let steps = counted.sim.cycles();
    if total == 0 {
        return Err(StudyError::Tool {
            what: format!("callgrind's {}", file.display()),
            why: "counted nothing inside measured_step: was it inlined, or not called?".into(),
        });
    }
    Ok(total as f64 / steps.max(1) as f64)
}

/// The first event's total of a callgrind file (`totals: N …`, or
/// `summary: N …` from older versions).
fn totals(text: &str) -> Option<u64> {
    let line = text
        .lines()
        .find(|l| l.starts_with("totals:"))
        .or_else(|| text.lines().find(|l| l.starts_with("summary:")))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_total_is_read_from_totals_or_summary() {
        assert_eq!(
            super::totals("events: Ir\nsummary: 12\ntotals: 34 5\n"),
            Some(34)
        );
        assert_eq!(super::totals("events: Ir\nsummary: 12\n"), Some(12));
        assert_eq!(super::totals("events: Ir\n"), None);
    }
}
