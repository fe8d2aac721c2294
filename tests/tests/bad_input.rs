//! Bad configuration and arguments, across every program that takes them:
//! each is refused before anything starts (no iceoryx2 service, no waiting
//! for a peer, no results folder), with exit code 2 and a message naming
//! the value or the key.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use integration_tests::bin;

/// A bad input is refused at once; this is only a hang guard.
const REFUSED_WITHIN: Duration = Duration::from_secs(5);

/// What a program prints once it has started (opened services, waits for a
/// peer, pinned itself, ran a loop): none of it may appear after bad input.
const STARTED: [&str; 7] = [
    "no controller",
    "no plant",
    "subscribed to",
    "pinned",
    "cycles at",
    "samples answered",
    "periods at",
];

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Prog {
    Plant,
    Controller,
    Logger,
    Pair,
    Sim,
}

use Prog::*;

/// The programs that read a run's parameters (`--config` and its flags).
const WITH_PARAMS: [Prog; 4] = [Plant, Controller, Pair, Sim];
/// The programs that open iceoryx2 services under `--prefix`.
const WITH_PREFIX: [Prog; 4] = [Plant, Controller, Logger, Pair];
/// The loop processes and their launcher.
const LOOPS: [Prog; 3] = [Plant, Controller, Pair];

impl Prog {
    fn label(self) -> &'static str {
        match self {
            Plant => "plant-proc",
            Controller => "controller-proc",
            Logger => "logger-proc",
            Pair => "bench pair",
            Sim => "bench sim",
        }
    }

    fn command(self) -> Command {
        match self {
            Plant => Command::new(bin("plant-proc")),
            Controller => Command::new(bin("controller-proc")),
            Logger => Command::new(bin("logger-proc")),
            Pair | Sim => {
                let mut c = Command::new(bin("bench"));
                c.arg(if self == Pair { "pair" } else { "sim" });
                c
            }
        }
    }
}

