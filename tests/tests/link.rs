//! `bench link` against a real loop on its own domain (the baseline of a
//! link's figures): every sample from seq 0 to END is accounted for,
//! received or lost, and it ends at the plant's END; with no loop it fails
//! by name; bad flags exit 2 by name. No delay is asserted (a shared VM);
//! through a link it runs in `examples/remote/demo.sh`-like setups
//! (docs/benchmarks.md, section 7).

use integration_tests::{assert_refused, bin, outcome, pair};
use std::path::Path;
use std::process::{Command, Stdio};

use serde_json::Value;

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

#[test]
fn link_accounts_for_every_sample_of_a_local_loop_up_to_end() {
    let _one = integration_tests::one_loop();
    let tag = "link";
    let prefix = format!("test-{tag}-{}", std::process::id());
    // Subscribed before the plant starts (it says so): it sees seq 0.
    let (link, said) = integration_tests::spawn_until_said(
        Command::new(bin("bench"))
            .args(["link", "--prefix", &prefix, "--duration", "0", "--json"])
            .args(["--wait-for-loop", "120"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped()),
        "bench link: subscribed",
        std::time::Duration::from_secs(30),
    );
    let run = pair(tag, &["--duration", "1.5"]);
    let out = link.wait_with_output().unwrap();
    let stderr = said.join().unwrap();
    assert!(out.status.success(), "bench link failed: {stderr}");
    let r: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON from bench link ({e}): {stderr}"));
    // The same text read as its type, version checked.
    let typed: bench::commands::link::Report =
        common::report::document::from_json(&out.stdout).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), r);
    let cycles = run.summary.plant.cycles;
    assert_eq!(cycles, 1500, "{}", run.stderr);
    assert_eq!(r["ended_by"], "end", "{r}");
    assert_eq!(u(&r["end_seq"]), cycles, "END carries the cycles run");
    assert!(r["clock"].as_str().unwrap().contains("CLOCK_MONOTONIC"));
    // Sensor: seqs 0..cycles-1 and END; plant-state: 0..cycles-1.
    for (service, last) in [("sensor", cycles), ("plant_state", cycles - 1)] {
        let f = &r[service];
        assert_eq!(u(&f["first_seq"]), 0, "{service}: {f}");
        assert_eq!(u(&f["last_seq"]), last, "{service}: {f}");
        let (received, lost) = (u(&f["received"]), u(&f["lost"]));
        assert_eq!(
            received + lost,
            last + 1,
            "{service}: every seq received or lost: {f}"
        );
        assert_eq!(u(&f["out_of_order"]), 0, "{service}: {f}");
        assert_eq!(
            u(&f["clock_behind"]),
            0,
            "{service}: one machine, one clock: {f}"
        );
        assert_eq!(
            u(&f["delay_ns"]["count"]),
            received,
            "{service}: a delay per sample"
        );
        let want = 100.0 * lost as f64 / (last + 1) as f64;
        assert!((f["lost_pct"].as_f64().unwrap() - want).abs() < 1e-9, "{f}");
        let rate = f["rate_hz"].as_f64().unwrap();
        let bytes = f["bytes_per_s"].as_f64().unwrap();
        assert!(
            (bytes - rate * u(&f["payload_bytes"]) as f64).abs() < 1e-6 * bytes,
            "{f}"
        );
    }
    assert_eq!(u(&r["sensor"]["payload_bytes"]), 40);
    assert_eq!(u(&r["plant_state"]["payload_bytes"]), 80);
}

#[test]
fn link_with_no_loop_says_so_and_exits_1() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-link-none-{}", std::process::id());
    let (code, err) = outcome(Command::new(bin("bench")).args([
        "link",
        "--prefix",
        &prefix,
        "--wait-for-loop",
        "0.5",
    ]));
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains(&format!("no sample on '{prefix}/sensor'")) && err.contains("no publisher"),
        "{err}"
    );
}

#[test]
fn link_refuses_bad_flags_by_name() {
    let _one = integration_tests::one_loop();
    let bench = bin("bench");
    let cases: Vec<(Vec<&'static str>, &str)> = vec![
        (
            vec!["link", "--duration=-1"],
            "--duration -1: must be in [0, 86400] s",
        ),
        (vec!["link", "--duration", "nan"], "--duration NaN"),
        (vec!["link", "--wait-for-loop", "0"], "--wait-for-loop 0"),
        (vec!["link", "--loop-timeout", "inf"], "--loop-timeout inf"),
        (vec!["link", "--poll-us", "2000000"], "--poll-us 2000000"),
        (vec!["link", "--poll-us=-5"], "--poll-us"),
        (vec!["link", "--prefix", "has space"], "whitespace"),
    ];
    assert_refused(bench.to_str().unwrap(), &cases);
}

#[test]
fn link_ready_refuses_bad_input_and_names_what_never_came() {
    let _one = integration_tests::one_loop();
    let remote =
        integration_tests::workspace().join("examples/remote/domain-b/config/iceoryx2.toml");
    let own = integration_tests::workspace().join("examples/remote/domain-a/config/iceoryx2.toml");
    let run = |args: &[&str], config: &Path| {
        Command::new(bin("bench"))
            .arg("link-ready")
            .args(args)
            .arg("--remote-config")
            .arg(config)
            .output()
            .unwrap()
    };
    let said = |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).into_owned();
    let o = run(&["--services", "sensor,foo"], &remote);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(
        said(&o).contains("'foo' is none of the loop's data services"),
        "{}",
        said(&o)
    );
    let o = run(&[], &own);
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(said(&o).contains("this domain's own"), "{}", said(&o));
    let o = run(&[], Path::new("/nonexistent/iceoryx2.toml"));
    assert_eq!(o.status.code(), Some(2), "{}", said(&o));
    assert!(said(&o).contains("ConfigFileDoesNotExist"), "{}", said(&o));
    // No tunnel: the first service it waited for is named.
    let prefix = format!("test-link-ready-{}", std::process::id());
    let o = run(&["--prefix", &prefix, "--within", "0.3"], &remote);
    assert_eq!(o.status.code(), Some(1), "{}", said(&o));
    assert!(
        said(&o).contains(&format!(
            "no iceoryx2 link bridges '{prefix}/sensor' on this domain"
        )),
        "{}",
        said(&o)
    );
}
