//! Every JSON document the project reads back (`document::from_json`):
//! the processes' reports and `bench pair`'s summary.
#![no_main]
use flexjoint_report::document::from_json;
use flexjoint_report::{ControllerReport, LoggerReport, PairSummary, PlantReport};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = from_json::<PlantReport>(data);
    let _ = from_json::<ControllerReport>(data);
    let _ = from_json::<LoggerReport>(data);
    let _ = from_json::<PairSummary>(data);
});
