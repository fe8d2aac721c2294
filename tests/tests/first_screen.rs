//! What a newcomer sees first: `bench pair`'s verdict leads its screen and
//! is computed from the run (its figures are the summary's), a run that
//! stopped early is never "bit for bit", the README's `--pingpong` rows and
//! ratio line are the summary's, and every `--out` creates a folder that is
//! not there.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::msg::MissCause;
use common::report::summary::PingPongSummary;
use common::report::{self, PairSummary, Verdict};
use common::wait::WaitStrategy;
use flexjoint_launch::{Launch, Role};
use integration_tests::{answered_at_or_after, bin, wait_for_plant_state};

/// `bench pair ARGS… --out <dir>` as a user runs it (the table, not
/// `--json`): its stdout, and the summary.json it left.
fn pair_screen(dir: &Path, args: &[&str]) -> (String, PairSummary) {
    let out = Command::new(bin("bench"))
        .arg("pair")
        .args(args)
        .arg("--out")
        .arg(dir)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let summary = PairSummary::read(&dir.join(report::PAIR_SUMMARY))
        .unwrap_or_else(|e| panic!("{e}\n{stdout}\n{stderr}"));
    (stdout, summary)
}

/// The verdict's lines: those right after the header, up to the first
/// blank line.
fn verdict_lines(screen: &str) -> Vec<&str> {
    let mut lines = screen.lines();
    let header = lines.next().unwrap_or_default();
    assert!(header.starts_with("bench pair: "), "{screen}");
    lines
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect()
}

#[test]
fn a_lockstep_run_s_verdict_says_met_and_the_same_trajectory_as_offline() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-screen-lockstep-{}", std::process::id());
    let (screen, s) = pair_screen(
        dir.path(),
        &["--prefix", &prefix, "--lockstep", "--duration", "1"],
    );
    let v = verdict_lines(&screen);
    assert_eq!(v.len(), 2, "met: budget and tracking only\n{screen}");
    assert!(v[0].starts_with("verdict: lockstep"), "{screen}");
    assert!(v[0].contains(" MET: "), "{screen}");
    assert!(
        v[0].contains(&format!(
            "{} of {} samples answered",
            s.plant.cycles, s.plant.cycles
        )),
        "{screen}"
    );
    assert!(s.same_as_offline(), "{:?}", s.offline_difference);
    let (t, o) = (s.tracking.unwrap(), s.offline_tracking.unwrap());
    assert_eq!(t.rms, o.rms, "lockstep is the offline loop");
    assert!(v[1].starts_with("tracking: "), "{screen}");
    assert!(v[1].contains(&format!("{:.3e} rad", t.rms)), "{screen}");
    assert!(v[1].contains("(1.00×)"), "{screen}");
    assert!(v[1].contains("bit for bit"), "{screen}");
    // The tables come after it.
    let table = screen.find("  leg ").expect("the latency table");
    assert!(screen.find("verdict: ").unwrap() < table, "{screen}");
}

/// `--wait auto` (the default) says what it chose and why in one line, and
/// both processes ran that: hybrid, the same naps, a margin each learned
/// within its clamp (`--wait hybrid` as given: `cycle_syscalls.rs`).
#[test]
fn auto_says_what_it_chose_and_both_processes_run_it() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-screen-auto-{}", std::process::id());
    let (screen, s) = pair_screen(dir.path(), &["--prefix", &prefix, "--duration", "1"]);
    let why = s.wait_choice.as_deref().expect("auto says why");
    assert!(why.starts_with("auto chose hybrid"), "{why}");
    let line = screen
        .lines()
        .find(|l| l.trim_start().starts_with("wait: "))
        .expect("the wait line");
    assert!(line.contains(why), "{screen}");
    assert_eq!(s.plant.wait, WaitStrategy::Hybrid);
    let c = s.controller.as_ref().expect("controller.json");
    let (p, ch) = (s.plant.hybrid.unwrap(), c.hybrid.unwrap());
    assert_eq!(p.sleep_slice_ns, ch.sleep_slice_ns, "one choice for both");
    let spec = common::spec::LoopSpec::from_file(&dir.path().join(report::SPEC)).unwrap();
    assert_eq!((spec.sleep_slice_us * 1e3) as u64, p.sleep_slice_ns);
    assert_eq!(
        why.contains("naps of at most"),
        p.sleep_slice_ns > 0,
        "{why}"
    );
    for (who, h) in [("plant", p), ("controller", ch)] {
        let l = h
            .learned
            .unwrap_or_else(|| panic!("{who} learned no margin"));
        assert!(l.windows >= 1, "{who}: {l:?}");
        assert!(
            (l.floor_ns..=l.ceiling_ns).contains(&l.margin_ns),
            "{who}: {l:?}"
        );
        assert!(
            line.contains(&format!("{who} {:.1} µs", l.margin_ns as f64 / 1e3)),
            "{screen}"
        );
    }
}

