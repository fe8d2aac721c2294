//! A loop whose plant is a recording: the recorded sensor samples, exactly
//! those the live controller answered, fed in lockstep to a controller
//! (a real controller-proc started through the launcher's peers, on a
//! private prefix, or the same `ControllerTask` in this process), and every
//! answer compared bit for bit with the recorded one. The plant does not
//! answer: a changed controller replays open loop, and the comparison says
//! what it would have done on the recorded samples (docs/replay.md).
//!
//! ```
//! use flexjoint_launch::replay::{changes, Outcome};
//! use common::config::Config;
//!
//! // What a replay with another φ changes, as `bench replay` says it.
//! let recorded = Config::default();
//! let mut replayed = recorded.clone();
//! replayed.controller.phi = 20.0;
//! assert_eq!(changes(&recorded, &replayed), ["controller.phi: 10.0 → 20.0"]);
//! # let _: Option<Outcome> = None;
//! ```

mod compare;
mod document;
mod drive;
mod error;
mod live;

use std::path::PathBuf;
use std::time::Duration;

use common::config::Config;
use flexjoint_recording::Recording;

pub use compare::{
    changes, first_difference, pairs, Answer, Divergence, Outcome, Point, SignalStats, Stats,
    SIGNALS,
};
pub use document::{write_files, ReplayJson, DIFFERENCES, REPLAY_JSON};
pub use drive::{Offline, Replayed};
pub use error::ReplayError;
pub use live::Live;

/// What answers the recorded samples.
#[derive(Clone, Debug)]
pub enum Controller {
    /// The controller's own task (`ControllerTask`), in this process.
    InProcess,
    /// A controller-proc on a private prefix, in lockstep with the replay.
    Process {
        /// How long to wait for its answer to one sample.
        answer_timeout: Duration,
        /// Its binary; `None`: the workspace's own, beside this program.
        binary: Option<PathBuf>,
    },
}

/// How to replay a recording.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    pub controller: Controller,
    /// Compare every cycle (with the statistics and the plotted points)
    /// instead of stopping at the first difference.
    pub whole: bool,
    /// The folder that keeps controller-proc's spec and log (created if
    /// missing); `None`: a temporary one, removed at the end.
    pub out: Option<PathBuf>,
}

/// Replays `rec` to the controller `cfg` describes and compares every
/// answer with the recorded one. Stops at the first difference (unless
/// `whole`), and always at the first row the recording lost.
pub fn replay(rec: &Recording, cfg: &Config, opts: &ReplayOptions) -> Result<Outcome, ReplayError> {
    if rec.trailer.first_seq > 0 {
        return Err(ReplayError::JoinedLate {
            path: rec.path.clone(),
            first_seq: rec.trailer.first_seq,
        });
    }
    if let Some(dir) = &opts.out {
        std::fs::create_dir_all(dir).map_err(ReplayError::io("create", dir))?;
    }
    match &opts.controller {
        Controller::InProcess => drive::replay(rec, &mut Offline::new(cfg)?, opts.whole),
        Controller::Process {
            answer_timeout,
            binary,
        } => {
            let binary = match binary {
                Some(b) => b.clone(),
                None => common::cli::sibling_binary("controller-proc")?,
            };
            let mut ctl = Live::start(cfg, rec, &binary, *answer_timeout, opts.out.as_deref())?;
            let outcome = drive::replay(rec, &mut ctl, opts.whole);
            // Ends controller-proc whatever the replay did.
            let ended = ctl.finish(rec.trailer.rows);
            let outcome = outcome?;
            ended?;
            Ok(outcome)
        }
    }
}