struct Case {
    prog: Prog,
    /// What the row tests, for its failure message.
    what: String,
    args: Vec<String>,
    /// Each must appear in stderr.
    needles: Vec<String>,
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// One TOML document per row: (what, document, needles).
fn config_rows() -> Vec<(String, String, Vec<String>)> {
    let mut rows: Vec<(String, String, Vec<String>)> = Vec::new();
    let mut row = |what: &str, toml: &str, needles: &[&str]| {
        rows.push((what.to_string(), toml.to_string(), strings(needles)));
    };
    const COSINE: &str =
        "[reference]\nkind = \"cosine\"\noffset = 1.0\namplitude = 1.0\nomega = 2.0\n";

    // An unknown key in each section, an unknown section, an unknown top-level key.
    row("unknown key [plant]", "[plant]\nmas = 5.0\n", &["mas"]);
    row("unknown key [model]", "[model]\njmm = 0.05\n", &["jmm"]);
    row(
        "unknown key [observer]",
        "[observer]\nsigmaa = 10.0\n",
        &["sigmaa"],
    );
    row(
        "unknown key [controller]",
        "[controller]\nphii = 1.0\n",
        &["phii"],
    );
    row(
        "unknown key [reference]",
        &format!("{COSINE}extra = 1.0\n"),
        &["extra"],
    );
    row("unknown key [sim]", "[sim]\nratee = 1000.0\n", &["ratee"]);
    row("unknown key [bounds]", "[bounds]\nmuu = 1.0\n", &["muu"]);
    row("unknown section", "[plantt]\nmass = 1.0\n", &["plantt"]);
    row("unknown top-level key", "bogus = 1\n", &["bogus"]);

    // Wrong types.
    row(
        "string for a float",
        "[plant]\nmass = \"heavy\"\n",
        &["mass", "heavy"],
    );
    row(
        "string for the rate",
        "[sim]\nrate = \"fast\"\n",
        &["rate", "fast"],
    );
    row(
        "bool for a float",
        "[sim]\nduration = true\n",
        &["duration"],
    );
    row(
        "float for an integer",
        "[plant]\nsubsteps = 1.5\n",
        &["substeps"],
    );
    row(
        "negative integer",
        "[plant]\nsubsteps = -1\n",
        &["substeps", "-1"],
    );
    row(
        "string for a bool",
        "[observer]\nadapt = \"yes\"\n",
        &["adapt"],
    );
    row("short array", "[plant]\nx0 = [0.0, 1.0]\n", &["x0"]);
    row(
        "unknown preset",
        "[plant]\npreset = \"heavy\"\n",
        &["heavy"],
    );
    row(
        "unknown switching",
        "[observer]\nswitching = \"bang\"\n",
        &["bang"],
    );
    row(
        "unknown reference",
        "[reference]\nkind = \"square\"\n",
        &["square"],
    );
    row(
        "string for u_max",
        "[controller]\nu_max = \"none\"\n",
        &["u_max"],
    );
    row("a value for a section", "plant = 5\n", &["plant"]);

    // nan and inf are TOML floats: every float of the plant as nan, and as inf.
    let plant_keys = [
        "mass",
        "gravity",
        "com_length",
        "stiffness",
        "link_inertia",
        "motor_inertia",
        "motor_friction",
        "link_friction",
        "km",
    ];
    for key in plant_keys {
        for (v, shown) in [("nan", "NaN"), ("inf", "inf"), ("-inf", "-inf")] {
            row(
                &format!("plant.{key} = {v}"),
                &format!("[plant]\n{key} = {v}\n"),
                &[&format!("plant.{key} = {shown}")],
            );
        }
    }
    for (section, key, v, shown) in [
        ("model", "jm", "nan", "NaN"),
        ("model", "ma", "inf", "inf"),
        ("model", "ka", "nan", "NaN"),
        ("model", "km", "-inf", "-inf"),
        ("model", "bm", "nan", "NaN"),
        ("observer", "sigma", "nan", "NaN"),
        ("observer", "theta", "inf", "inf"),
        ("observer", "theta1", "nan", "NaN"),
        ("observer", "k", "inf", "inf"),
        ("observer", "lambda", "nan", "NaN"),
        ("observer", "vartheta", "inf", "inf"),
        ("controller", "xi", "nan", "NaN"),
        ("controller", "phi", "inf", "inf"),
        ("controller", "k", "nan", "NaN"),
        ("controller", "eta0", "inf", "inf"),
        ("controller", "lambda", "nan", "NaN"),
        ("controller", "vartheta", "inf", "inf"),
        // inf is "no limit"; nan is nothing.
        ("controller", "u_max", "nan", "NaN"),
        ("sim", "rate", "nan", "NaN"),
        ("sim", "rate", "inf", "inf"),
        ("sim", "duration", "inf", "inf"),
        ("sim", "duration", "nan", "NaN"),
        ("sim", "settle", "nan", "NaN"),
        ("bounds", "mu", "inf", "inf"),
        ("bounds", "alpha", "nan", "NaN"),
    ] {
        row(
            &format!("{section}.{key} = {v}"),
            &format!("[{section}]\n{key} = {v}\n"),
            &[&format!("{section}.{key} = {shown}")],
        );
    }
    row(
        "reference.offset = nan",
        &COSINE.replace("offset = 1.0", "offset = nan"),
        &["reference.offset = NaN"],
    );
    for (what, toml, key) in [
        (
            "plant.x0 with nan",
            "[plant]\nx0 = [0.0, nan, 0.0, 0.0]\n",
            "plant.x0",
        ),
        (
            "plant.pi with inf",
            "[plant]\npi = [inf, 0.0]\n",
            "plant.pi",
        ),
        (
            "observer.b with nan",
            "[observer]\nb = [1.0, nan, 3.0, 1.0]\n",
            "observer.b",
        ),
        (
            "observer.pi_hat with nan",
            "[observer]\npi_hat = [nan, 0.0]\n",
            "observer.pi_hat",
        ),
        (
            "observer.z0 with inf",
            "[observer]\nz0 = [inf, 0.0, 0.0, 0.0]\n",
            "observer.z0",
        ),
    ] {
        row(what, toml, &[key]);
    }

    // Every physical constant of the plant negative; those that must be
    // positive also zero (gravity and frictions may be 0: see
    // zero_gravity_and_friction_are_a_valid_plant).
    for key in plant_keys {
        row(
            &format!("plant.{key} negative"),
            &format!("[plant]\n{key} = -1.0\n"),
            &[&format!("plant.{key} = -1")],
        );
    }
    for key in [
        "mass",
        "com_length",
        "stiffness",
        "link_inertia",
        "motor_inertia",
        "km",
    ] {
        row(
            &format!("plant.{key} zero"),
            &format!("[plant]\n{key} = 0.0\n"),
            &[&format!("plant.{key} = 0")],
        );
    }
    for (key, v) in [
        ("jm", "0.0"),
        ("ka", "0.0"),
        ("km", "0.0"),
        ("ma", "-1.0"),
        ("bm", "-1.0"),
    ] {
        row(
            &format!("model.{key} = {v}"),
            &format!("[model]\n{key} = {v}\n"),
            &[&format!("model.{key} = ")],
        );
    }
    row(
        "plant.substeps zero",
        "[plant]\nsubsteps = 0\n",
        &["plant.substeps = 0"],
    );
    row(
        "observer.substeps zero",
        "[observer]\nsubsteps = 0\n",
        &["observer.substeps = 0"],
    );

    // Rate and duration.
    for (v, shown) in [
        ("0.0", "0"),
        ("-1000.0", "-1000"),
        ("1000001.0", "1000001"),
        ("1e300", "1000000000000000"),
    ] {
        row(
            &format!("sim.rate = {v}"),
            &format!("[sim]\nrate = {v}\n"),
            &[&format!("sim.rate = {shown}")],
        );
    }
    row(
        "sim.duration negative",
        "[sim]\nduration = -1.0\n",
        &["sim.duration = -1"],
    );
    row(
        "sim.duration zero",
        "[sim]\nduration = 0.0\n",
        &["sim.duration = 0"],
    );
    row(
        "sim.settle past the end",
        "[sim]\nduration = 2.0\nsettle = 3.0\n",
        &["sim.settle = 3"],
    );
    rows
}

/// A flag row: (programs, what, args, needles).
type FlagRow = (Vec<Prog>, String, Vec<String>, Vec<String>);

fn flag_rows() -> Vec<FlagRow> {
    let mut rows = Vec::new();
    let mut row = |progs: &[Prog], args: &[&str], needles: &[&str]| {
        rows.push((
            progs.to_vec(),
            args.join(" "),
            strings(args),
            strings(needles),
        ));
    };
    // Rate: zero, negative, above MAX_RATE_HZ, not a number.
    for v in ["0", "-1000", "1000001", "2e6", "nan", "inf", "-inf"] {
        let shown = match v {
            "nan" => "NaN",
            "2e6" => "2000000",
            o => o,
        };
        row(
            &WITH_PARAMS,
            &["--rate", v],
            &[&format!("sim.rate = {shown}")],
        );
    }
    // Duration and settle.
    for v in ["-1", "-0.5", "nan", "inf"] {
        let shown = if v == "nan" { "NaN" } else { v };
        row(
            &WITH_PARAMS,
            &["--duration", v],
            &[&format!("sim.duration = {shown}")],
        );
    }
    row(&WITH_PARAMS, &["--settle", "-1"], &["sim.settle = -1"]);
    row(&WITH_PARAMS, &["--ko", "0"], &["observer.k = 0"]);
    row(&WITH_PARAMS, &["--u-max", "-5"], &["controller.u_max = -5"]);
    row(&WITH_PARAMS, &["--pi", "nan,1"], &["--pi", "nan,1"]);
    row(&WITH_PARAMS, &["--preset", "heavy"], &["heavy"]);
    row(
        &WITH_PARAMS,
        &["--config", "/no/such/file.toml"],
        &["/no/such/file.toml"],
    );
    // Budget: longer than the period, zero, negative, not a number.
    for (args, period) in [
        (&["--budget-us", "1500"][..], "1000 µs"),
        (&["--rate", "2000", "--budget-us", "600"][..], "500 µs"),
        (
            &["--rate", "3000", "--budget-us", "333.334"][..],
            "333.333 µs",
        ),
        (&["--budget-us", "0"][..], "1000 µs"),
        (&["--budget-us", "0.0001"][..], "1000 µs"),
        (&["--budget-us", "-1"][..], "1000 µs"),
        (&["--budget-us", "nan"][..], "1000 µs"),
        (&["--budget-us", "inf"][..], "1000 µs"),
    ] {
        let value = args[args.len() - 1];
        let shown = if value == "nan" { "NaN" } else { value };
        row(
            &[Plant, Pair],
            args,
            &[&format!("--budget-us {shown}: must be"), period],
        );
    }
    // Cores that do not exist.
    row(
        &[Plant, Controller, Logger],
        &["--core", "99"],
        &["core 99 does not exist"],
    );
    row(&[Plant, Controller, Logger], &["--core", "abc"], &["'abc'"]);
    row(
        &[Pair],
        &["--plant-core", "99"],
        &["core 99 does not exist"],
    );
    row(
        &[Pair],
        &["--controller-core", "99"],
        &["core 99 does not exist"],
    );
    // Wait strategy and its margin.
    row(&LOOPS, &["--wait", "poll"], &["poll"]);
    for v in ["-1", "nan", "inf"] {
        let shown = if v == "nan" { "NaN" } else { v };
        row(
            &LOOPS,
            &["--spin-margin-us", v],
            &[&format!("--spin-margin-us {shown}: must be")],
        );
    }
    row(&LOOPS, &["--priority", "0"], &["--priority", "0"]);
    // The watchdog.
    for v in ["-1", "nan", "inf"] {
        let shown = if v == "nan" { "NaN" } else { v };
        row(
            &[Plant, Pair],
            &["--safe-damping", v],
            &[&format!("--safe-damping {shown}: must be")],
        );
    }
    row(
        &[Plant, Pair],
        &["--resume-after", "0"],
        &["--resume-after", "0"],
    );
    row(&[Plant, Pair], &["--safe-torque", "brake"], &["brake"]);
    // Each process's own waits.
    for v in ["-1", "nan"] {
        let shown = if v == "nan" { "NaN" } else { v };
        row(
            &[Plant],
            &["--wait-for-controller", v],
            &[&format!("--wait-for-controller {shown}: must be")],
        );
        row(
            &[Controller],
            &["--wait-for-plant", v],
            &[&format!("--wait-for-plant {shown}: must be")],
        );
        row(
            &[Controller],
            &["--plant-timeout", v],
            &[&format!("--plant-timeout {shown}: must be")],
        );
        row(
            &[Controller],
            &["--inject-delay-us", v],
            &[&format!("--inject-delay-us {shown}: must be")],
        );
        row(
            &[Logger],
            &["--duration", v],
            &[&format!("--duration {shown}: must be")],
        );
        row(
            &[Logger],
            &["--loop-timeout", v],
            &[&format!("--loop-timeout {shown}: must be")],
        );
        row(
            &[Logger],
            &["--poll-ms", v],
            &[&format!("--poll-ms {shown}: must be")],
        );
    }
    row(
        &[Controller],
        &["--wait-for-plant", "0"],
        &["--wait-for-plant 0: must be"],
    );
    row(
        &[Logger],
        &["--wait-for-loop", "0"],
        &["--wait-for-loop 0: must be"],
    );
    // Output folders that cannot be made (every --out creates a missing
    // one: `out_folders_that_do_not_exist_are_created`): under a file.
    row(
        &[Plant, Controller],
        &["--out", "/dev/null/dir"],
        &["--out /dev/null/dir: cannot create the folder: Not a directory"],
    );
    row(
        &[Logger],
        &["--out", "/dev/null/dir/x.csv"],
        &["--out /dev/null/dir/x.csv: cannot create the folder /dev/null/dir: Not a directory"],
    );
    row(
        &[Logger],
        &["--json", "/dev/null/dir/x.json"],
        &["--json /dev/null/dir/x.json: cannot create the folder /dev/null/dir: Not a directory"],
    );
    for flag in ["--csv", "--json", "--plot"] {
        row(&[Sim], &[flag, "/no/such/dir/f"], &["/no/such/dir"]);
    }
    rows
}

/// Prefixes iceoryx2 refuses as (part of) a service name, or that no
/// command line should carry: (what, prefix, needle after "--prefix '…':").
fn prefix_rows() -> Vec<(String, String, String)> {
    let long = "p".repeat(226);
    vec![
        ("empty".into(), String::new(), "must not be empty".into()),
        (
            "with a space".into(),
            "has space".into(),
            "whitespace".into(),
        ),
        ("with a tab".into(), "has\ttab".into(), "whitespace".into()),
        (
            "with a newline".into(),
            "two\nlines".into(),
            "whitespace".into(),
        ),
        (
            "with a control character".into(),
            "bell\u{7}".into(),
            "control".into(),
        ),
        ("non-ASCII".into(), "fléx".into(), "must be ASCII".into()),
        (
            "non-ASCII symbol".into(),
            "loop€".into(),
            "must be ASCII".into(),
        ),
        (
            "iceoryx2's internal prefix".into(),
            "iox2://mine".into(),
            "iox2://".into(),
        ),
        (
            "226 characters".into(),
            long,
            "must be at most 225 characters".into(),
        ),
    ]
}

fn cases(dir: &Path) -> Vec<Case> {
    let mut cases = Vec::new();
    for (i, (what, toml, needles)) in config_rows().into_iter().enumerate() {
        let path = dir.join(format!("bad-{i}.toml"));
        std::fs::write(&path, &toml).unwrap();
        for prog in WITH_PARAMS {
            cases.push(Case {
                prog,
                what: format!("--config with {what}: {toml:?}"),
                args: vec!["--config".into(), path.display().to_string()],
                needles: needles.clone(),
            });
        }
    }
    for (progs, what, args, needles) in flag_rows() {
        for prog in progs {
            cases.push(Case {
                prog,
                what: what.clone(),
                args: args.clone(),
                needles: needles.clone(),
            });
        }
    }
    for (what, prefix, why) in prefix_rows() {
        for prog in WITH_PREFIX {
            cases.push(Case {
                prog,
                what: format!("--prefix {what}"),
                args: vec!["--prefix".into(), prefix.clone()],
                needles: vec![
                    format!("--prefix '{}':", prefix.escape_debug()),
                    why.clone(),
                ],
            });
        }
    }
    cases
}

/// Runs one row; the error says what went wrong, the caller says which row.
fn check(case: &Case, n: usize, dir: &Path) -> Result<(), String> {
    let mut cmd = case.prog.command();
    cmd.args(&case.args);
    let sets = |flag: &str| case.args.iter().any(|a| a == flag);
    // A row that was not refused must not find a peer, nor litter.
    if case.prog != Sim && !sets("--prefix") {
        cmd.args(["--prefix", &format!("bad-input-{}-{n}", std::process::id())]);
    }
    let pair_out: Option<PathBuf> = (case.prog == Pair).then(|| dir.join(format!("pair-out-{n}")));
    if let Some(out) = &pair_out {
        cmd.arg("--out").arg(out);
    }
    if case.prog == Logger && !sets("--out") {
        cmd.arg("--out").arg(dir.join(format!("logger-{n}.csv")));
    }
    let started = Instant::now();
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start: {e}"))?;
    let pid = child.id() as i32;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let out = match rx.recv_timeout(REFUSED_WITHIN) {
        Ok(out) => out.map_err(|e| e.to_string())?,
        Err(_) => {
            // SAFETY: kill(2) on our own child.
            unsafe { libc::kill(pid, libc::SIGKILL) };
            return Err(format!(
                "still running after {REFUSED_WITHIN:?}: it was not refused"
            ));
        }
    };
    let elapsed = started.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let mut problems = Vec::new();
    if out.status.code() != Some(2) {
        problems.push(format!("exit {:?}, not 2", out.status.code()));
    }
    for needle in &case.needles {
        if !stderr.contains(needle.as_str()) {
            problems.push(format!("stderr does not name {needle:?}"));
        }
    }
    for sign in STARTED {
        if stderr.contains(sign) || stdout.contains(sign) {
            problems.push(format!("it started ({sign:?} in its output)"));
        }
    }
    if let Some(out) = &pair_out {
        if out.exists() {
            problems.push(format!("it created its results folder {}", out.display()));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "{} (after {:.0} ms); stderr:\n{}",
            problems.join("; "),
            elapsed.as_secs_f64() * 1e3,
            stderr.trim_end()
        ))
    }
}

