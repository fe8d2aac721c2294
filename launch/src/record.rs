//! A recorded launch (`bench pair --record`): each loop process writes its own stream
//! (`--record <out>/plant.fjs`, `<out>/controller.fjs`); after the run they
//! are merged by seq into `<out>/recording.fjr` (docs/replay.md) and removed.

use std::path::Path;

use common::spec::LoopSpec;
use flexjoint_recording::{self as recording, Meta};

/// The flags that make the plant and the controller write their streams.
pub fn flags(out: &Path) -> [[String; 2]; 2] {
    let flag = |name: &str| ["--record".to_string(), out.join(name).display().to_string()];
    [
        flag(recording::PLANT_SPOOL),
        flag(recording::CONTROLLER_SPOOL),
    ]
}

/// Who recorded, now: taken when the loop starts.
pub fn meta(label: &str, spec: &LoopSpec) -> Meta {
    let mut meta = Meta::new(label, &spec.prefix, spec.scenario.sim.rate);
    meta.scenario_toml = Some(spec.scenario.to_toml());
    meta.spec_toml = Some(spec.to_toml());
    meta
}

/// The most cycles a run of `spec` can have had after `ran`: its schedule's,
/// and never more than its time at its rate (the schedule is absolute), so
/// that a run until stopped is bounded too (what the merge holds the
/// streams to).
pub fn cycles_bound(spec: &LoopSpec, ran: std::time::Duration) -> u64 {
    let by_time = (ran.as_secs_f64() * spec.scenario.sim.rate).ceil() as u64 + 1;
    spec.cycles().min(by_time)
}

/// Merges the two streams into the recording (no seq of theirs at or past
/// `cycles`); says what it holds, or names it among the files not written
/// (keeping the streams).
pub fn merge(label: &str, out: &Path, meta: Meta, cycles: u64, unwritten: &mut Vec<String>) {
    let path = out.join(recording::RECORDING);
    let (plant, controller) = (
        out.join(recording::PLANT_SPOOL),
        out.join(recording::CONTROLLER_SPOOL),
    );
    match recording::merge(&plant, &controller, meta, &path, cycles) {
        Ok(m) => {
            let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
            let t = m.trailer;
            eprintln!(
                "{label}: recording {}: {} cycles, {} answered, {} lost; {:.1} MB ({} B a cycle){}",
                path.display(),
                t.rows,
                t.answered,
                t.lost,
                bytes as f64 / 1e6,
                recording::ROW_SIZE,
                if m.plant.dropped + m.controller.dropped > 0 {
                    format!(
                        "; rows dropped by the rings: plant {}, controller {}",
                        m.plant.dropped, m.controller.dropped
                    )
                } else {
                    String::new()
                }
            );
            let _ = std::fs::remove_file(plant);
            let _ = std::fs::remove_file(controller);
        }
        Err(e) => {
            eprintln!("{label}: error: recording: {e}");
            let _ = std::fs::remove_file(&path);
            unwritten.push(path.display().to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn a_run_is_bounded_by_its_schedule_and_by_its_time() {
        let mut spec = LoopSpec::default();
        spec.scenario.sim.rate = 1000.0;
        spec.scenario.sim.duration = 5.0;
        let scheduled = spec.cycles();
        assert_eq!(cycles_bound(&spec, Duration::from_secs(100)), scheduled);
        assert_eq!(cycles_bound(&spec, Duration::from_millis(1500)), 1501);
        spec.until_stopped = true;
        assert_eq!(cycles_bound(&spec, Duration::from_secs(3600)), 3_600_001);
    }
}
