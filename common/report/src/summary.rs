//! `bench pair`'s account of one closed-loop run (`summary.json`), typed:
//! the launcher writes a [`PairSummary`], and `sweep`, `soak`,
//! `transports` and the tests read the same struct back with
//! [`PairSummary::from_json`]. A key that is missing is an error, never a
//! zero; what may really be absent (the controller's report after a crash,
//! the tracking without a trajectory, the logger, the ping-pong) is an
//! `Option`, written as `null` and required as a key all the same.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Deserializer, Serialize};

use crate::document::DocumentError;

use flexjoint_control::guard::{SensorRejections, TorqueRejections};
use flexjoint_control::sim;
use flexjoint_control::sim::FaultResponse;
use flexjoint_control::watchdog::WatchdogReport;
use flexjoint_rt::cpu::CpuReport;
use flexjoint_rt::probe::Environment;
use flexjoint_rt::sched::RtStep;
use flexjoint_rt::stats::Summary;
use flexjoint_wire::msg::MissCause;
use flexjoint_wire::wait::WaitStrategy;

use crate::files::Leg;
use crate::process::{BlackboxReport, ControllerReport, EndReason, PlantReport, PortFailures};

/// Bumped when a key of `summary.json` changes meaning or goes away (new
/// keys do not bump it).
pub const SCHEMA_VERSION: u32 = 1;

/// An `Option` whose key must be there (`null` for none): serde would
/// otherwise take a missing key for `None`.
fn required<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    Option::<T>::deserialize(d)
}

/// `summary.json`. Field names are its keys.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairSummary {
    /// [`SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    pub rate_hz: f64,
    /// Cycles run, warm-up included.
    pub cycles: u64,
    pub warmup_cycles: u64,
    pub measured_cycles: u64,
    pub budget_ns: u64,
    pub wait: WaitStrategy,
    pub deadline_misses: u64,
    /// The plant's judgement of each miss's cause (they add up to
    /// `deadline_misses`; every cause is a key, zeros included).
    pub misses_by_cause: BTreeMap<MissCause, u64>,
    /// Misses in a second where `/proc/stat` showed hypervisor steal.
    pub misses_with_steal: u64,
    /// The plant ran in lockstep (no schedule, no budget).
    pub lockstep: bool,
    /// The plant's flight-recorder dumps (files in the results folder) and
    /// the incidents it did not dump.
    pub blackbox: BlackboxReport,
    pub longest_miss_run: u64,
    pub warmup_misses: u64,
    pub stale_torques: u64,
    pub torque_rejections: TorqueRejections,
    #[serde(deserialize_with = "required")]
    pub sensor_rejections: Option<SensorRejections>,
    pub watchdog: WatchdogReport,
    pub safe_torque: String,
    #[serde(deserialize_with = "required")]
    pub controller_gaps: Option<u64>,
    #[serde(deserialize_with = "required")]
    pub controller_answered: Option<u64>,
    /// Every leg measured: the plant's always, the controller's with its report.
    pub latency_ns: BTreeMap<Leg, Summary>,
    /// None without the plant's trajectory.
    #[serde(deserialize_with = "required")]
    pub tracking: Option<TrackingSummary>,
    /// The offline loop's tracking over the same window (what `bench sim`
    /// gives for the same scenario); none without the trajectory. Optional
    /// as a key: summaries written before it read as `None`.
    #[serde(default)]
    pub offline_tracking: Option<TrackingSummary>,
    #[serde(deserialize_with = "required")]
    pub observer_error: Option<ObserverErrorSummary>,
    /// Largest |y_loop − y_sim| against the offline run (0 without misses).
    #[serde(deserialize_with = "required")]
    pub offline_max_abs_diff: Option<f64>,
    pub faults: Vec<FaultResponse>,
    #[serde(deserialize_with = "required")]
    pub pingpong: Option<PingPongSummary>,
    pub allocations_in_cycle: Allocations,
    pub cpu: ByProcess<CpuReport>,
    /// Each process's exit, by name (`plant-proc`: `exit status 0`).
    pub processes: BTreeMap<String, String>,
    #[serde(deserialize_with = "required")]
    pub controller_end: Option<EndReason>,
    pub rt: ByProcess<Vec<RtStep>>,
    pub environment: Environment,
    /// Each process's core as given (`0`, `none`).
    pub cores: PinnedCores,
    /// Publishing that failed in each cycle, by step.
    pub port_failures: ByProcess<PortFailures>,
    /// Time the hypervisor took from each core during the run (ms per s), by core.
    pub steal_ms_per_s: BTreeMap<String, f64>,
    /// Files a process should have written and did not.
    pub files_missing: Vec<String>,
    /// Each process's resident memory, by name.
    pub rss_kb: BTreeMap<String, RssTrack>,
    /// logger-proc's counts with `--logger`.
    #[serde(deserialize_with = "required")]
    pub logger: Option<LoggerSummary>,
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

/// What logger-proc counted (its `<csv>.json`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoggerSummary {
    pub prefix: String,
    pub csv: String,
    pub sensor: StreamCount,
    pub torque: StreamCount,
    pub plant_state: StreamCount,
    pub telemetry: StreamCount,
    pub rows_written: u64,
    pub rows_without_telemetry: u64,
    pub telemetry_unmatched: u64,
    /// `end`, `duration`, `signal` or `loop-gone`.
    pub end_reason: String,
    #[serde(deserialize_with = "required")]
    pub write_error: Option<String>,
}