#[test]
fn every_bad_input_is_refused_before_anything_starts_with_exit_code_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let cases = cases(dir.path());
    let mut failures = Vec::new();
    for (n, case) in cases.iter().enumerate() {
        if let Err(e) = check(case, n, dir.path()) {
            failures.push(format!(
                "row {n}: {} {} [{}]: {e}",
                case.prog.label(),
                case.what,
                case.args.join(" ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} rows failed:\n\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n\n")
    );
}

/// Runs `prog args` to its end (short: each gives up on its peer quickly).
fn run(prog: Prog, args: &[&str]) -> (Option<i32>, String) {
    integration_tests::outcome(prog.command().args(args))
}

/// The limits are limits, not off by one: each value at the edge is
/// accepted (the process goes on to look for its peer, and gives up).
#[test]
fn values_at_the_limits_are_accepted() {
    let prefix = format!("at-the-limits-{}", std::process::id());
    let longest = format!("{prefix}-{}", "p".repeat(225 - prefix.len() - 1));
    for (args, needle) in [
        (
            vec!["--rate", "1000000", "--duration", "0.01"],
            "no controller",
        ),
        (vec!["--rate", "1e6", "--budget-us", "1"], "no controller"),
        (vec!["--budget-us", "1000"], "no controller"),
        (
            vec!["--rate", "3000", "--budget-us", "333.333"],
            "no controller",
        ),
        (
            vec!["--spin-margin-us", "0", "--safe-damping", "0"],
            "no controller",
        ),
        (vec!["--u-max", "inf"], "no controller"),
    ] {
        let mut all = args.clone();
        all.extend([
            "--prefix",
            &prefix,
            "--wait-for-controller",
            "0.1",
            "--core",
            "none",
        ]);
        let (code, err) = run(Plant, &all);
        assert_eq!(code, Some(1), "plant-proc {args:?}: {err}");
        assert!(err.contains(needle), "plant-proc {args:?}: {err}");
    }
    let (code, err) = run(
        Plant,
        &[
            "--prefix",
            &longest,
            "--wait-for-controller",
            "0.1",
            "--core",
            "none",
        ],
    );
    assert_eq!(code, Some(1), "225-character prefix: {err}");
    assert!(err.contains("no controller"), "{err}");
    let (code, err) = run(
        Controller,
        &[
            "--prefix",
            &longest,
            "--wait-for-plant",
            "0.1",
            "--core",
            "none",
        ],
    );
    assert_eq!(code, Some(1), "225-character prefix: {err}");
    assert!(err.contains("no plant"), "{err}");
}

#[test]
fn zero_gravity_and_friction_are_a_valid_plant() {
    // A horizontal arm, frictionless joints (the paper's link has no
    // friction): physical, so accepted; only negative values are refused.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("flat.toml");
    std::fs::write(
        &path,
        "[plant]\ngravity = 0.0\nmotor_friction = 0.0\nlink_friction = 0.0\n[model]\nma = 0.0\nbm = 0.0\n",
    )
    .unwrap();
    let out = Command::new(bin("bench"))
        .args(["config", "--config", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let cfg = common::config::Config::from_toml_str(&String::from_utf8_lossy(&out.stdout)).unwrap();
    assert_eq!(cfg.plant.gravity, 0.0);
    assert_eq!(cfg.plant.motor_friction, 0.0);
}

/// A rate whose period is no whole number of nanoseconds (300 kHz: 3333.3
/// ns, scheduled as 3333) used to make the controller see "another rate"
/// after 5000 cycles: it compared the plant's k / rate with k times the
/// rounded period. Both now use the same 1 / rate.
#[test]
fn a_rate_whose_period_is_not_whole_nanoseconds_runs_to_the_end() {
    let prefix = format!("odd-period-{}", std::process::id());
    let args = [
        "--prefix",
        &prefix,
        "--rate",
        "300000",
        "--duration",
        "0.05",
    ];
    let controller = Command::new(bin("controller-proc"))
        .args(args)
        .args(["--core", "1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(args)
        .args(["--core", "0", "--warmup-cycles", "0"])
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let controller = controller.wait_with_output().unwrap();
    let (p, c) = (
        String::from_utf8_lossy(&plant.stderr),
        String::from_utf8_lossy(&controller.stderr),
    );
    assert!(plant.status.success(), "{p}");
    assert!(p.contains("15000 cycles at 300000 Hz"), "{p}");
    assert!(controller.status.success(), "{c}");
    assert!(c.contains("ended: end"), "{c}");
}
