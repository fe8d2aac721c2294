//! `bench replay`'s input past the file's format: a recording's rows
//! driven in lockstep through the controller's own task in this process
//! (`flexjoint_launch::replay`, as `bench replay --offline`), with the
//! scenario the recording carries, every cycle compared. The samples, the
//! times and the recorded answers are the input's: the replay may refuse
//! or report a difference, never panic, hang or allocate what a row claims.
#![no_main]
use common::config::Config;
use flexjoint_fuzz::scratch;
use flexjoint_launch::replay::{replay, Controller, ReplayOptions};
use flexjoint_recording::Recording;
use libfuzzer_sys::fuzz_target;

/// Rows a replay of one input runs at most: a longer one is slow, not wrong.
const MAX_REPLAY_ROWS: u64 = 1 << 14;

fuzz_target!(|data: &[u8]| {
    let path = scratch("replay.fjr", data);
    let Ok(rec) = Recording::open(&path) else {
        return;
    };
    if rec.trailer.rows > MAX_REPLAY_ROWS {
        return;
    }
    // As bench replay: the recording's own scenario, at its own rate.
    let Some(Ok(cfg)) = rec.meta.scenario_toml.as_deref().map(Config::from_toml_str) else {
        return;
    };
    if cfg.sim.rate != rec.meta.rate_hz {
        return;
    }
    let opts = ReplayOptions {
        controller: Controller::InProcess,
        whole: true,
        out: None,
    };
    let _ = replay(&rec, &cfg, &opts);
});