/// A loop that stopped early is not the offline loop bit for bit, though
/// every row it has is the offline run's: the screen says how many of the
/// offline loop's cycles it ran.
#[test]
fn a_lockstep_run_whose_controller_is_killed_stopped_after_n_of_m_cycles_not_bit_for_bit() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-screen-short-{}", std::process::id());
    let mut spec = flexjoint_launch::default_spec(prefix.clone(), 1000.0, 5.0);
    spec.lockstep = true;
    spec.controller_timeout_s = 0.5;
    let mut run = Launch::new(spec).out(dir.path()).start().unwrap();
    wait_for_plant_state(
        &prefix,
        "answered cycle past 100",
        Duration::from_secs(30),
        answered_at_or_after(100),
    );
    run.kill(Role::Controller).unwrap();
    let done = run.wait(&mut |_| {});
    let s = done
        .summary
        .as_ref()
        .expect("plant.json and its trajectory");
    let ran = s.plant.cycles;
    assert!((100..5000).contains(&ran), "{ran} cycles");
    assert_eq!(done.rows.len() as u64, ran, "every cycle run recorded");
    let d = s.offline_difference.expect("the trajectory was written");
    assert_eq!((d.rows, d.against_rows, d.max_abs_diff), (ran, 5000, 0.0));
    let tracking = Verdict::of(s).tracking;
    assert!(!tracking.contains("bit for bit"), "{tracking}");
    assert!(
        tracking.contains(&format!("stopped after {ran} of 5000 cycles")),
        "{tracking}"
    );
}

#[test]
fn an_injected_compute_delay_is_counted_as_compute_long_and_the_screen_says_the_summary_s_verdict()
{
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-screen-compute-{}", std::process::id());
    // Every other answer computed for 900 µs against a 300 µs budget.
    let (screen, s) = pair_screen(
        dir.path(),
        &[
            "--prefix",
            &prefix,
            "--rate",
            "1000",
            "--duration",
            "1",
            "--budget-us",
            "300",
            "--warmup-cycles",
            "0",
            "--controller-extra",
            "--inject-delay-us 900 --inject-every 2",
        ],
    );
    // Counted under its cause whatever else the machine adds. Which cause
    // leads, and so which advice comes, depends on the machine's own misses
    // too (a loaded CI runner's late wake-ups can outnumber these): the
    // advice for each lead is the verdict's unit tests' to check.
    let compute_long = s.plant.misses_by_cause[&MissCause::ComputeLong];
    assert!(compute_long > 0, "{:?}", s.plant.misses_by_cause);
    let compute = s
        .leg(report::Leg::Compute)
        .expect("the controller's compute leg");
    assert!(compute.max >= 900_000, "{compute:?}");
    let v = verdict_lines(&screen);
    // The screen says what the summary it wrote says, line for line.
    let expected = Verdict::of(&s);
    assert_eq!(v, expected.lines().collect::<Vec<_>>(), "{screen}");
    assert_eq!(
        v.len(),
        4,
        "missed: budget, causes, tracking, next\n{screen}"
    );
    assert!(
        v[0].starts_with(&format!(
            "verdict: budget 300 µs at 1000 Hz MISSED: {} of {} measured cycles late",
            s.plant.deadline_misses,
            s.measured_cycles()
        )),
        "{screen}"
    );
    assert!(
        v[1].contains(&format!(
            "{compute_long} compute_long (the controller's step running past the budget)"
        )),
        "{screen}"
    );
    assert!(v[2].starts_with("tracking: "), "{screen}");
    assert!(v[3].starts_with("next: "), "{screen}");
}

/// A row of the latency table: its label and its seven values as printed.
fn table_row<'a>(screen: &'a str, label: &str) -> Vec<&'a str> {
    let line = screen
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with(label))
        .unwrap_or_else(|| panic!("no row {label:?}\n{screen}"));
    let values: Vec<&str> = line[label.len()..].split_whitespace().collect();
    assert_eq!(values.len(), 7, "min to max: {line}");
    values
}

/// A latency as the table prints it: µs with two decimals.
fn row_of(l: &common::stats::Summary) -> Vec<String> {
    [l.min, l.p50, l.p90, l.p99, l.p999, l.p9999, l.max]
        .map(|ns| format!("{:.2}", ns as f64 / 1e3))
        .to_vec()
}

