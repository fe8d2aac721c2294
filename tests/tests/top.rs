//! `bench top` against real loops: it joins a running loop and its
//! snapshot adds up, it fails by name once the loop is gone, it prints a
//! line a second when stdout is no terminal; and `bench pair`'s live
//! status shows on a terminal only. No latency is asserted (a shared VM).

use integration_tests::{assert_refused, bin, signal, spawn_pair, Tail};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use serde_json::Value;

/// A `bench pair --duration 0` (until stopped) loop, stopped with SIGINT
/// when dropped, so that a failed assertion leaves no loop running.
struct Loop {
    pair: Option<Child>,
    _dir: tempfile::TempDir,
}

impl Loop {
    fn start(prefix: &str, rate: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let pair = spawn_pair(
            dir.path(),
            &["--prefix", prefix, "--rate", rate, "--duration", "0"],
        );
        let l = Self {
            pair: Some(pair),
            _dir: dir,
        };
        // Running once a snapshot of it can be taken: then `top` joins mid-run.
        let probe = top(&[
            "--once",
            "--json",
            "--for-s",
            "0.2",
            "--timeout-s",
            "60",
            "--prefix",
            prefix,
        ]);
        assert!(
            probe.status.success(),
            "the loop did not start: {}",
            String::from_utf8_lossy(&probe.stderr)
        );
        l
    }

    /// Stops the loop and waits for its end: what it printed on stderr.
    fn stop(mut self) -> String {
        let pair = self.pair.take().unwrap();
        signal(&pair, libc::SIGINT);
        let out = pair.wait_with_output().unwrap();
        String::from_utf8_lossy(&out.stderr).into_owned()
    }
}

impl Drop for Loop {
    fn drop(&mut self) {
        if let Some(pair) = self.pair.take() {
            signal(&pair, libc::SIGINT);
            let _ = pair.wait_with_output();
        }
    }
}

fn top(args: &[&str]) -> Output {
    Command::new(bin("bench"))
        .arg("top")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

#[test]
fn top_joins_a_running_loop_its_snapshot_adds_up_and_it_fails_by_name_once_the_loop_is_gone() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-top-{}", std::process::id());
    let running = Loop::start(&prefix, "500");
    let out = top(&["--once", "--json", "--prefix", &prefix, "--timeout-s", "30"]);
    let pair_stderr = running.stop();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{stderr}\n--- bench pair ---\n{pair_stderr}"
    );
    let snap: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON snapshot ({e}): {stderr}"));
    // The same text read as its type, version checked.
    let typed: bench::watch::stats::Snapshot =
        common::report::document::from_json(&out.stdout).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), snap);

    assert_eq!(snap["prefix"], prefix.as_str(), "{snap}");
    assert_eq!(snap["loop_seen"], true, "{snap}");
    let cycles = u(&snap["cycles"]);
    assert!(cycles > 0, "{snap}");
    // Joined mid-run: the loop had cycles before it.
    let (first, last) = (u(&snap["first_seq"]), u(&snap["last_seq"]));
    assert!(first > 0, "{snap}");
    // Every cycle between the first and the last seen is received or lost.
    assert_eq!(cycles + u(&snap["lost"]), last - first + 1, "{snap}");
    // A count over the window, not a latency: the rate the loop was told.
    let rate = snap["rate_hz"].as_f64().unwrap();
    assert!(
        (250.0..=750.0).contains(&rate),
        "rate {rate} Hz for a 500 Hz loop"
    );
    let m = &snap["misses"];
    let by_cause: u64 = m["by_cause"].as_object().unwrap().values().map(u).sum();
    assert_eq!(by_cause, u(&m["total"]), "{m}");
    assert!(u(&m["last_s"]) <= u(&m["total"]), "{m}");
    let answered = u(&snap["latency_ns"]["since_join"]["round_trip"]["count"]);
    assert!(answered + u(&m["total"]) <= cycles, "{snap}");
    assert!(answered > 0, "{snap}");
    // The controller's side was matched by seq.
    assert!(
        u(&snap["latency_ns"]["since_join"]["compute"]["count"]) > 0,
        "{snap}"
    );
    assert!(
        snap["theta"].as_array().is_some_and(|t| t.len() == 4),
        "{snap}"
    );

    // The loop has ended: no one publishes on the prefix.
    let gone = top(&["--once", "--prefix", &prefix, "--timeout-s", "1"]);
    let err = String::from_utf8_lossy(&gone.stderr);
    assert_eq!(gone.status.code(), Some(2), "{err}");
    assert!(err.contains(&prefix) && err.contains("no loop"), "{err}");
}

#[test]
fn top_without_a_terminal_prints_a_line_a_second() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-top-lines-{}", std::process::id());
    let running = Loop::start(&prefix, "1000");
    let mut watcher = Command::new(bin("bench"))
        .args(["top", "--prefix", &prefix])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let tail = Tail::new(watcher.stdout.take().unwrap());
    let status_line = format!("{prefix}: seq ");
    tail.wait_for(&status_line, "status line", Duration::from_secs(30));
    signal(&watcher, libc::SIGINT);
    let out = watcher.wait_with_output().unwrap();
    running.stop();
    let stdout = tail.finish();
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with(&status_line))
        .collect();
    assert!(!lines.is_empty(), "no status line: {stdout}");
    for l in &lines {
        for field in [
            " rate ",
            " Hz round trip p50 ",
            " p99.9 ",
            " max ",
            " misses ",
            " last_s ",
            " causes ",
            " safe ",
            " steal_s ",
            " eta ",
        ] {
            assert!(l.contains(field), "no '{field}' in: {l}");
        }
    }
}

