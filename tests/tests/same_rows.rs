//! examples/remote/same_rows.py, the remote demo's check of what a logger
//! on domain B holds of the loop a logger on domain A recorded, on made-up
//! CSVs: it passes every loss B's logger counted (a plant-state lost, a
//! telemetry lost, the row then filled with NaN and 0 as logger-proc
//! writes it) and fails every value or loss it did not. The live demo
//! meets these only on a loaded machine (issue 27's CI: 12 rows without
//! the telemetry A had, which the check once took for wrong values).

use std::path::Path;
use std::process::Command;

use common::report::logger_csv::{COLUMNS, HEADER};

/// The columns the telemetry fills (logger-proc's csv_out.rs).
const TEL: [&str; 14] = [
    "yr",
    "z_hat1",
    "z_hat2",
    "z_hat3",
    "z_hat4",
    "theta1",
    "theta2",
    "theta3",
    "theta4",
    "eta",
    "s",
    "t_recv_ns",
    "t_send_ns",
    "compute_ns",
];

type Row = Vec<String>;

fn col(name: &str) -> usize {
    HEADER.split(',').position(|h| h == name).unwrap()
}

/// Row `seq` as A logs it: every 7th cycle unanswered (no telemetry).
fn a_row(seq: u64) -> Row {
    let mut r: Row = HEADER
        .split(',')
        .enumerate()
        .map(|(i, _)| format!("{}", seq as f64 * 0.001 + i as f64 * 0.25))
        .collect();
    r[0] = seq.to_string();
    for c in ["flags", "miss_run", "t_sample_ns", "t_torque_ns"] {
        r[col(c)] = (seq * 1000 + col(c) as u64).to_string();
    }
    for c in ["t_recv_ns", "t_send_ns", "compute_ns"] {
        r[col(c)] = (seq * 1000 + col(c) as u64 + 1).to_string();
    }
    if seq % 7 == 3 {
        without_telemetry(&mut r);
    }
    r
}

/// As logger-proc writes a row whose telemetry never came.
fn without_telemetry(r: &mut Row) {
    for c in TEL {
        r[col(c)] = if c.ends_with("_ns") { "0" } else { "NaN" }.into();
    }
}

fn no_telemetry(r: &Row) -> bool {
    r[col("t_send_ns")] == "0"
}

/// What B's logger counted: plant-states lost, and rows without telemetry
/// it wrote but left out of its count (0 for an honest logger).
#[derive(Clone, Copy)]
struct Counted {
    lost_ps: u64,
    uncounted_without_telemetry: usize,
}

const HONEST: Counted = Counted {
    lost_ps: 2,
    uncounted_without_telemetry: 0,
};

/// One logger's CSV and its report beside it (`<csv>.json`, the fields
/// same_rows.py reads).
fn write_logger(path: &Path, rows: &[Row], counted: Counted) {
    let mut text = format!("{HEADER}\n");
    for r in rows {
        text += &r.join(",");
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
    let seqs: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    let report = serde_json::json!({
        "plant_state": {
            "missed": counted.lost_ps,
            "first_seq": seqs.first(),
            "last_seq": seqs.last(),
        },
        "rows_without_telemetry": rows.iter().filter(|r| no_telemetry(r)).count()
            - counted.uncounted_without_telemetry,
    });
    let json = format!("{}.json", path.display());
    std::fs::write(json, report.to_string()).unwrap();
}

/// same_rows.py on A's 100 rows and `b`: its exit code and what it said.
fn check(b: &[Row], counted: Counted) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let a: Vec<Row> = (0..100).map(a_row).collect();
    let (a_csv, b_csv) = (dir.path().join("local.csv"), dir.path().join("remote.csv"));
    let a_counted = Counted {
        lost_ps: 0,
        ..HONEST
    };
    write_logger(&a_csv, &a, a_counted);
    write_logger(&b_csv, b, counted);
    let out = Command::new("python3")
        .arg(integration_tests::workspace().join("examples/remote/same_rows.py"))
        .args([&a_csv, &b_csv])
        .output()
        .expect("python3 (the remote demo's check is Python)");
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.code().unwrap_or(-1), said)
}

