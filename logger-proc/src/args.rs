//! The command line and what is checked before anything is subscribed to.

use std::path::PathBuf;

use clap::Parser;
use common::channel::{self, ServiceNames};
use common::cli::CoreArg;

use crate::error::ArgsError;

#[derive(Parser)]
#[command(
    name = "logger-proc",
    version,
    about = "Records a running flexible-joint loop into one CSV, joined by sequence number"
)]
pub struct Args {
    /// Prefix of the loop's services.
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The CSV to write (one row per cycle); its folder is created if missing.
    #[arg(long, value_name = "FILE.csv", default_value = "logger.csv")]
    pub out: PathBuf,
    /// Counts as JSON (default: beside the CSV, `<out>.json`); its folder is
    /// created if missing.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Stop after this long (s); 0: at the plant's END sample or on a signal.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub duration: f64,
    /// How long to wait for a plant to appear (s).
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub wait_for_loop: f64,
    /// Once running, the loop counts as gone after this long without a sample (s).
    #[arg(
        long,
        default_value_t = 2.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub loop_timeout: f64,
    /// Sleep between drains (ms): each wake-up costs a loop core a little on a
    /// machine without a spare core; buffers hold 64 loop samples and 1024
    /// plant-state/telemetry samples.
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "MS",
        allow_hyphen_values = true
    )]
    pub poll_ms: f64,
    /// Core to pin to (best: one the loop does not use), or none.
    #[arg(long, default_value = "none")]
    pub core: CoreArg,
    /// Also record the loop into FILE, a binary recording `bench replay`
    /// feeds to a controller (docs/replay.md); the seqs this logger lost
    /// are marked. Start it before the loop: a recording must start at seq 0.
    /// A restarted plant's episode goes to FILE with `.episode<n>` before
    /// its extension (as does --mcap's).
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Also write the loop as MCAP into FILE while it runs, for Foxglove:
    /// sensor, torque, plant-state, telemetry and incidents, one channel
    /// each (docs/viewers.md). The file grows a chunk a second; if this
    /// logger is killed it reads up to its last whole chunk.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Also write the loop as a ROS 2 bag into the folder DIR (new, or
    /// empty) while it runs: rosbag2's MCAP storage, standard messages
    /// under /flexjoint, metadata.yaml at the end (docs/viewers.md). The
    /// file grows a chunk a second; if this logger is killed it reads up to
    /// its last whole chunk, and `bench reindex DIR` makes it whole. A
    /// restarted plant's episode goes to `DIR.episode<n>`.
    #[arg(long, value_name = "DIR")]
    pub rosbag2: Option<PathBuf>,
    /// With --record, --mcap or --rosbag2: the controller's scenario (TOML, as `bench
    /// config` prints it), kept in the recording so that replay can
    /// rebuild it (and the MCAP's yr computed).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

impl Args {
    /// Refuses what cannot run, before anything is opened: the numbers and
    /// the prefix; creates the folders of `--out` and `--json` as every
    /// `--out` of this project does (the JSON is written only at the end,
    /// the CSV right after this), or names the one that cannot be made.
    pub fn check(&self) -> Result<ServiceNames, ArgsError> {
        for (flag, value, zero_ok) in [
            ("--duration", self.duration, true),
            ("--wait-for-loop", self.wait_for_loop, false),
            ("--loop-timeout", self.loop_timeout, false),
            ("--poll-ms", self.poll_ms, false),
        ] {
            if !(value.is_finite() && (value > 0.0 || (zero_ok && value == 0.0))) {
                return Err(ArgsError::NotPositive { flag, value });
            }
        }
        if self.config.is_some()
            && self.record.is_none()
            && self.mcap.is_none()
            && self.rosbag2.is_none()
        {
            return Err(ArgsError::ConfigAlone);
        }
        let names = ServiceNames::new(&self.prefix)?;
        for (flag, file) in [("--out", Some(&self.out)), ("--json", self.json.as_ref())] {
            let Some(file) = file else { continue };
            if let Some(dir) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|source| ArgsError::NoFolder {
                    flag,
                    file: file.clone(),
                    dir: dir.to_path_buf(),
                    source,
                })?;
            }
        }
        Ok(names)
    }

    /// `--json`, or `<out>.json` beside the CSV.
    pub fn json_path(&self) -> PathBuf {
        self.json.clone().unwrap_or_else(|| {
            let mut s = self.out.as_os_str().to_os_string();
            s.push(".json");
            PathBuf::from(s)
        })
    }
}
