//! `bench pair`'s account of one closed-loop run (`summary.json`), typed:
//! the launcher writes a [`PairSummary`], and `sweep`, `soak`,
//! `transports` and the tests read the same struct back with
//! [`PairSummary::from_json`]. A key that is missing is an error, never a
//! zero; what may really be absent (the controller's report after a crash,
//! the tracking without a trajectory, the logger, the ping-pong) is an
//! `Option`, written as `null` and required as a key all the same.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::document::{required, DocumentError};

use flexjoint_control::compare::Difference;
use flexjoint_control::sim;
use flexjoint_control::sim::FaultResponse;
use flexjoint_rt::cpu::CpuReport;
use flexjoint_rt::probe::Environment;
use flexjoint_rt::stats::Summary;

use crate::files::Leg;
use crate::process::{ControllerReport, LoggerReport, PlantReport, PortFailures};

/// Bumped when a key of `summary.json` changes meaning or goes away (new
/// keys do not bump it). 2: the processes' reports nested whole under
/// `plant`, `controller` and `logger` instead of copied key by key. 3:
/// `offline_max_abs_diff` (the largest |Δy| over the rows both runs had,
/// NaN skipped) replaced by `offline_difference`, which counts the rows of
/// each run and where each is first NaN.
pub const SCHEMA_VERSION: u32 = 3;

/// `summary.json`. Field names are its keys.
///
/// Each process's report is nested whole, as the process wrote it: a
/// counter a process adds reaches the summary without a line here. What
/// the summary adds is what no single process knows: the launcher's view
/// (exits, cores, memory, steal, missing files) and the records set
/// against the offline simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairSummary {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    /// plant-proc's `plant.json`: cycles, misses by cause, the watchdog,
    /// its legs' latencies, allocations, CPU, real-time steps.
    pub plant: PlantReport,
    /// controller-proc's `controller.json`; none when it wrote no report
    /// (it crashed).
    #[serde(deserialize_with = "required")]
    pub controller: Option<ControllerReport>,
    /// logger-proc's report with `--logger`.
    #[serde(deserialize_with = "required")]
    pub logger: Option<LoggerReport>,
    /// None without the plant's trajectory.
    #[serde(deserialize_with = "required")]
    pub tracking: Option<TrackingSummary>,
    /// The offline loop's tracking over the same window (what `bench sim`
    /// gives for the same scenario); none without the trajectory.
    #[serde(deserialize_with = "required")]
    pub offline_tracking: Option<TrackingSummary>,
    #[serde(deserialize_with = "required")]
    pub observer_error: Option<ObserverErrorSummary>,
    /// The loop's y against the offline run's ([`Difference`]: the rows
    /// of each, where each is first NaN, the largest |y_loop − y_sim|);
    /// [`Difference::is_same`] in lockstep and without misses. None
    /// without the trajectory.
    #[serde(deserialize_with = "required")]
    pub offline_difference: Option<Difference>,
    pub faults: Vec<FaultResponse>,
    #[serde(deserialize_with = "required")]
    pub pingpong: Option<PingPongSummary>,
    /// Each process's exit, by name (`plant-proc`: `exit status 0`).
    pub processes: BTreeMap<String, String>,
    pub environment: Environment,
    /// Each process's core as given (`0`, `none`).
    pub cores: PinnedCores,
    /// Time the hypervisor took from each core during the run (ms per s), by core.
    pub steal_ms_per_s: BTreeMap<String, f64>,
    /// Files a process should have written and did not.
    pub files_missing: Vec<String>,
    /// Each process's resident memory, by name.
    pub rss_kb: BTreeMap<String, RssTrack>,
    /// What `--wait auto` chose and why, in one line (none when the wait
    /// was given, or in a summary written before it was kept).
    #[serde(default)]
    pub wait_choice: Option<String>,
}

/// A figure of the plant and, when its report is there, of the controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ByProcess<T> {
    pub plant: T,
    #[serde(deserialize_with = "required")]
    pub controller: Option<T>,
}

/// `|y − yr|` on `[settle, end]` (see [`sim::Tracking`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrackingSummary {
    pub rms: f64,
    pub max: f64,
    pub settle: f64,
}

