//! The names of every results file a loop process writes: the one list
//! the writers, `bench pair` and the tests read.

use serde::{Deserialize, Serialize};

/// A timed leg of the cycle: one histogram, one `<name>.hgrm`, one key of
/// `latency_ns` in the reports and in `summary.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Leg {
    /// Sensor sample sent to torque applied, on the plant's clock: answers
    /// in time only.
    RoundTrip,
    /// Every measured cycle (coordinated omission left in): answers in
    /// time at their round trip, late answers at when the plant had them,
    /// unanswered cycles at the time to the next sample (at least).
    RoundTripAllCycles,
    PlantToController,
    /// The sensor leg's first part, on the plant's clock: from the
    /// sample's stamp until its send returned (the write into the loaned
    /// sample and iceoryx2's publish).
    SensorPublish,
    /// The sensor leg's last part, on the controller's clock: from the
    /// start of the poll that found the sample until its stamp (iceoryx2's
    /// receive, the copy out and the sample's release). What is left of
    /// the leg is the handover between the processes.
    SensorReceive,
    /// Sample received to torque sent, in the controller.
    Compute,
    ControllerToPlant,
    /// The torque leg's first part, in the controller: as [`Leg::SensorPublish`].
    TorquePublish,
    /// The torque leg's last part, in the plant: as [`Leg::SensorReceive`].
    TorqueReceive,
    /// The plant's wake-up: actual minus scheduled t_k.
    PlantWakeJitter,
    /// The controller's inter-arrival time minus the period.
    ControllerJitter,
}

impl Leg {
    /// Every leg, in the order the summary shows them.
    pub const ALL: [Leg; 11] = [
        Leg::RoundTrip,
        Leg::RoundTripAllCycles,
        Leg::PlantToController,
        Leg::SensorPublish,
        Leg::SensorReceive,
        Leg::Compute,
        Leg::ControllerToPlant,
        Leg::TorquePublish,
        Leg::TorqueReceive,
        Leg::PlantWakeJitter,
        Leg::ControllerJitter,
    ];

    /// Its name in files and JSON keys.
    pub fn name(self) -> &'static str {
        match self {
            Leg::RoundTrip => "round_trip",
            Leg::RoundTripAllCycles => "round_trip_all_cycles",
            Leg::PlantToController => "plant_to_controller",
            Leg::SensorPublish => "sensor_publish",
            Leg::SensorReceive => "sensor_receive",
            Leg::Compute => "compute",
            Leg::ControllerToPlant => "controller_to_plant",
            Leg::TorquePublish => "torque_publish",
            Leg::TorqueReceive => "torque_receive",
            Leg::PlantWakeJitter => "plant_wake_jitter",
            Leg::ControllerJitter => "controller_jitter",
        }
    }
}

impl Leg {
    /// Its name on screen (`bench top`).
    pub fn label(self) -> &'static str {
        match self {
            Leg::RoundTrip => "round trip",
            Leg::RoundTripAllCycles => "round trip (all cycles)",
            Leg::PlantToController => "plant→controller",
            Leg::SensorPublish => "sensor publish",
            Leg::SensorReceive => "sensor receive",
            Leg::Compute => "compute",
            Leg::ControllerToPlant => "controller→plant",
            Leg::TorquePublish => "torque publish",
            Leg::TorqueReceive => "torque receive",
            Leg::PlantWakeJitter => "plant wake-up jitter",
            Leg::ControllerJitter => "controller jitter",
        }
    }
}

impl Leg {
    /// A part of a leg (its publish or its receive), not a leg of its own:
    /// on the first screen's table, not on the latency plot.
    pub fn is_part(self) -> bool {
        matches!(
            self,
            Leg::SensorPublish | Leg::SensorReceive | Leg::TorquePublish | Leg::TorqueReceive
        )
    }
}

