//! `bench sim`, `bench design` and `bench config` as a user runs them.

use std::path::Path;
use std::process::{Command, Output};

use common::report::document::{self, Document};

fn bench(args: &[&str]) -> Output {
    Command::new(integration_tests::bin("bench"))
        .args(args)
        .output()
        .expect("bench runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `v` read as the document it is (version checked), holding every key:
/// written back, it is `v` again.
fn typed<D: Document>(v: &serde_json::Value) -> D {
    let d: D =
        document::from_json(&serde_json::to_vec(v).unwrap()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(&serde_json::to_value(&d).unwrap(), v, "{}", D::WHAT);
    d
}

#[test]
fn sim_writes_csv_json_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, json, png) = (
        dir.path().join("t.csv"),
        dir.path().join("s.json"),
        dir.path().join("f.png"),
    );
    let out = bench(&[
        "sim",
        "--scenario",
        "fig2",
        "--preset",
        "printed",
        "--duration",
        "2",
        "--settle",
        "1",
        "--csv",
        path_str(&csv),
        "--json",
        path_str(&json),
        "--plot",
        path_str(&png),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));

    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "t,y,yr,u,q1,q1_dot,q2,q2_dot,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2000);
    assert!(rows.iter().all(|r| r.len() == 18));
    assert_eq!(rows[1][0], 0.001);
    // yr = 1 + cos 2t in its column, θ(0) = Θ, η(0) = 50.
    assert!((rows[500][2] - (1.0 + (2.0 * 0.5f64).cos())).abs() < 1e-12);
    assert_eq!(&rows[0][12..17], &[1.0, 150.0, 7500.0, 125000.0, 50.0]);

    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    typed::<bench::commands::sim::SimSummary>(&v);
    for key in ["rms", "max"] {
        assert!(v["tracking"][key].as_f64().unwrap() >= 0.0);
    }
    assert!(v["tracking"]["rms"].as_f64() <= v["tracking"]["max"].as_f64());
    assert_eq!(v["observer_error"]["max"].as_array().unwrap().len(), 4);
    assert!(v["chattering"]["transient"].as_f64().unwrap() > 0.0);
    assert!(v["chattering"]["steady"].as_f64().unwrap() >= 0.0);
    assert_eq!(v["plant_km"], 4500.0);
    assert_eq!(v["config"]["observer"]["k"], 50.0);

    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(&png_bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn sim_runs_at_100_khz() {
    let out = bench(&[
        "sim",
        "--rate",
        "100000",
        "--duration",
        "0.2",
        "--settle",
        "0.1",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("20000 periods at 100000 Hz"));
}

#[test]
fn flags_override_the_config_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("c.toml");
    std::fs::write(
        &cfg,
        "[controller]\nphi = 3.0\nk = 7.0\n[sim]\nrate = 500.0\n",
    )
    .unwrap();
    let out = bench(&["config", "--config", path_str(&cfg), "--phi", "4"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let parsed = common::config::Config::from_toml_str(&text).unwrap();
    assert_eq!(parsed.controller.phi, 4.0);
    assert_eq!(parsed.controller.k, 7.0);
    assert_eq!(parsed.sim.rate, 500.0);
}

#[test]
fn a_baselines_config_says_the_gains_it_runs_and_reads_back_as_written() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("pd.toml");
    std::fs::write(
        &cfg,
        "[controller]\nlaw = \"pd-gravity\"\n[controller.pd-gravity]\nkd = 7.5\n",
    )
    .unwrap();
    let out = bench(&["config", "--config", path_str(&cfg)]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let parsed = common::config::Config::from_toml_str(&text).unwrap();
    let designed = common::law::pd_gravity::PdGravityGains::designed(&parsed.model.coeffs());
    assert!(
        text.contains("#   controller.pd-gravity.kd = 7.5"),
        "{text}"
    );
    assert!(
        text.contains(&format!("#   controller.pd-gravity.kp = {}", designed.kp)),
        "{text}"
    );
    // The comment is only a comment: the table keeps what was set.
    let table = parsed.controller.pd_gravity.unwrap();
    assert_eq!((table.kp, table.kd), (None, Some(7.5)));
}

#[test]
fn bad_input_is_refused_with_exit_code_2_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["--rate".into(), "0".into()], "sim.rate"),
        (vec!["--duration".into(), "-1".into()], "sim.duration"),
        (vec!["--ko".into(), "nan".into()], "observer.k"),
        (vec!["--u-max".into(), "-5".into()], "controller.u_max"),
        (
            vec!["--csv".into(), "/no/such/folder/t.csv".into()],
            "/no/such/folder",
        ),
        (
            vec!["--config".into(), path_str(&bad).into()],
            "motor_inertia",
        ),
        (
            vec!["--config".into(), "/no/such/file.toml".into()],
            "/no/such/file.toml",
        ),
    ];
    std::fs::write(&bad, "[plant]\nmotor_inertia = 0.0\n").unwrap();
    for (args, needle) in cases {
        let mut all = vec!["sim".to_string()];
        all.extend(args.iter().cloned());
        let refs: Vec<&str> = all.iter().map(String::as_str).collect();
        let out = bench(&refs);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
    }
    std::fs::write(&bad, "[plant]\nmotor_inertai = 0.05\n").unwrap();
    let out = bench(&["sim", "--config", path_str(&bad)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("motor_inertai"), "{}", stderr(&out));
}

#[test]
fn design_prints_the_paper_gains() {
    let out = bench(&["design", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    typed::<bench::commands::design::DesignJson>(&v);
    assert_eq!(v["gamma"], serde_json::json!([-13.0, -33.0, -31.0, -10.0]));
    assert_eq!(v["l"], serde_json::json!([13.0, 33.0, 31.0, 10.0]));
    assert_eq!(
        v["switching_gains"],
        serde_json::json!([1.0, 150.0, 7500.0, 125000.0])
    );
    assert!(v["bounds"]["Ok"]["delta"].as_f64().unwrap() > 0.0);

    let text = bench(&["design", "--theta", "20"]);
    assert!(text.status.success());
    assert!(String::from_utf8_lossy(&text.stdout).contains("Θ = [1, 60, 1200, 8000]"));

    let bad = bench(&["design", "--b", "1,1,5"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("observer.b") && stderr(&bad).contains("not Hurwitz"));
}

#[test]
fn rt_check_reports_every_item() {
    let out = bench(&["rt-check", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    typed::<bench::commands::rtcheck::RtCheck>(&v);
    let items: Vec<&str> = v["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["item"].as_str().unwrap())
        .collect();
    for want in [
        "preemption model",
        "RT throttling",
        "isolated cores",
        "clock source",
        "CPU frequency governor",
        "default timer slack",
        "memlock limit",
        "/dev/shm",
    ] {
        assert!(items.contains(&want), "{want} missing from {items:?}");
    }
    assert!(v["environment"]["kernel"].as_str().unwrap().len() > 3);
    // The idle states and the PM QoS request, read and explained.
    assert!(v["idle"]["states"].is_array(), "{}", v["idle"]);
    assert!(v["idle_meaning"].as_array().unwrap().len() >= 2);
    let text = bench(&["rt-check"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("checks warn") && text.contains("CPU idle: driver"),
        "{text}"
    );
}

#[test]
fn jitter_histogram_is_consistent() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    sleep_mode_histogram_counts_every_wakeup(dir.path());
    spin_mode_counts_consistent_cpu_gaps(dir.path());
    jitter_refuses_bad_flags();
}

/// `bench jitter` in sleep mode: its statistics, histogram, plot and
/// report agree with one another.
fn sleep_mode_histogram_counts_every_wakeup(dir: &Path) {
    let out = bench(&[
        "jitter",
        "--rate",
        "1000",
        "--duration",
        "0.3",
        "--buckets",
        "200",
        "--out",
        path_str(dir),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("jitter.json")).unwrap()).unwrap();
    typed::<bench::commands::jitter::JitterReport>(&v);
    let n = v["wakeups"].as_u64().unwrap();
    assert_eq!(n, 300);
    let (min, avg, max) = (
        v["min_ns"].as_f64().unwrap(),
        v["avg_ns"].as_f64().unwrap(),
        v["max_ns"].as_f64().unwrap(),
    );
    assert!(min <= avg && avg <= max);
    let l = &v["latency_ns"];
    assert!(l["p50"].as_u64() <= l["p99"].as_u64() && l["p99"].as_u64() <= l["max"].as_u64());
    let hist = std::fs::read_to_string(dir.join("histogram.txt")).unwrap();
    let counted: u64 = hist
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(
        counted + v["overflow"].as_u64().unwrap(),
        n,
        "buckets + overflow = wake-ups"
    );
    assert!(dir.join("jitter.hgrm").is_file());
    let png = std::fs::read(dir.join("jitter.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(v["cpu_gaps"].is_null(), "sleep mode counts no gaps");
    let steps = v["rt"].as_array().unwrap();
    assert!(
        steps.iter().any(|s| s["step"] == "cpu latency"),
        "the PM QoS request is reported: {steps:?}"
    );
}

fn spin_mode_counts_consistent_cpu_gaps(dir: &Path) {
    // Spin mode: the same wake-ups, and the CPU gaps it saw are consistent.
    let spin = bench(&[
        "jitter",
        "--wait",
        "spin",
        "--duration",
        "0.2",
        "--gap-us",
        "5",
        "--out",
        path_str(dir),
    ]);
    assert!(spin.status.success(), "{}", stderr(&spin));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("jitter.json")).unwrap()).unwrap();
    typed::<bench::commands::jitter::JitterReport>(&v);
    assert_eq!(v["wait"], "spin");
    assert_eq!(v["wakeups"], 200);
    let g = &v["cpu_gaps"];
    let (count, total, longest) = (
        g["count"].as_u64().unwrap(),
        g["total_ns"].as_u64().unwrap(),
        g["longest_ns"].as_u64().unwrap(),
    );
    assert_eq!(g["threshold_ns"], 5000);
    assert!(total >= count * 5000 && longest <= total, "{g}");
    assert!(longest >= 5000 || count == 0, "{g}");
}

fn jitter_refuses_bad_flags() {
    let bad = bench(&["jitter", "--gap-us", "0"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("--gap-us"));
    let bad = bench(&["jitter", "--cpu-latency", "soon"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("'soon'"));
    let bad = bench(&["jitter", "--rate", "0"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("--rate"));
}

#[test]
fn transports_table_is_consistent_and_ratios_come_from_the_same_run() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = bench(&[
        "transports",
        "--trips",
        "300",
        "--rounds",
        "2",
        "--warmup",
        "50",
        "--loop-rate",
        "2000",
        "--out",
        path_str(dir.path()),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("closed-loop") && table.contains("closed loop at 2000 Hz"),
        "{table}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("transports.json")).unwrap())
            .unwrap();
    typed::<bench::commands::transports::TransportsReport>(&v);
    let rows = v["transports"].as_array().unwrap();
    // 10 transports, bare iceoryx2 at the loop's pace, and the closed loop itself.
    assert_eq!(rows.len(), 12);
    let get = |name: &str| rows.iter().find(|r| r["transport"] == name).unwrap();
    let (ice, floor) = (
        &get("iceoryx2-pubsub")["latency_ns"],
        &get("shm-floor")["latency_ns"],
    );
    for r in rows {
        let l = &r["latency_ns"];
        let n = |k: &str| l[k].as_u64().unwrap();
        // The loop records no round trip for a cycle that missed its budget.
        let unanswered = r["unanswered"].as_u64().unwrap();
        assert_eq!(n("count") + unanswered, 300, "{}", r["transport"]);
        if r["transport"] != "closed-loop" {
            assert_eq!(unanswered, 0, "{r}");
        }
        assert!(n("p50") <= n("p99") && n("p99") <= n("max"), "{r}");
        let expect = n("p50") as f64 / ice["p50"].as_u64().unwrap() as f64;
        assert!((r["p50_over_iceoryx2"].as_f64().unwrap() - expect).abs() < 1e-9);
        let expect = n("p99") as f64 / floor["p99"].as_u64().unwrap() as f64;
        assert!((r["p99_over_floor"].as_f64().unwrap() - expect).abs() < 1e-9);
        let name = r["transport"].as_str().unwrap();
        assert!(dir.path().join(format!("{name}.hgrm")).is_file());
    }
    let png = std::fs::read(dir.path().join("transports.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let bad = bench(&["transports", "--trips", "1", "--rounds", "2"]);
    assert_eq!(bad.status.code(), Some(2));
    let bad = bench(&["transports", "--loop-rate", "0"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("--loop-rate"), "{}", stderr(&bad));
}

#[test]
fn sweep_runs_every_point_and_its_table_is_consistent() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let v = sweep_prints_what_it_writes(dir.path());
    let points = v["points"].as_array().unwrap();
    assert_eq!(points.len(), 4);
    let mut seen = Vec::new();
    for p in points {
        let rate = p["rate_hz"].as_f64().unwrap();
        let wait = p["wait"].as_str().unwrap().to_string();
        seen.push((rate as u64, wait));
        sweep_point_is_consistent(dir.path(), p, rate);
    }
    seen.sort();
    assert_eq!(
        seen,
        [
            (500, "hybrid".to_string()),
            (500, "spin".into()),
            (1000, "hybrid".into()),
            (1000, "spin".into())
        ]
    );
    highest_rate_held_follows_from_the_points(&v, points);
    let png = std::fs::read(dir.path().join("sweep.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    sweep_refuses_bad_flags();
}

/// Runs the sweep (two rates, two waits) into `dir`: the JSON it prints is
/// its sweep.json, which this returns.
fn sweep_prints_what_it_writes(dir: &Path) -> serde_json::Value {
    let out = bench(&[
        "sweep",
        "--rates",
        "500,1000",
        "--waits",
        "spin,hybrid",
        "--duration",
        "0.6",
        "--warmup-cycles",
        "50",
        "--json",
        "--out",
        path_str(dir),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("sweep.json")).unwrap()).unwrap();
    typed::<bench::commands::sweep::Sweep>(&v);
    assert_eq!(printed, v);
    v
}

/// One point of the sweep at `rate`: its cycles, misses, budget, round
/// trips, CPU time and allocations agree, and its folder has a summary.
fn sweep_point_is_consistent(dir: &Path, p: &serde_json::Value, rate: f64) {
    let measured = p["measured_cycles"].as_u64().unwrap();
    let misses = p["deadline_misses"].as_u64().unwrap();
    assert_eq!(measured, (0.6 * rate).round() as u64 - 50, "{p}");
    assert!(misses <= measured, "{p}");
    let inside = p["inside_budget_pct"].as_f64().unwrap();
    let expect = 100.0 * (measured - misses) as f64 / measured as f64;
    assert!((inside - expect).abs() < 1e-9, "{p}");
    assert_eq!(
        p["budget_ns"].as_u64().unwrap(),
        (0.5e9 / rate).round() as u64
    );
    let rtt = &p["round_trip_ns"];
    let n = |k: &str| rtt[k].as_u64().unwrap();
    assert_eq!(n("count") + misses, measured, "{p}");
    assert!(
        n("p50") <= n("p99") && n("p99") <= n("p999") && n("p999") <= n("max"),
        "{p}"
    );
    for side in ["plant", "controller"] {
        let c = &p["cpu"][side];
        let per_s = c["cpu_per_s"].as_f64().unwrap();
        assert!(per_s.is_finite() && per_s >= 0.0, "{side}: {c}");
        assert!(c["wall_s"].as_f64().unwrap() > 0.0, "{side}: {c}");
    }
    // Both processes ran the cycle without the system allocator.
    assert_eq!(p["allocations_in_cycle"]["plant"], 0, "{p}");
    assert_eq!(p["allocations_in_cycle"]["controller"], 0, "{p}");
    let leaf = p["dir"].as_str().unwrap();
    assert!(dir.join(leaf).join("summary.json").is_file());
}

fn highest_rate_held_follows_from_the_points(v: &serde_json::Value, points: &[serde_json::Value]) {
    // "Highest rate held" follows from the points and the threshold.
    for wait in ["spin", "hybrid"] {
        let held = |rate: f64| {
            points
                .iter()
                .find(|p| p["wait"] == wait && p["rate_hz"] == rate)
                .map(|p| p["inside_budget_pct"].as_f64().unwrap() >= 99.9)
                .unwrap()
        };
        let expect = match (held(500.0), held(1000.0)) {
            (true, true) => serde_json::json!(1000.0),
            (true, false) => serde_json::json!(500.0),
            _ => serde_json::Value::Null,
        };
        assert_eq!(v["highest_rate_held"][wait], expect, "{wait}");
    }
}

fn sweep_refuses_bad_flags() {
    for (flag, value) in [
        ("--rates", "0"),
        ("--duration", "-1"),
        ("--budget-fraction", "1.5"),
        ("--hold-pct", "0"),
    ] {
        let bad = bench(&["sweep", flag, value]);
        assert_eq!(bad.status.code(), Some(2), "{flag} {value}");
        assert!(stderr(&bad).contains(flag), "{flag}: {}", stderr(&bad));
    }
    let bad = bench(&["sweep", "--waits", "sleepy"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(stderr(&bad).contains("sleepy"), "{}", stderr(&bad));
}

#[test]
fn clean_refuses_a_bad_prefix_and_finds_nothing_on_an_unused_one() {
    for bad in ["bad prefix", ""] {
        let out = bench(&["clean", "--prefix", bad]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {err}");
        assert!(err.contains(&format!("prefix '{bad}'")), "{err}");
    }
    let prefix = format!("test-clean-unused-{}", std::process::id());
    let out = bench(&["clean", "--prefix", &prefix, "--dry-run"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", stderr(&out));
    assert!(
        text.contains(&format!(
            "prefix '{prefix}': would remove 0 dead node(s) and 0 service(s); 0 service(s) in use"
        )),
        "{text}"
    );
}