/// The ratio line under the table: the loop's p50 over each ping-pong's,
/// as the summary holds them and as their p50s give them (to its rounding).
fn check_ratio_line(screen: &str, pp: &PingPongSummary, rt: &common::stats::Summary) {
    let line = screen
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("loop round trip p50 / bare iceoryx2 ping-pong p50 = "))
        .unwrap_or_else(|| panic!("no ratio line\n{screen}"));
    let ratios: Vec<f64> = line
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(ratios.len(), 2, "{line}");
    for (printed, kept, over, what) in [
        (
            ratios[0],
            pp.loop_p50_over_pingpong_p50,
            &pp.round_trip,
            "at the loop's pace",
        ),
        (
            ratios[1],
            pp.loop_p50_over_back_to_back_p50,
            &pp.back_to_back,
            "back to back",
        ),
    ] {
        assert!(line.contains(&format!("{printed:.2} {what}")), "{line}");
        assert_eq!(
            format!("{kept:.2}"),
            format!("{printed:.2}"),
            "{what}: {line}"
        );
        let figured = rt.p50 as f64 / over.p50 as f64;
        assert!(
            (figured - printed).abs() <= 0.005 + 1e-9 * figured,
            "{what}: printed {printed}, loop p50 {} / ping-pong p50 {} = {figured}",
            rt.p50,
            over.p50
        );
    }
}

/// The README's main command, short: `bench pair --pingpong` prints the
/// two bare ping-pongs under the loop's legs and the loop against them,
/// each figure the one summary.json holds. No latency is judged: on a
/// shared VM any of them can be anything; what is checked is that the
/// rows and the ratios say what was measured.
#[test]
fn the_readme_s_pingpong_rows_and_ratio_line_are_the_summary_s() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-screen-pingpong-{}", std::process::id());
    let (screen, s) = pair_screen(
        dir.path(),
        &["--prefix", &prefix, "--duration", "1", "--pingpong", "500"],
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join(report::PAIR_SUMMARY)).unwrap(),
    )
    .unwrap();
    for key in [
        "round_trip",
        "back_to_back",
        "loop_p50_over_pingpong_p50",
        "loop_p50_over_back_to_back_p50",
    ] {
        assert!(
            json["pingpong"].get(key).is_some(),
            "summary.json's pingpong has no {key}: {}",
            json["pingpong"]
        );
    }
    let pp = s.pingpong.as_ref().expect("--pingpong: a pingpong summary");
    let rt = s.round_trip().expect("the loop's round trip");
    for (label, l) in [
        ("round_trip ", rt),
        ("ping-pong, loop's pace", &pp.round_trip),
        ("ping-pong, back to back", &pp.back_to_back),
    ] {
        assert!(0 < l.count && l.count <= 5000, "{label}: {l:?}");
        assert!(
            l.min <= l.p50
                && l.p50 <= l.p90
                && l.p90 <= l.p99
                && l.p99 <= l.p999
                && l.p999 <= l.p9999
                && l.p9999 <= l.max,
            "{label}: {l:?}"
        );
        assert_eq!(table_row(&screen, label), row_of(l), "{label}\n{screen}");
    }
    for l in [&pp.round_trip, &pp.back_to_back] {
        assert!(l.count <= 500, "500 rounds asked: {l:?}");
    }
    check_ratio_line(&screen, pp, rt);
    for f in ["pingpong_round_trip.hgrm", "pingpong_back_to_back.hgrm"] {
        assert!(dir.path().join(f).is_file(), "{f} missing");
    }
}

#[test]
fn out_folders_that_do_not_exist_are_created() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-screen-out-{}", std::process::id());
    let at = |p: &str| dir.path().join(p);
    let logger_csv = at("logger/new/loop.csv");
    let mut logger = Command::new(bin("logger-proc"))
        .args(["--prefix", &prefix, "--out"])
        .arg(&logger_csv)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "none", "--out"])
        .arg(at("controller/new"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--core", "none", "--lockstep"])
        .args(["--duration", "0.2", "--out"])
        .arg(at("plant/new"))
        .output()
        .unwrap();
    assert!(
        plant.status.success(),
        "{}",
        String::from_utf8_lossy(&plant.stderr)
    );
    assert!(controller.wait().unwrap().success());
    assert!(logger.wait().unwrap().success());
    assert!(at("plant/new").join(report::PLANT_REPORT).is_file());
    assert!(at("controller/new")
        .join(report::CONTROLLER_REPORT)
        .is_file());
    assert!(logger_csv.is_file());
    // bench pair's --out too.
    let nested = at("pair/new/deeper");
    let (_, s) = pair_screen(
        &nested,
        &[
            "--prefix",
            &format!("{prefix}-pair"),
            "--lockstep",
            "--duration",
            "0.1",
        ],
    );
    assert_eq!(s.plant.cycles, 100);
}