impl std::fmt::Display for Leg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What plant-proc writes into its `--out` folder (and `bench pair` reads back).
pub const PLANT_REPORT: &str = "plant.json";
pub const PLANT_TRAJECTORY: &str = "plant-trajectory.csv";
/// plant-proc's histograms, each in `<name>.hgrm` and under its name in `latency_ns`.
pub const PLANT_HISTOGRAMS: [Leg; 7] = [
    Leg::RoundTrip,
    Leg::RoundTripAllCycles,
    Leg::PlantToController,
    Leg::ControllerToPlant,
    Leg::PlantWakeJitter,
    Leg::SensorPublish,
    Leg::TorqueReceive,
];
/// What controller-proc writes into its `--out` folder.
pub const CONTROLLER_REPORT: &str = "controller.json";
pub const CONTROLLER_TELEMETRY: &str = "controller-telemetry.csv";
pub const CONTROLLER_HISTOGRAMS: [Leg; 4] = [
    Leg::Compute,
    Leg::ControllerJitter,
    Leg::SensorReceive,
    Leg::TorquePublish,
];

fn files(report: &str, histograms: &[Leg], csv: &str) -> Vec<String> {
    std::iter::once(report.to_string())
        .chain(histograms.iter().map(|h| format!("{h}.hgrm")))
        .chain(std::iter::once(csv.to_string()))
        .collect()
}

/// Every file plant-proc writes into `--out`.
pub fn plant_files() -> Vec<String> {
    files(PLANT_REPORT, &PLANT_HISTOGRAMS, PLANT_TRAJECTORY)
}

/// Every file controller-proc writes into `--out`.
pub fn controller_files() -> Vec<String> {
    files(
        CONTROLLER_REPORT,
        &CONTROLLER_HISTOGRAMS,
        CONTROLLER_TELEMETRY,
    )
}

/// What `bench pair` writes into its results folder beside the processes'
/// files: the scenario alone (for people and `bench sim --config`), the
/// whole loop as the processes were given it, and its own results.
pub const CONFIG: &str = "config.toml";
pub const SPEC: &str = "spec.toml";
pub const PAIR_SUMMARY: &str = "summary.json";
/// The plant's record joined with the controller's telemetry, in `bench sim`'s columns.
pub const PAIR_TRAJECTORY: &str = "trajectory.csv";
pub const LATENCY_PLOT: &str = "latency.png";
pub const RESPONSE_PLOT: &str = "response.png";
/// `bench pair --pingpong`'s histograms, each in `<name>.hgrm`: paced like the loop, and back to back.
pub const PINGPONG_HISTOGRAMS: [&str; 2] = ["pingpong_round_trip", "pingpong_back_to_back"];
/// Each process's stderr, as `bench pair` kept it.
pub const PLANT_LOG: &str = "plant.log";
pub const CONTROLLER_LOG: &str = "controller.log";
pub const LOGGER_LOG: &str = "logger.log";
/// logger-proc's files under `bench pair --logger`.
pub const LOGGER_CSV: &str = "logger.csv";
pub const LOGGER_REPORT: &str = "logger.csv.json";

/// The files of bench's other commands.
pub const SWEEP_REPORT: &str = "sweep.json";
pub const SWEEP_PLOT: &str = "sweep.png";
pub const SOAK_REPORT: &str = "soak.json";
pub const TRANSPORTS_REPORT: &str = "transports.json";
pub const TRANSPORTS_PLOT: &str = "transports.png";
pub const JITTER_REPORT: &str = "jitter.json";
/// `bench jitter`'s histograms (`<name>.hgrm`): wake-up latency, and the
/// times the CPU was taken from a spinning thread.
pub const JITTER_HISTOGRAM: &str = "jitter";
pub const CPU_GAPS_HISTOGRAM: &str = "cpu_gaps";
/// cyclictest's histogram format.
pub const JITTER_TEXT: &str = "histogram.txt";
pub const JITTER_PLOT: &str = "jitter.png";
/// `bench jitter --vs-cyclictest`: both distributions, round by round, and their ratios.
pub const VS_CYCLICTEST_REPORT: &str = "vs_cyclictest.json";
