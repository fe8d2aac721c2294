use std::path::{Path, PathBuf};
use std::time::Duration;

use flexjoint_wire::msg::{flags, MissCause};

use super::*;

/// A fresh folder of this test's own.
fn folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("blackbox-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Cycle `seq`: answered and with telemetry, or (`missed`) neither.
fn row(seq: u64, missed: bool) -> PlantCycle {
    let mut r = PlantCycle {
        t_scheduled_ns: 1_000_000 * seq,
        ..Default::default()
    };
    r.sample.seq = seq;
    r.sample.t_sample_ns = 1_000_000 * seq + 10;
    r.sample.y = seq as f64 * 1e-3;
    r.state.seq = seq;
    r.state.x = [0.5, -1e-300, seq as f64, 2.0];
    if missed {
        r.state.flags = flags::MISS | MissCause::NoAnswer.bits();
        r.state.miss_run = 1;
    } else {
        r.has = has::ANSWER | has::TELEMETRY;
        r.answer.seq = seq;
        r.answer.u = 0.25;
        r.t_answer_seen_ns = r.sample.t_sample_ns + 500;
        r.telemetry.seq = seq;
        r.telemetry.theta = [1.0, 150.0, 7500.0, 125000.0];
    }
    r
}

/// Feeds cycles `seqs` to `rec`, reporting `incidents` before their cycle.
fn feed(rec: &mut FlightRecorder, seqs: std::ops::Range<u64>, incidents: &[u64]) {
    for k in seqs {
        if incidents.contains(&k) {
            rec.incident(k, Incident::SafeState);
        }
        rec.cycle(&row(k, false));
    }
}

/// Waits (outside any cycle) until the writer has handed every ring back;
/// fails rather than hang.
fn writer_idle(rec: &FlightRecorder) {
    for _ in 0..30_000 {
        if rec.rings_at_writer() == 0 {
            return;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("the writer kept a ring for 30 s");
}

/// A dump's seqs, after checking its comment and header.
fn dump_seqs(path: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let comment = lines.next().unwrap();
    assert!(comment.starts_with("# blackbox-"), "{comment}");
    assert_eq!(lines.next(), Some(BLACKBOX_CSV_HEADER));
    lines
        .map(|l| {
            assert_eq!(l.split(',').count(), 29, "{l}");
            l.split(',').next().unwrap().parse().unwrap()
        })
        .collect()
}

#[test]
fn a_ring_holds_the_last_rows_in_order_across_wrap_around() {
    let mut ring = Ring::new(5);
    for k in 0..3 {
        ring.push(&row(k, false));
    }
    let seqs = |r: &Ring| r.iter().map(|c| c.sample.seq).collect::<Vec<_>>();
    assert_eq!(seqs(&ring), [0, 1, 2]);
    for k in 3..12 {
        ring.push(&row(k, false));
    }
    assert_eq!(seqs(&ring), [7, 8, 9, 10, 11]);
    ring.push(&row(12, false));
    assert_eq!(seqs(&ring), [8, 9, 10, 11, 12]);
    ring.clear();
    assert!(seqs(&ring).is_empty());
}

#[test]
fn a_dump_covers_n_cycles_before_the_incident_and_m_after_it() {
    let dir = folder("window");
    let mut rec = FlightRecorder::new(&dir, 10, 5, 4).unwrap();
    feed(&mut rec, 0..50, &[]);
    rec.incident(50, Incident::SafeState);
    for k in 50..80 {
        rec.cycle(&row(k, k < 53));
    }
    let rep = rec.finish().unwrap();
    assert_eq!(
        (rep.before_cycles, rep.after_cycles, rep.incidents),
        (10, 5, 1)
    );
    assert_eq!(rep.dumps.len(), 1, "{rep:?}");
    let d = &rep.dumps[0];
    assert_eq!(d.file, "blackbox-50.csv");
    assert_eq!((d.incident_seq, d.incident.as_str()), (50, "safe_state"));
    assert_eq!(
        (d.rows, d.first_seq, d.last_seq, d.incidents),
        (16, 40, 55, 1)
    );
    assert_eq!(d.error, None);
    assert_eq!(dump_seqs(&dir.join(&d.file)), (40..=55).collect::<Vec<_>>());
    // A missed cycle: no answer, no telemetry, its flags and cause by name.
    let text = std::fs::read_to_string(dir.join(&d.file)).unwrap();
    let missed = text.lines().find(|l| l.starts_with("50,")).unwrap();
    let cells: Vec<&str> = missed.split(',').collect();
    assert_eq!(&cells[4..9], ["", "", "", "", ""], "{missed}");
    assert_eq!((cells[15], cells[16]), ("MISS", "no_answer"), "{missed}");
    assert!(cells[18..].iter().all(|c| c.is_empty()), "{missed}");
    let answered = text.lines().find(|l| l.starts_with("55,")).unwrap();
    assert!(answered.ends_with(",1,150,7500,125000,0,0,0"), "{answered}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bounded_dumps_keep_the_first_ones() {
    let dir = folder("bounded");
    let mut rec = FlightRecorder::new(&dir, 5, 5, 2).unwrap();
    for (i, k) in [20u64, 60, 100, 140].into_iter().enumerate() {
        feed(&mut rec, (k - 20)..k, &[]);
        feed(&mut rec, k..(k + 20), &[k]);
        if i < 2 {
            writer_idle(&rec);
        }
    }
    let rep = rec.finish().unwrap();
    let files: Vec<&str> = rep.dumps.iter().map(|d| d.file.as_str()).collect();
    assert_eq!(files, ["blackbox-20.csv", "blackbox-60.csv"]);
    assert_eq!((rep.incidents, rep.over_limit, rep.writer_busy), (4, 2, 0));
    for k in [100, 140] {
        assert!(!dir.join(format!("blackbox-{k}.csv")).exists());
    }
    assert_eq!(
        dump_seqs(&dir.join(files[1])),
        (55..=65).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_incident_inside_a_pending_window_is_counted_in_the_same_dump() {
    let dir = folder("merged");
    let mut rec = FlightRecorder::new(&dir, 5, 5, 4).unwrap();
    feed(&mut rec, 0..20, &[10, 12, 15]);
    writer_idle(&rec);
    rec.incident(20, Incident::ControllerSilent);
    feed(&mut rec, 20..30, &[]);
    let rep = rec.finish().unwrap();
    let seqs: Vec<(u64, &str, u64)> = rep
        .dumps
        .iter()
        .map(|d| (d.incident_seq, d.incident.as_str(), d.incidents))
        .collect();
    // 12 and 15 fall in 10's window (10..=15); 20 opens a dump of its own.
    assert_eq!(seqs, [(10, "safe_state", 3), (20, "controller_silent", 1)]);
    assert_eq!(rep.incidents, 4);
    assert_eq!(
        dump_seqs(&dir.join("blackbox-10.csv")),
        (5..=15).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn finish_dumps_a_pending_window_with_what_it_has() {
    let dir = folder("pending");
    let mut rec = FlightRecorder::new(&dir, 10, 100, 4).unwrap();
    feed(&mut rec, 0..56, &[50]);
    let rep = rec.finish().unwrap();
    let d = &rep.dumps[0];
    assert_eq!(
        (d.incident_seq, d.first_seq, d.last_seq, d.rows),
        (50, 40, 55, 16)
    );
    assert_eq!(dump_seqs(&dir.join(&d.file)), (40..=55).collect::<Vec<_>>());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn with_the_writer_still_busy_the_dump_is_dropped_and_counted_not_waited_for() {
    let dir = folder("busy");
    // The first dump's file is a FIFO no one reads yet: the writer blocks
    // opening it, holding the first ring.
    let fifo = dir.join("blackbox-10.csv");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|s| s.success()), "mkfifo {}", fifo.display());
    let mut rec = FlightRecorder::new(&dir, 5, 2, 2).unwrap();
    feed(&mut rec, 0..20, &[10]);
    // The spare is in use and the full ring is at the writer.
    feed(&mut rec, 20..40, &[30]);
    let reader = std::thread::spawn(move || std::fs::read_to_string(fifo).unwrap());
    let fifo_text = reader.join().unwrap();
    writer_idle(&rec);
    // The dropped dump gave its place back.
    feed(&mut rec, 40..60, &[50]);
    let rep = rec.finish().unwrap();
    let files: Vec<&str> = rep.dumps.iter().map(|d| d.file.as_str()).collect();
    assert_eq!(files, ["blackbox-10.csv", "blackbox-50.csv"]);
    assert_eq!((rep.incidents, rep.writer_busy, rep.over_limit), (3, 1, 0));
    assert_eq!(fifo_text.lines().count(), 2 + 8, "{fifo_text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_dump_that_cannot_be_written_is_named_and_the_others_are_kept() {
    let dir = folder("unwritable");
    // A folder where the first dump should go.
    std::fs::create_dir(dir.join("blackbox-10.csv")).unwrap();
    let mut rec = FlightRecorder::new(&dir, 5, 2, 4).unwrap();
    feed(&mut rec, 0..20, &[10]);
    writer_idle(&rec);
    feed(&mut rec, 20..40, &[30]);
    let rep = rec.finish().unwrap();
    assert_eq!(rep.dumps.len(), 2);
    let err = rep.dumps[0].error.as_deref().unwrap();
    let path = dir.join("blackbox-10.csv");
    assert!(
        err.starts_with(&format!("cannot write {}: ", path.display())),
        "{err}"
    );
    assert_eq!(rep.dumps[1].error, None);
    assert_eq!(
        dump_seqs(&dir.join("blackbox-30.csv")),
        (25..=32).collect::<Vec<_>>()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_output_folder_is_reported_when_a_dump_is_written() {
    let dir = folder("vanished");
    let mut rec = FlightRecorder::new(&dir, 5, 2, 4).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    feed(&mut rec, 0..20, &[10]);
    let rep = rec.finish().unwrap();
    let err = rep.dumps[0].error.as_deref().unwrap();
    assert!(err.contains("No such file or directory"), "{err}");
}

#[test]
fn bad_settings_are_refused_by_name() {
    let dir = folder("refused");
    let missing = dir.join("no-such-folder");
    let err = FlightRecorder::new(&missing, 10, 5, 4).err().unwrap();
    assert!(err.to_string().contains("not a folder"), "{err}");
    let err = FlightRecorder::new(&dir, MAX_RING_ROWS, 5, 4)
        .err()
        .unwrap();
    assert!(matches!(err, BlackboxError::TooLarge { .. }), "{err}");
    let err = FlightRecorder::new(&dir, 10, 5, MAX_DUMPS + 1)
        .err()
        .unwrap();
    assert!(err.to_string().contains("dumps a run"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_without_incidents_dumps_nothing() {
    let dir = folder("quiet");
    let mut rec = FlightRecorder::new(&dir, 10, 5, 4).unwrap();
    feed(&mut rec, 0..100, &[]);
    let rep = rec.finish().unwrap();
    assert!(rep.dumps.is_empty() && rep.incidents == 0, "{rep:?}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flags_are_named() {
    let f = flags::WARMUP | flags::MISS | flags::SAFE | MissCause::TorqueLate.bits() | (1 << 20);
    assert_eq!(FlagNames(f).to_string(), "WARMUP|MISS|SAFE|0x100000");
    assert_eq!(FlagNames(0).to_string(), "");
}