impl From<&sim::Tracking> for TrackingSummary {
    fn from(t: &sim::Tracking) -> Self {
        Self {
            rms: t.rms,
            max: t.max,
            settle: t.settle,
        }
    }
}

/// `|z_i − ẑ_i|` (see [`sim::ObserverError`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObserverErrorSummary {
    pub max: [f64; 4],
    pub max_overall: [f64; 4],
    pub link_angle_max: f64,
}

impl From<&sim::ObserverError> for ObserverErrorSummary {
    fn from(e: &sim::ObserverError) -> Self {
        Self {
            max: e.max,
            max_overall: e.max_overall,
            link_angle_max: e.link_angle_max,
        }
    }
}

/// The bare iceoryx2 ping-pong of `--pingpong N`, beside the loop.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PingPongSummary {
    /// Paced like the loop.
    pub round_trip: Summary,
    pub back_to_back: Summary,
    pub loop_p50_over_pingpong_p50: f64,
    pub loop_p50_over_back_to_back_p50: f64,
}

impl PingPongSummary {
    /// The two ping-pongs and the loop's round trip against each.
    pub fn new(paced: Summary, back_to_back: Summary, loop_round_trip: &Summary) -> Self {
        let over = |s: &Summary| loop_round_trip.p50 as f64 / s.p50.max(1) as f64;
        Self {
            loop_p50_over_pingpong_p50: over(&paced),
            loop_p50_over_back_to_back_p50: over(&back_to_back),
            round_trip: paced,
            back_to_back,
        }
    }
}

/// Allocations in each cycle (see [`PlantReport::allocations_in_cycle`]).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Allocations {
    pub plant: u64,
    pub plant_pool: u64,
    pub plant_transport_loans: u64,
    #[serde(deserialize_with = "required")]
    pub controller: Option<u64>,
    #[serde(deserialize_with = "required")]
    pub controller_pool: Option<u64>,
    #[serde(deserialize_with = "required")]
    pub controller_transport_loans: Option<u64>,
}

impl Allocations {
    pub fn of(plant: &PlantReport, controller: Option<&ControllerReport>) -> Self {
        Self {
            plant: plant.allocations_in_cycle,
            plant_pool: plant.pool_allocations_in_cycle,
            plant_transport_loans: plant.transport_loans_in_cycle,
            controller: controller.map(|c| c.allocations_in_cycle),
            controller_pool: controller.map(|c| c.pool_allocations_in_cycle),
            controller_transport_loans: controller.map(|c| c.transport_loans_in_cycle),
        }
    }
}

/// Where each process was pinned, as given (a core number or `none`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PinnedCores {
    pub plant: String,
    pub controller: String,
}

/// A process's resident memory, sampled by the launcher while it ran.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RssTrack {
    /// First sample (kB): set-up and pre-faulting done.
    #[serde(deserialize_with = "required")]
    pub first_kb: Option<u64>,
    /// Last sample before it ended (kB).
    #[serde(deserialize_with = "required")]
    pub last_kb: Option<u64>,
    pub max_kb: u64,
    pub samples: u64,
}

impl RssTrack {
    /// Counts one sample (none: the process could not be read).
    pub fn record(&mut self, kb: Option<u64>) {
        if let Some(kb) = kb {
            self.first_kb.get_or_insert(kb);
            self.last_kb = Some(kb);
            self.max_kb = self.max_kb.max(kb);
            self.samples += 1;
        }
    }
}

crate::document!(PairSummary, "bench pair's summary.json", SCHEMA_VERSION);

impl PairSummary {
    /// Reads a summary back ([`crate::document::from_json`]: NaN as
    /// `null`, another schema_version refused by name).
    pub fn from_json(text: &[u8]) -> Result<Self, DocumentError> {
        crate::document::from_json(text)
    }

    /// Reads `summary.json`; the error names the file.
    pub fn read(path: &Path) -> Result<Self, DocumentError> {
        crate::document::read(path)
    }

