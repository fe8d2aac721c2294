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

/// Merges the two streams into the recording; says what it holds, or
/// names it among the files not written (keeping the streams).
pub fn merge(label: &str, out: &Path, meta: Meta, unwritten: &mut Vec<String>) {
    let path = out.join(recording::RECORDING);
    let (plant, controller) = (
        out.join(recording::PLANT_SPOOL),
        out.join(recording::CONTROLLER_SPOOL),
    );
    match recording::merge(&plant, &controller, meta, &path) {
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