/// B as a loaded link leaves it: plant-states 10 and 11 lost, the
/// telemetry of 20, 21 and 38 lost (38 and the lost 10 are unanswered on
/// A already).
fn b_loaded() -> Vec<Row> {
    (0..100)
        .filter(|s| ![10, 11].contains(s))
        .map(|s| {
            let mut r = a_row(s);
            if [20, 21, 38].contains(&s) {
                without_telemetry(&mut r);
            }
            r
        })
        .collect()
}

#[test]
fn every_loss_b_counted_passes() {
    let _one = integration_tests::one_loop();
    assert!(no_telemetry(&a_row(10)) && no_telemetry(&a_row(38)));
    let (code, said) = check(&b_loaded(), HONEST);
    assert_eq!(code, 0, "{said}");
    assert!(
        said.contains("B lacks 2 (its logger counted 2 plant-states lost")
            && said.contains("2 rows on B without the telemetry A has (its logger counted 2 more")
            && said.contains("0 rows with a value other than A's"),
        "{said}"
    );
    // Byte for byte A's passes too.
    let all = Counted {
        lost_ps: 0,
        ..HONEST
    };
    let (code, said) = check(&(0..100).map(a_row).collect::<Vec<_>>(), all);
    assert_eq!(code, 0, "{said}");
}

#[test]
fn a_value_or_a_loss_b_did_not_count_fails() {
    let _one = integration_tests::one_loop();
    type Tamper = fn(&mut Vec<Row>) -> Counted;
    let cases: [(&str, Tamper, &str); 6] = [
        (
            "a plant-state cell of a row filled for lost telemetry",
            |b| {
                b[18][col("y")] = "0.5".into();
                HONEST
            },
            "1 rows with a value other than A's (first [20])",
        ),
        (
            "a telemetry cell that is neither A's nor the fill",
            |b| {
                b[18][col("eta")] = "1.5".into();
                HONEST
            },
            "1 rows with a value other than A's (first [20])",
        ),
        (
            "a row half filled",
            |b| {
                b[40][col("t_send_ns")] = "0".into();
                HONEST
            },
            "1 rows with a value other than A's (first [42])",
        ),
        (
            "a row without telemetry the logger did not count",
            |b| {
                without_telemetry(&mut b[51]);
                Counted {
                    uncounted_without_telemetry: 1,
                    ..HONEST
                }
            },
            "3 rows on B without the telemetry A has (its logger counted 2 more",
        ),
        (
            "a row lost that the logger did not count",
            |b| {
                b.remove(60);
                HONEST
            },
            "B lacks 3 (its logger counted 2 plant-states lost",
        ),
        (
            "a row only on B",
            |b| {
                b.push(a_row(100));
                HONEST
            },
            "1 only on B",
        ),
    ];
    for (what, tamper, names) in cases {
        let mut b = b_loaded();
        let counted = tamper(&mut b);
        let (code, said) = check(&b, counted);
        assert_eq!(code, 1, "{what}: {said}");
        assert!(
            said.contains("the guarantee does not hold") && said.contains(names),
            "{what}: {said}"
        );
    }
}

/// The quoted names in `text` after each `open` up to the next `close`.
fn quoted_after(text: &str, open: &str, close: char) -> Vec<String> {
    let mut names = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find(open) {
        let tail = &rest[at + open.len()..];
        let body = &tail[..tail.find(close).unwrap_or(tail.len())];
        names.extend(body.split('"').skip(1).step_by(2).map(String::from));
        rest = tail;
    }
    names
}

#[test]
fn same_rows_py_names_only_columns_of_the_logger_csv_and_fills_the_telemetry_ones() {
    let _one = integration_tests::one_loop();
    let py = std::fs::read_to_string(
        integration_tests::workspace().join("examples/remote/same_rows.py"),
    )
    .unwrap();
    // The cells it reads of a row (`r["seq"]`), and its set of telemetry
    // columns (`TEL = {...}`): each a column of the report crate's header.
    let cells = quoted_after(&py, "r[", ']');
    let tel = quoted_after(&py, "TEL = {", '}');
    assert!(cells.contains(&"seq".to_string()), "{cells:?}");
    for name in cells.iter().chain(&tel) {
        assert!(
            COLUMNS.contains(&name.as_str()),
            "same_rows.py reads '{name}', no column of {HEADER}"
        );
    }
    let mut tel: Vec<&str> = tel.iter().map(String::as_str).collect();
    let mut ours = TEL.to_vec();
    tel.sort_unstable();
    ours.sort_unstable();
    assert_eq!(tel, ours, "same_rows.py's TEL is this test's");
}