    /// The loop's trajectory is the offline run's bit for bit: every row of
    /// both there and equal ([`Difference::is_same`]); false without it.
    pub fn same_as_offline(&self) -> bool {
        self.offline_difference.is_some_and(|d| d.is_same())
    }

    /// Cycles after warm-up: the ones the statistics count.
    pub fn measured_cycles(&self) -> u64 {
        self.plant.cycles.saturating_sub(self.plant.warmup_cycles)
    }

    /// One leg's latency, from whichever process measured it.
    pub fn leg(&self, leg: Leg) -> Option<&Summary> {
        self.plant
            .latency_ns
            .get(&leg)
            .or_else(|| self.controller.as_ref()?.latency_ns.get(&leg))
    }

    /// Every leg measured: the plant's always, the controller's with its report.
    pub fn legs(&self) -> BTreeMap<Leg, Summary> {
        let mut all = self.plant.latency_ns.clone();
        if let Some(c) = &self.controller {
            all.extend(&c.latency_ns);
        }
        all
    }

    /// The loop's round trip, always measured by the plant.
    pub fn round_trip(&self) -> Option<&Summary> {
        self.plant.latency_ns.get(&Leg::RoundTrip)
    }

    /// CPU used by each process.
    pub fn cpu(&self) -> ByProcess<CpuReport> {
        ByProcess {
            plant: self.plant.cpu,
            controller: self.controller.as_ref().map(|c| c.cpu),
        }
    }

    /// Publishing and receiving that failed in each process's cycle.
    pub fn port_failures(&self) -> ByProcess<PortFailures> {
        ByProcess {
            plant: self.plant.port_failures,
            controller: self.controller.as_ref().map(|c| c.port_failures),
        }
    }

    /// Allocations in the cycle, both processes.
    pub fn allocations(&self) -> Allocations {
        Allocations::of(&self.plant, self.controller.as_ref())
    }
}

/// Writes one of `bench pair`'s own files (summary, joined trajectory,
/// pictures) whole or not at all, as [`crate::ResultsWriter`] does a loop
/// process's: after a failure nothing is left at `path`, so a results
/// file that is there is complete and this run's.
pub fn write_whole<E>(
    path: &Path,
    write: impl FnOnce() -> Result<(), E>,
) -> Result<(), NotWhole<E>> {
    write().map_err(|error| NotWhole {
        removed: path.exists() && std::fs::remove_file(path).is_ok(),
        error,
    })
}

/// A file [`write_whole`] could not write, and whether what it had begun
/// was removed.
#[derive(Debug)]
pub struct NotWhole<E> {
    pub error: E,
    pub removed: bool,
}

impl<E: std::fmt::Display> std::fmt::Display for NotWhole<E> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.error)?;
        if self.removed {
            f.write_str(" (the incomplete file was removed)")?;
        }
        Ok(())
    }
}

