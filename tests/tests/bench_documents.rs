//! Every JSON document a `bench` command writes is a typed
//! [`Document`]: one of another `schema_version`, or of none, is refused
//! naming what it was read as and the version found, never misread. (Each
//! command's own test reads its real file back as its type.)

use bench::commands::{
    design::DesignJson, jitter::vs_cyclictest::VsCyclictest, jitter::JitterReport, link,
    replay::report::ReplayJson, rtcheck::RtCheck, sim::SimSummary, soak::Soak, sweep::Sweep,
    transports::TransportsReport,
};
use bench::watch::stats::Snapshot;
use common::report::document::{self, Document};
use common::report::{ControllerReport, PairSummary, PlantReport};
use flexjoint_study::{robust::Robust, tune::Tuned};

fn refused_by_name<D: Document>() -> &'static str {
    for found in [0, D::SCHEMA_VERSION + 1] {
        let text = format!(r#"{{"schema_version": {found}, "anything": 1}}"#);
        let e = document::from_json::<D>(text.as_bytes()).err().unwrap();
        assert_eq!(
            e.to_string(),
            format!(
                "{}: schema_version {found}, this reader knows {}",
                D::WHAT,
                D::SCHEMA_VERSION
            )
        );
    }
    let e = document::from_json::<D>(br#"{"rows": []}"#).err().unwrap();
    assert_eq!(
        e.to_string(),
        format!("{}: no schema_version key (not such a document)", D::WHAT)
    );
    D::WHAT
}

#[test]
fn every_document_refuses_another_schema_version_naming_itself() {
    let names = [
        refused_by_name::<PairSummary>(),
        refused_by_name::<PlantReport>(),
        refused_by_name::<ControllerReport>(),
        refused_by_name::<SimSummary>(),
        refused_by_name::<DesignJson>(),
        refused_by_name::<RtCheck>(),
        refused_by_name::<JitterReport>(),
        refused_by_name::<VsCyclictest>(),
        refused_by_name::<TransportsReport>(),
        refused_by_name::<Sweep>(),
        refused_by_name::<Soak>(),
        refused_by_name::<Robust>(),
        refused_by_name::<Tuned>(),
        refused_by_name::<Snapshot>(),
        refused_by_name::<link::Report>(),
        refused_by_name::<ReplayJson>(),
    ];
    // Each names its own command, so that an error says which file it was.
    let mut unique = names.to_vec();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), names.len(), "{names:?}");
}

#[test]
fn a_file_that_is_not_json_is_named_with_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sweep.json");
    std::fs::write(&path, "not json").unwrap();
    let e = document::read::<Sweep>(&path).err().unwrap().to_string();
    assert!(
        e.starts_with(&format!(
            "{}: bench sweep's sweep.json: not JSON",
            path.display()
        )),
        "{e}"
    );
}
