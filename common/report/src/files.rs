//! The names of every results file a loop process writes: the one list
//! the writers, `bench pair` and the tests read.

use serde::{Deserialize, Serialize};

/// A timed leg of the cycle: one histogram, one `<name>.hgrm`, one key of
/// `latency_ns` in the reports and in `summary.json`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Leg {
    /// Sensor sample sent to torque applied, on the plant's clock.
    RoundTrip,
    PlantToController,
    /// Sample received to torque sent, in the controller.
    Compute,
    ControllerToPlant,
    /// The plant's wake-up: actual minus scheduled t_k.
    PlantWakeJitter,
    /// The controller's inter-arrival time minus the period.
    ControllerJitter,
}

impl Leg {
    /// Every leg, in the order the summary shows them.
    pub const ALL: [Leg; 6] = [
        Leg::RoundTrip,
        Leg::PlantToController,
        Leg::Compute,
        Leg::ControllerToPlant,
        Leg::PlantWakeJitter,
        Leg::ControllerJitter,
    ];

    /// Its name in files and JSON keys.
    pub fn name(self) -> &'static str {
        match self {
            Leg::RoundTrip => "round_trip",
            Leg::PlantToController => "plant_to_controller",
            Leg::Compute => "compute",
            Leg::ControllerToPlant => "controller_to_plant",
            Leg::PlantWakeJitter => "plant_wake_jitter",
            Leg::ControllerJitter => "controller_jitter",
        }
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
pub const PLANT_HISTOGRAMS: [Leg; 4] = [
    Leg::RoundTrip,
    Leg::PlantToController,
    Leg::ControllerToPlant,
    Leg::PlantWakeJitter,
];
/// What controller-proc writes into its `--out` folder.
pub const CONTROLLER_REPORT: &str = "controller.json";
pub const CONTROLLER_TELEMETRY: &str = "controller-telemetry.csv";
pub const CONTROLLER_HISTOGRAMS: [Leg; 2] = [Leg::Compute, Leg::ControllerJitter];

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
