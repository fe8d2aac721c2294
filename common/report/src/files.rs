//! The names of every results file a loop process writes: the one list
//! the writers, `bench pair` and the tests read.

/// What plant-proc writes into its `--out` folder (and `bench pair` reads back).
pub const PLANT_REPORT: &str = "plant.json";
pub const PLANT_TRAJECTORY: &str = "plant-trajectory.csv";
/// plant-proc's histograms, each in `<name>.hgrm` and under its name in `latency_ns`.
pub const PLANT_HISTOGRAMS: [&str; 4] = [
    "round_trip",
    "plant_to_controller",
    "controller_to_plant",
    "plant_wake_jitter",
];
/// What controller-proc writes into its `--out` folder.
pub const CONTROLLER_REPORT: &str = "controller.json";
pub const CONTROLLER_TELEMETRY: &str = "controller-telemetry.csv";
pub const CONTROLLER_HISTOGRAMS: [&str; 2] = ["compute", "controller_jitter"];

fn files(report: &str, histograms: &[&str], csv: &str) -> Vec<String> {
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