#[test]
fn top_with_no_loop_says_so_and_waits() {
    let prefix = format!("test-top-nobody-{}", std::process::id());
    let mut watcher = Command::new(bin("bench"))
        .args(["top", "--prefix", &prefix])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let tail = Tail::new(watcher.stdout.take().unwrap());
    tail.wait_for("no loop", "'no loop' line", Duration::from_secs(30));
    // The scenario: a second with no loop, in which it must neither end
    // nor say it again.
    std::thread::sleep(Duration::from_millis(1000));
    let ended = watcher.try_wait().unwrap();
    signal(&watcher, libc::SIGINT);
    let out = watcher.wait_with_output().unwrap();
    let stdout = tail.finish();
    assert_eq!(ended, None, "bench top ended with no loop: {stdout}");
    assert!(out.status.success(), "{stdout}");
    assert_eq!(
        stdout.lines().collect::<Vec<_>>(),
        [format!(
            "{prefix}: no loop (waiting for a plant to publish plant-state)"
        )],
        "said once, then waits"
    );
}

#[test]
fn top_refuses_bad_flags_by_name() {
    let bench = bin("bench");
    let bench = bench.to_str().unwrap();
    let long = "p".repeat(300);
    let cases: Vec<(Vec<&'static str>, &str)> = vec![
        (vec!["top", "--once", "--for-s", "0"], "--for-s 0"),
        (
            vec!["top", "--once", "--timeout-s", "nan"],
            "--timeout-s NaN",
        ),
        (vec!["top", "--prefix", "has space"], "whitespace"),
        (vec!["top", "--json"], "--once"),
        (
            vec!["top", "--prefix", Box::leak(long.into_boxed_str())],
            "at most",
        ),
    ];
    assert_refused(bench, &cases);
}

#[test]
fn pair_shows_its_live_status_on_a_terminal_only() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-top-pty-{}", std::process::id());
    let pair = format!(
        "{} pair --duration 2.5 --prefix {prefix} --out {}",
        bin("bench").display(),
        dir.path().display()
    );
    // util-linux's script(1) gives bench pair a terminal.
    let out = Command::new("script")
        .args(["-qec", &pair, "/dev/null"])
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("this test needs script(1) from util-linux: {e}"));
    let tty = String::from_utf8_lossy(&out.stdout);
    // Whether the run met its budget is not this test's business: only
    // that it ran and showed its status while it did.
    assert!(tty.contains("bench pair: 2500 cycles"), "{tty}");
    assert!(
        tty.contains(" cycles | round trip now ") && tty.contains(" | misses "),
        "no live status on the terminal: {tty}"
    );
    // Without a terminal (as in every other test): none.
    let run = integration_tests::pair("top-notty", &["--duration", "1.5"]);
    assert_eq!(run.summary.plant.cycles, 1500, "{}", run.stderr);
    assert!(!run.stderr.contains("round trip now"), "{}", run.stderr);
}

#[test]
fn top_on_a_terminal_draws_its_screen_and_q_restores_the_terminal() {
    use std::io::Write;
    let prefix = format!("test-top-screen-{}", std::process::id());
    let cmd = format!(
        "stty cols 100 rows 30; exec {} top --prefix {prefix}",
        bin("bench").display()
    );
    // script(1) gives bench top a terminal and types what its stdin gets.
    let mut screen = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("this test needs script(1) from util-linux: {e}"));
    let tail = Tail::new(screen.stdout.take().unwrap());
    // The screen is up once bench top has entered the alternate screen.
    tail.wait_for("\x1b[?1049h", "alternate screen", Duration::from_secs(30));
    // A q typed before its first draw may still be taken by the line
    // discipline: one every half second until it quits, for 10 s.
    let mut typed = 0;
    while screen.try_wait().unwrap().is_none() {
        if typed == 20 {
            let _ = screen.kill();
            panic!("bench top did not quit on q within 10 s");
        }
        let _ = screen.stdin.as_mut().unwrap().write_all(b"q");
        // The interval between two q's, bounded by the 20 tries above.
        std::thread::sleep(Duration::from_millis(500));
        typed += 1;
    }
    let out = screen.wait_with_output().unwrap();
    let tty = tail.finish();
    assert!(out.status.success(), "{tty}");
    for drawn in [
        prefix.as_str(),
        "no",
        "loop",
        "latency:",
        "watchdog",
        "quits",
    ] {
        assert!(tty.contains(drawn), "'{drawn}' not drawn: {tty:?}");
    }
    // It entered the alternate screen and left it again, in that order.
    let (enter, leave) = (tty.find("\x1b[?1049h"), tty.rfind("\x1b[?1049l"));
    assert!(
        matches!((enter, leave), (Some(a), Some(b)) if a < b),
        "the terminal was not restored: {tty:?}"
    );
}