impl<E: std::error::Error + 'static> std::error::Error for NotWhole<E> {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.error)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::process::EndReason;
    use flexjoint_wire::msg::MissCause;

    /// A small summary with one no_answer miss, for the tests of this crate.
    pub(crate) fn sample() -> PairSummary {
        let plant = PlantReport {
            schema_version: 1,
            rate_hz: 1000.0,
            cycles: 10,
            warmup_cycles: 2,
            budget_ns: 500_000,
            deadline_misses: 1,
            misses_by_cause: MissCause::ALL
                .into_iter()
                .map(|c| (c, (c == MissCause::NoAnswer) as u64))
                .collect(),
            longest_miss_run: 1,
            safe_torque: "zero".into(),
            latency_ns: [(Leg::RoundTrip, Summary::default())].into(),
            ..Default::default()
        };
        let controller = ControllerReport {
            schema_version: 1,
            gaps: 3,
            end_reason: EndReason::PlantGone,
            latency_ns: [(Leg::Compute, Summary::default())].into(),
            ..Default::default()
        };
        PairSummary {
            schema_version: SCHEMA_VERSION,
            plant,
            controller: Some(controller),
            logger: None,
            tracking: Some(TrackingSummary {
                rms: 0.5,
                max: f64::NAN,
                settle: 5.0,
            }),
            offline_tracking: None,
            observer_error: None,
            offline_difference: Some(Difference::of([0.5; 10], [0.5; 10])),
            faults: Vec::new(),
            pingpong: None,
            processes: [("plant-proc".to_string(), "exit status 0".to_string())].into(),
            environment: Environment::probe(),
            cores: PinnedCores {
                plant: "0".into(),
                controller: "none".into(),
            },
            steal_ms_per_s: [("0".to_string(), 1.5)].into(),
            files_missing: Vec::new(),
            rss_kb: [("plant-proc".to_string(), RssTrack::default())].into(),
            wait_choice: None,
        }
    }

    #[test]
    fn a_summary_reads_back_as_written_nan_included() {
        let s = sample();
        let text = serde_json::to_vec_pretty(&s).unwrap();
        let back = PairSummary::from_json(&text).unwrap();
        assert!(back.tracking.as_ref().unwrap().max.is_nan());
        let mut finite = s.clone();
        finite.tracking.as_mut().unwrap().max = 0.0;
        let mut back = back;
        back.tracking.as_mut().unwrap().max = 0.0;
        assert_eq!(back, finite);
        // A y that went NaN: null in the file, NaN and its row read back.
        let mut nan = s.clone();
        nan.offline_difference = Some(Difference::of([0.5, f64::NAN], [0.5, 0.5]));
        let text = serde_json::to_vec(&nan).unwrap();
        let d = PairSummary::from_json(&text)
            .unwrap()
            .offline_difference
            .unwrap();
        assert!(d.max_abs_diff.is_nan() && !d.is_same(), "{d:?}");
        assert_eq!((d.rows, d.against_rows, d.first_nan), (2, 2, Some(1)));
        assert!(s.same_as_offline() && !nan.same_as_offline());
        nan.offline_difference = None;
        assert!(!nan.same_as_offline(), "not known is not the same");
        let v: serde_json::Value = serde_json::from_slice(&text).unwrap();
        assert_eq!(v["plant"]["wait"], "hybrid");
        assert_eq!(v["controller"]["end_reason"], "plant-gone");
        assert!(v["plant"]["latency_ns"]["round_trip"].is_object());
        assert!(v["controller"]["latency_ns"]["compute"].is_object());
        assert!(v["logger"].is_null() && v["pingpong"].is_null());
        assert_eq!(back.legs().len(), 2);
        assert_eq!(back.leg(Leg::Compute), Some(&Summary::default()));
        assert_eq!(back.measured_cycles(), 8);
    }

    #[test]
    fn a_missing_key_is_an_error_not_a_zero_or_a_none() {
        let v = serde_json::to_value(sample()).unwrap();
        for key in [
            "plant",
            "controller",
            "logger",
            "tracking",
            "offline_difference",
        ] {
            let mut w = v.clone();
            w.as_object_mut().unwrap().remove(key);
            let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
            let e = e.to_string();
            assert!(e.contains(&format!("missing field `{key}`")), "{key}: {e}");
        }
        let mut w = v.clone();
        w["offline_difference"]
            .as_object_mut()
            .unwrap()
            .remove("first_nan");
        let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
        assert!(e.to_string().contains("missing field `first_nan`"), "{e}");
        let mut w = v.clone();
        w.as_object_mut().unwrap().remove("schema_version");
        let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bench pair's summary.json: no schema_version key (not such a document)"
        );
        let mut w = v.clone();
        w["plant"]
            .as_object_mut()
            .unwrap()
            .remove("deadline_misses");
        let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
        assert!(
            e.to_string().contains("missing field `deadline_misses`"),
            "{e}"
        );
        let mut w = v;
        w["schema_version"] = 2.into();
        let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bench pair's summary.json: schema_version 2, this reader knows 3"
        );
    }

    #[test]
    fn a_failed_write_leaves_nothing_behind() {
        let dir = std::env::temp_dir().join(format!("report-whole-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("half.txt");
        let e = write_whole(&path, || {
            std::fs::write(&path, "half")?;
            Err::<(), _>(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "disk full (the incomplete file was removed)");
        assert!(e.removed);
        assert!(!path.exists());
        write_whole(&path, || std::fs::write(&path, "whole")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "whole");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
