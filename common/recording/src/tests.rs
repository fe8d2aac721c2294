//! The format's promises: what is written reads back bit for bit; a file
//! cut anywhere, a foreign file and a newer version are refused by name;
//! the merge marks exactly the seqs it cannot vouch for.

use std::path::PathBuf;

use flexjoint_runtime::sink::{has, ControllerCycle, PlantCycle};
use flexjoint_runtime::Spool;
use flexjoint_wire::msg::{SensorSample, Telemetry, TorqueSample};

use crate::format::TRAILER_SIZE;
use crate::*;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("recording-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn meta() -> Meta {
    let mut m = Meta::new("test", "pfx", 1000.0);
    m.started_unix_ns = 1_797_292_110_289_332_595;
    m.started_monotonic_ns = Some(3_127_209_088_244);
    m.scenario_toml = Some("[sim]\nrate = 1000.0\n".into());
    m.notes.push("a note".into());
    m
}

fn row(seq: u64) -> Row {
    let mut r = Row::new(seq);
    r.set_sample(&SensorSample {
        seq,
        sim_time: seq as f64 * 1e-3,
        y: (seq as f64).sin(),
        ..Default::default()
    });
    if !seq.is_multiple_of(3) {
        r.set_torque(&TorqueSample {
            seq,
            u: 1.0 / (seq as f64 + 0.5),
            ..Default::default()
        });
        r.set_telemetry(&Telemetry {
            seq,
            z_hat: [seq as f64 / 7.0; 4],
            eta: 0.1,
            ..Default::default()
        });
    }
    if seq == 17 {
        r.parts |= parts::LOST;
    }
    r
}

fn write(path: &std::path::Path, rows: u64) -> Trailer {
    let mut w = Writer::create(path, &meta()).unwrap();
    for k in 10..10 + rows {
        w.push(&row(k)).unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn a_recording_reads_back_as_written() {
    let path = temp("round.fjr");
    let t = write(&path, 100);
    assert_eq!(
        t,
        Trailer {
            rows: 100,
            first_seq: 10,
            answered: 67,
            lost: 1
        }
    );
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.meta, meta());
    assert_eq!(rec.trailer, t);
    assert_eq!(rec.trailer.last_seq(), Some(109));
    let back: Vec<Row> = rec.rows().unwrap().map(Result::unwrap).collect();
    let want: Vec<Row> = (10..110).map(row).collect();
    assert_eq!(back, want);
    // The size is what the docs say: header, 208 bytes a row, 40 of trailer.
    let header = rec.file_bytes - 100 * ROW_SIZE as u64 - TRAILER_SIZE as u64;
    assert!(header.is_multiple_of(8) && header < 1024, "{header}");
}

#[test]
fn a_cut_recording_is_refused_as_truncated_wherever_it_was_cut() {
    let path = temp("whole.fjr");
    write(&path, 20);
    let bytes = std::fs::read(&path).unwrap();
    let cut = temp("cut.fjr");
    for keep in [
        bytes.len() - 1,
        bytes.len() - TRAILER_SIZE,
        bytes.len() - TRAILER_SIZE - ROW_SIZE,
        bytes.len() - TRAILER_SIZE - 100,
        60,
        20,
    ] {
        std::fs::write(&cut, &bytes[..keep]).unwrap();
        let e = Recording::open(&cut).unwrap_err();
        assert!(
            matches!(e, RecordingError::Truncated { .. }),
            "{keep} bytes: {e}"
        );
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("{}: truncated recording", cut.display())),
            "{msg}"
        );
    }
    // A trailer that does not count the rows there is no trailer.
    let mut extra = bytes.clone();
    extra.splice(
        bytes.len() - TRAILER_SIZE..bytes.len() - TRAILER_SIZE,
        [0u8; ROW_SIZE],
    );
    std::fs::write(&cut, &extra).unwrap();
    let e = Recording::open(&cut).unwrap_err().to_string();
    assert!(
        e.contains("truncated recording: no trailer after 21 whole rows"),
        "{e}"
    );
}