/// One stream as the logger saw it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamCount {
    pub received: u64,
    /// Sequence numbers skipped between two received samples.
    pub missed: u64,
    #[serde(deserialize_with = "required")]
    pub first_seq: Option<u64>,
    #[serde(deserialize_with = "required")]
    pub last_seq: Option<u64>,
}

/// The latency of every leg measured, by leg.
pub fn latencies(
    plant: &PlantReport,
    controller: Option<&ControllerReport>,
) -> BTreeMap<Leg, Summary> {
    let mut all = plant.latency_ns.clone();
    if let Some(c) = controller {
        all.extend(&c.latency_ns);
    }
    all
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

    /// The run's answer in words: budget, causes, tracking, what next.
    pub fn verdict(&self) -> crate::verdict::Verdict {
        crate::verdict::Verdict::of(self)
    }

    /// The loop's round trip, always measured by the plant.
    pub fn round_trip(&self) -> Option<&Summary> {
        self.latency_ns.get(&Leg::RoundTrip)
    }
}

/// Writes one of `bench pair`'s own files (summary, joined trajectory,
/// pictures) whole or not at all, as [`crate::ResultsWriter`] does a loop
/// process's: after a failure nothing is left at `path`, so a results
/// file that is there is complete and this run's.
pub fn write_whole<E: std::fmt::Display>(
    path: &Path,
    write: impl FnOnce() -> Result<(), E>,
) -> Result<(), String> {
    write().map_err(|e| {
        let removed = path.exists() && std::fs::remove_file(path).is_ok();
        format!(
            "{e}{}",
            if removed {
                " (the incomplete file was removed)"
            } else {
                ""
            }
        )
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A small summary with one no_answer miss, for the tests of this crate.
    pub(crate) fn sample() -> PairSummary {
        let plant = PlantReport {
            latency_ns: [(Leg::RoundTrip, Summary::default())].into(),
            ..Default::default()
        };
        PairSummary {
            schema_version: SCHEMA_VERSION,
            rate_hz: 1000.0,
            cycles: 10,
            warmup_cycles: 2,
            measured_cycles: 8,
            budget_ns: 500_000,
            wait: WaitStrategy::Hybrid,
            deadline_misses: 1,
            misses_by_cause: MissCause::ALL
                .into_iter()
                .map(|c| (c, (c == MissCause::NoAnswer) as u64))
                .collect(),
            misses_with_steal: 0,
            lockstep: false,
            blackbox: BlackboxReport::default(),
            longest_miss_run: 1,
            warmup_misses: 0,
            stale_torques: 0,
            torque_rejections: TorqueRejections::default(),
            sensor_rejections: None,
            watchdog: WatchdogReport::default(),
            safe_torque: "zero".into(),
            controller_gaps: Some(3),
            controller_answered: None,
            latency_ns: latencies(&plant, Some(&ControllerReport::default())),
            tracking: Some(TrackingSummary {
                rms: 0.5,
                max: f64::NAN,
                settle: 5.0,
            }),
            offline_tracking: None,
            observer_error: None,
            offline_max_abs_diff: Some(0.0),
            faults: Vec::new(),
            pingpong: None,
            allocations_in_cycle: Allocations::of(&plant, None),
            cpu: ByProcess {
                plant: CpuReport::default(),
                controller: None,
            },
            processes: [("plant-proc".to_string(), "exit status 0".to_string())].into(),
            controller_end: Some(EndReason::PlantGone),
            rt: ByProcess {
                plant: Vec::new(),
                controller: Some(Vec::new()),
            },
            environment: Environment::probe(),
            cores: PinnedCores {
                plant: "0".into(),
                controller: "none".into(),
            },
            port_failures: ByProcess {
                plant: PortFailures::default(),
                controller: None,
            },
            steal_ms_per_s: [("0".to_string(), 1.5)].into(),
            files_missing: Vec::new(),
            rss_kb: [("plant-proc".to_string(), RssTrack::default())].into(),
            logger: None,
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
        let v: serde_json::Value = serde_json::from_slice(&text).unwrap();
        assert_eq!(v["wait"], "hybrid");
        assert_eq!(v["controller_end"], "plant-gone");
        assert!(v["latency_ns"]["round_trip"].is_object());
        assert!(v["logger"].is_null() && v["pingpong"].is_null());
    }

    #[test]
    fn a_missing_key_is_an_error_not_a_zero_or_a_none() {
        let v = serde_json::to_value(sample()).unwrap();
        for key in ["cycles", "logger", "controller_gaps"] {
            let mut w = v.clone();
            w.as_object_mut().unwrap().remove(key);
            let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
            let e = e.to_string();
            assert!(e.contains(&format!("missing field `{key}`")), "{key}: {e}");
        }
        let mut w = v.clone();
        w.as_object_mut().unwrap().remove("schema_version");
        let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bench pair's summary.json: no schema_version key (not such a document)"
        );
        let mut w = v.clone();
        w["cpu"].as_object_mut().unwrap().remove("controller");
        assert!(PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).is_err());
        let mut w = v;
        w["schema_version"] = 2.into();
        let e = PairSummary::from_json(&serde_json::to_vec(&w).unwrap()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bench pair's summary.json: schema_version 2, this reader knows 1"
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
        assert_eq!(e, "disk full (the incomplete file was removed)");
        assert!(!path.exists());
        write_whole(&path, || std::fs::write(&path, "whole")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "whole");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