#[test]
fn a_foreign_file_is_refused_by_name() {
    let path = temp("foreign.csv");
    for (content, shown) in [
        (&b"seq,t,y\n0,0,0\n"[..], "\"seq,t,y\\n\""),
        (&b"PK\x03\x04rest of a zip"[..], "\"PK\\x03\\x04rest\""),
        (&b""[..], "nothing (an empty file)"),
    ] {
        std::fs::write(&path, content).unwrap();
        let e = Recording::open(&path).unwrap_err();
        assert!(matches!(e, RecordingError::Foreign { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("not a flexjoint recording") && msg.contains(shown),
            "{msg}"
        );
    }
}

#[test]
fn a_newer_version_is_refused_and_a_bad_row_size_is_corrupt() {
    let path = temp("v.fjr");
    write(&path, 3);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes[8..12].copy_from_slice(&2u32.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let e = Recording::open(&path).unwrap_err();
    assert!(matches!(e, RecordingError::Newer { found: 2, .. }), "{e}");
    assert!(e
        .to_string()
        .contains("format version 2, newer than this build reads (up to 1)"));
    bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
    bytes[12..16].copy_from_slice(&200u32.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let e = Recording::open(&path).unwrap_err().to_string();
    assert!(
        e.contains("corrupt recording: version 1 with rows of 200 bytes"),
        "{e}"
    );
}

#[test]
fn rows_must_follow_on() {
    let path = temp("order.fjr");
    let mut w = Writer::create(&path, &meta()).unwrap();
    w.push(&Row::new(5)).unwrap();
    let e = w.push(&Row::new(7)).unwrap_err().to_string();
    assert!(
        e.ends_with("row seq 7 after 5: rows follow on by one"),
        "{e}"
    );
}

fn plant_cycle(seq: u64) -> PlantCycle {
    let mut c = PlantCycle {
        t_scheduled_ns: 1_000 * seq,
        t_answer_seen_ns: 1_000 * seq + 300,
        has: has::ANSWER,
        ..Default::default()
    };
    c.sample.seq = seq;
    c.sample.t_sample_ns = 1_000 * seq + 10;
    c.sample.y = seq as f64 * 0.25;
    c.state.seq = seq;
    c.state.x = [seq as f64; 4];
    c
}

fn controller_cycle(seq: u64) -> ControllerCycle {
    let mut c = ControllerCycle {
        coasted: 0,
        ..Default::default()
    };
    c.sample = plant_cycle(seq).sample;
    c.torque.seq = seq;
    c.torque.u = -(seq as f64);
    c.telemetry.seq = seq;
    c.telemetry.eta = seq as f64;
    c
}

#[test]
fn the_merge_joins_by_seq_and_marks_what_the_controller_stream_dropped() {
    let (pp, cp, out) = (temp("m.plant.fjs"), temp("m.ctl.fjs"), temp("m.fjr"));
    let mut plant = Spool::<PlantCycle>::create(&pp, 64).unwrap();
    for k in 0..10 {
        plant.push(&plant_cycle(k));
    }
    plant.finish().unwrap();
    // The controller never saw 3; its ring dropped one row between 5 and 8
    // (6 or 7: the merge cannot tell which, so both are lost).
    let mut ctl = Spool::<ControllerCycle>::paused(&cp, 5).unwrap();
    for k in [0, 1, 2, 4, 5, 6] {
        ctl.push(&controller_cycle(k));
    }
    assert_eq!(ctl.dropped, 1, "6 found the ring full");
    ctl.start().unwrap();
    while ctl.room() < 5 {
        std::thread::yield_now();
    }
    ctl.push(&ControllerCycle {
        coasted: 1,
        ..controller_cycle(8)
    });
    ctl.push(&controller_cycle(9));
    ctl.finish().unwrap();
    let m = merge(&pp, &cp, meta(), &out, 1000).unwrap();
    assert_eq!(m.trailer.rows, 10);
    assert_eq!(m.trailer.lost, 2);
    assert_eq!(m.controller.dropped, 1);
    let rec = Recording::open(&out).unwrap();
    assert!(rec
        .meta
        .notes
        .iter()
        .any(|n| n.contains("controller's stream dropped 1 rows")));
    let rows: Vec<Row> = rec.rows().unwrap().map(Result::unwrap).collect();
    let answered: Vec<u64> = rows
        .iter()
        .filter(|r| r.answered())
        .map(|r| r.seq)
        .collect();
    assert_eq!(answered, [0, 1, 2, 4, 5, 8, 9]);
    let lost: Vec<u64> = rows.iter().filter(|r| r.lost()).map(|r| r.seq).collect();
    assert_eq!(lost, [6, 7]);
    let r8 = rows[8];
    assert!(r8.complete_answer() && r8.has(parts::STATE | parts::PLANT_SAW_ANSWER));
    assert_eq!(
        (r8.u, r8.eta, r8.x[0], r8.wake_ns, r8.answer_ns),
        (-8.0, 8.0, 8.0, 10, 290)
    );
    assert!(!rows[3].answered() && rows[3].has(parts::SAMPLE | parts::STATE));
}

#[test]
fn after_a_controller_stream_cut_short_every_seq_is_lost() {
    let (pp, cp, out) = (temp("c.plant.fjs"), temp("c.ctl.fjs"), temp("c.fjr"));
    let mut plant = Spool::<PlantCycle>::create(&pp, 64).unwrap();
    for k in 0..6 {
        plant.push(&plant_cycle(k));
    }
    plant.finish().unwrap();
    let mut ctl = Spool::<ControllerCycle>::create(&cp, 64).unwrap();
    for k in 0..3 {
        ctl.push(&controller_cycle(k));
    }
    ctl.finish().unwrap();
    // The trailer gone: the controller was killed before it closed its stream.
    let len = std::fs::metadata(&cp).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&cp)
        .unwrap()
        .set_len(len - 32)
        .unwrap();
    let m = merge(&pp, &cp, meta(), &out, 1000).unwrap();
    assert!(!m.controller.closed && m.plant.closed);
    let rows: Vec<Row> = Recording::open(&out)
        .unwrap()
        .rows()
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let lost: Vec<u64> = rows.iter().filter(|r| r.lost()).map(|r| r.seq).collect();
    assert_eq!(lost, [3, 4, 5]);
}

#[test]
fn a_seq_past_the_run_is_refused_before_the_merge_writes_up_to_it() {
    // Found by the merge fuzz target: a slot claiming seq 2^60 had the
    // merge write a row for every seq up to it (a hang, then a full disk).
    let (pp, cp, out) = (temp("p.plant.fjs"), temp("p.ctl.fjs"), temp("p.fjr"));
    let mut plant = Spool::<PlantCycle>::create(&pp, 64).unwrap();
    for k in [0, 1, 1 << 60] {
        plant.push(&plant_cycle(k));
    }
    plant.finish().unwrap();
    let mut ctl = Spool::<ControllerCycle>::create(&cp, 64).unwrap();
    ctl.push(&controller_cycle(0));
    ctl.finish().unwrap();
    let e = merge(&pp, &cp, meta(), &out, 1000).unwrap_err();
    assert!(
        matches!(e, MergeError::PastTheRun { got, cycles: 1000, .. } if got == 1 << 60),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("past the 1000 cycles the run can have had"),
        "{e}"
    );
    assert!(
        std::fs::metadata(&out).unwrap().len() < 64 * 1024,
        "it stopped there"
    );
    // The controller's stream is held to the same bound.
    let mut ctl = Spool::<ControllerCycle>::create(&cp, 64).unwrap();
    ctl.push(&controller_cycle(1000));
    ctl.finish().unwrap();
    let mut plant = Spool::<PlantCycle>::create(&pp, 64).unwrap();
    plant.push(&plant_cycle(0));
    plant.finish().unwrap();
    let e = merge(&pp, &cp, meta(), &out, 1000).unwrap_err().to_string();
    assert!(e.contains("seq 1000, past the 1000 cycles"), "{e}");
}

#[test]
fn a_spool_of_the_wrong_kind_is_refused() {
    let (pp, out) = (temp("w.plant.fjs"), temp("w.fjr"));
    Spool::<PlantCycle>::create(&pp, 4)
        .unwrap()
        .finish()
        .unwrap();
    let e = merge(&pp, &pp, meta(), &out, 1000).unwrap_err().to_string();
    assert!(e.contains("not a controller spool file"), "{e}");
}

#[test]
fn utc_dates_are_right() {
    assert_eq!(format::utc(0), "1970-01-01T00:00:00Z");
    assert_eq!(format::utc(951_782_400), "2000-02-29T00:00:00Z");
    assert_eq!(format::utc(1_798_761_599), "2026-12-31T23:59:59Z");
}
