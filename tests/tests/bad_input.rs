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

/// A config row: (what, document, needles).
type ConfigRow = (String, String, Vec<String>);

/// The config rows, section by section.
#[derive(Default)]
struct ConfigRows(Vec<ConfigRow>);

impl ConfigRows {
    fn row(&mut self, what: &str, toml: &str, needles: &[&str]) {
        self.0
            .push((what.to_string(), toml.to_string(), strings(needles)));
    }
}

/// A valid reference section, for the rows that spoil one of its keys.
const COSINE: &str = "[reference]\nkind = \"cosine\"\noffset = 1.0\namplitude = 1.0\nomega = 2.0\n";

/// The plant's physical constants.
const PLANT_KEYS: [&str; 9] = [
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

/// One TOML document per row: (what, document, needles).
fn config_rows() -> Vec<ConfigRow> {
    let mut rows = ConfigRows::default();
    unknown_keys(&mut rows);
    wrong_types(&mut rows);
    nan_and_inf_in_the_plant(&mut rows);
    nan_and_inf_in_the_other_sections(&mut rows);
    nan_and_inf_in_arrays(&mut rows);
    negative_and_zero_constants(&mut rows);
    bad_rate_and_duration(&mut rows);
    rows.0
}

fn unknown_keys(rows: &mut ConfigRows) {
    // An unknown key in each section, an unknown section, an unknown top-level key.
    rows.row("unknown key [plant]", "[plant]\nmas = 5.0\n", &["mas"]);
    rows.row("unknown key [model]", "[model]\njmm = 0.05\n", &["jmm"]);
    rows.row(
        "unknown key [observer]",
        "[observer]\nsigmaa = 10.0\n",
        &["sigmaa"],
    );
    rows.row(
        "unknown key [controller]",
        "[controller]\nphii = 1.0\n",
        &["phii"],
    );
    rows.row(
        "unknown key [reference]",
        &format!("{COSINE}extra = 1.0\n"),
        &["extra"],
    );
    rows.row("unknown key [sim]", "[sim]\nratee = 1000.0\n", &["ratee"]);
    rows.row("unknown key [bounds]", "[bounds]\nmuu = 1.0\n", &["muu"]);
    rows.row("unknown section", "[plantt]\nmass = 1.0\n", &["plantt"]);
    rows.row("unknown top-level key", "bogus = 1\n", &["bogus"]);
}

fn wrong_types(rows: &mut ConfigRows) {
    // Wrong types.
    rows.row(
        "string for a float",
        "[plant]\nmass = \"heavy\"\n",
        &["mass", "heavy"],
    );
    rows.row(
        "string for the rate",
        "[sim]\nrate = \"fast\"\n",
        &["rate", "fast"],
    );
    rows.row(
        "bool for a float",
        "[sim]\nduration = true\n",
        &["duration"],
    );
    rows.row(
        "float for an integer",
        "[plant]\nsubsteps = 1.5\n",
        &["substeps"],
    );
    rows.row(
        "negative integer",
        "[plant]\nsubsteps = -1\n",
        &["substeps", "-1"],
    );
    rows.row(
        "string for a bool",
        "[observer]\nadapt = \"yes\"\n",
        &["adapt"],
    );
    rows.row("short array", "[plant]\nx0 = [0.0, 1.0]\n", &["x0"]);
    rows.row(
        "unknown preset",
        "[plant]\npreset = \"heavy\"\n",
        &["heavy"],
    );
    rows.row(
        "unknown switching",
        "[observer]\nswitching = \"bang\"\n",
        &["bang"],
    );
    rows.row(
        "unknown reference",
        "[reference]\nkind = \"square\"\n",
        &["square"],
    );
    rows.row(
        "string for u_max",
        "[controller]\nu_max = \"none\"\n",
        &["u_max"],
    );
    rows.row("a value for a section", "plant = 5\n", &["plant"]);
}

fn nan_and_inf_in_the_plant(rows: &mut ConfigRows) {
    // nan and inf are TOML floats: every float of the plant as nan, and as inf.
    for key in PLANT_KEYS {
        for (v, shown) in [("nan", "NaN"), ("inf", "inf"), ("-inf", "-inf")] {
            rows.row(
                &format!("plant.{key} = {v}"),
                &format!("[plant]\n{key} = {v}\n"),
                &[&format!("plant.{key} = {shown}")],
            );
        }
    }
}

fn nan_and_inf_in_the_other_sections(rows: &mut ConfigRows) {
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
        rows.row(
            &format!("{section}.{key} = {v}"),
            &format!("[{section}]\n{key} = {v}\n"),
            &[&format!("{section}.{key} = {shown}")],
        );
    }
    rows.row(
        "reference.offset = nan",
        &COSINE.replace("offset = 1.0", "offset = nan"),
        &["reference.offset = NaN"],
    );
}

fn nan_and_inf_in_arrays(rows: &mut ConfigRows) {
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
        rows.row(what, toml, &[key]);
    }
}

fn negative_and_zero_constants(rows: &mut ConfigRows) {
    // Every physical constant of the plant negative; those that must be
    // positive also zero (gravity and frictions may be 0: see
    // zero_gravity_and_friction_are_a_valid_plant).
    for key in PLANT_KEYS {
        rows.row(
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
        rows.row(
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
        rows.row(
            &format!("model.{key} = {v}"),
            &format!("[model]\n{key} = {v}\n"),
            &[&format!("model.{key} = ")],
        );
    }
    rows.row(
        "plant.substeps zero",
        "[plant]\nsubsteps = 0\n",
        &["plant.substeps = 0"],
    );
    rows.row(
        "observer.substeps zero",
        "[observer]\nsubsteps = 0\n",
        &["observer.substeps = 0"],
    );
}

fn bad_rate_and_duration(rows: &mut ConfigRows) {
    // Rate and duration.
    for (v, shown) in [
        ("0.0", "0"),
        ("-1000.0", "-1000"),
        ("1000001.0", "1000001"),
        ("1e300", "1000000000000000"),
    ] {
        rows.row(
            &format!("sim.rate = {v}"),
            &format!("[sim]\nrate = {v}\n"),
            &[&format!("sim.rate = {shown}")],
        );
    }
    rows.row(
        "sim.duration negative",
        "[sim]\nduration = -1.0\n",
        &["sim.duration = -1"],
    );
    rows.row(
        "sim.duration zero",
        "[sim]\nduration = 0.0\n",
        &["sim.duration = 0"],
    );
    rows.row(
        "sim.settle past the end",
        "[sim]\nduration = 2.0\nsettle = 3.0\n",
        &["sim.settle = 3"],
    );
}

/// A flag row: (programs, what, args, needles).
type FlagRow = (Vec<Prog>, String, Vec<String>, Vec<String>);

/// The flag rows, section by section.
#[derive(Default)]
struct FlagRows(Vec<FlagRow>);

impl FlagRows {
    fn row(&mut self, progs: &[Prog], args: &[&str], needles: &[&str]) {
        self.0.push((
            progs.to_vec(),
            args.join(" "),
            strings(args),
            strings(needles),
        ));
    }
}

fn flag_rows() -> Vec<FlagRow> {
    let mut rows = FlagRows::default();
    bad_rate_flags(&mut rows);
    bad_run_parameter_flags(&mut rows);
    bad_budgets(&mut rows);
    cores_that_do_not_exist(&mut rows);
    bad_wait_strategies(&mut rows);
    bad_watchdog_flags(&mut rows);
    bad_waits_for_a_peer(&mut rows);
    output_folders_that_cannot_be_made(&mut rows);
    rows.0
}

fn bad_rate_flags(rows: &mut FlagRows) {
    // Rate: zero, negative, above MAX_RATE_HZ, not a number.
    for v in ["0", "-1000", "1000001", "2e6", "nan", "inf", "-inf"] {
        let shown = match v {
            "nan" => "NaN",
            "2e6" => "2000000",
            o => o,
        };
        rows.row(
            &WITH_PARAMS,
            &["--rate", v],
            &[&format!("sim.rate = {shown}")],
        );
    }
}

fn bad_run_parameter_flags(rows: &mut FlagRows) {
    // Duration and settle.
    for v in ["-1", "-0.5", "nan", "inf"] {
        let shown = if v == "nan" { "NaN" } else { v };
        rows.row(
            &WITH_PARAMS,
            &["--duration", v],
            &[&format!("sim.duration = {shown}")],
        );
    }
    rows.row(&WITH_PARAMS, &["--settle", "-1"], &["sim.settle = -1"]);
    rows.row(&WITH_PARAMS, &["--ko", "0"], &["observer.k = 0"]);
    rows.row(&WITH_PARAMS, &["--u-max", "-5"], &["controller.u_max = -5"]);
    rows.row(&WITH_PARAMS, &["--pi", "nan,1"], &["--pi", "nan,1"]);
    rows.row(&WITH_PARAMS, &["--preset", "heavy"], &["heavy"]);
    rows.row(
        &WITH_PARAMS,
        &["--config", "/no/such/file.toml"],
        &["/no/such/file.toml"],
    );
}

fn bad_budgets(rows: &mut FlagRows) {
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
        rows.row(
            &[Plant, Pair],
            args,
            &[&format!("--budget-us {shown}: must be"), period],
        );
    }
}

fn cores_that_do_not_exist(rows: &mut FlagRows) {
    // Cores that do not exist.
    rows.row(
        &[Plant, Controller, Logger],
        &["--core", "99"],
        &["core 99 does not exist"],
    );
    rows.row(&[Plant, Controller, Logger], &["--core", "abc"], &["'abc'"]);
    rows.row(
        &[Pair],
        &["--plant-core", "99"],
        &["core 99 does not exist"],
    );
    rows.row(
        &[Pair],
        &["--controller-core", "99"],
        &["core 99 does not exist"],
    );
}

fn bad_wait_strategies(rows: &mut FlagRows) {
    // Wait strategy and its margin.
    rows.row(&LOOPS, &["--wait", "poll"], &["poll"]);
    for v in ["-1", "nan", "inf"] {
        let shown = if v == "nan" { "NaN" } else { v };
        rows.row(
            &LOOPS,
            &["--spin-margin-us", v],
            &[&format!("--spin-margin-us {shown}: must be")],
        );
        rows.row(
            &LOOPS,
            &["--sleep-slice-us", v],
            &[&format!("--sleep-slice-us {shown}: must be")],
        );
    }
    rows.row(&LOOPS, &["--priority", "0"], &["--priority", "0"]);
}

fn bad_watchdog_flags(rows: &mut FlagRows) {
    // The watchdog.
    for v in ["-1", "nan", "inf"] {
        let shown = if v == "nan" { "NaN" } else { v };
        rows.row(
            &[Plant, Pair],
            &["--safe-damping", v],
            &[&format!("--safe-damping {shown}: must be")],
        );
    }
    rows.row(
        &[Plant, Pair],
        &["--resume-after", "0"],
        &["--resume-after", "0"],
    );
    rows.row(&[Plant, Pair], &["--safe-torque", "brake"], &["brake"]);
}

fn bad_waits_for_a_peer(rows: &mut FlagRows) {
    // Each process's own waits.
    for v in ["-1", "nan"] {
        let shown = if v == "nan" { "NaN" } else { v };
        rows.row(
            &[Plant],
            &["--wait-for-controller", v],
            &[&format!("--wait-for-controller {shown}: must be")],
        );
        rows.row(
            &[Controller],
            &["--wait-for-plant", v],
            &[&format!("--wait-for-plant {shown}: must be")],
        );
        rows.row(
            &[Controller],
            &["--plant-timeout", v],
            &[&format!("--plant-timeout {shown}: must be")],
        );
        rows.row(
            &[Controller],
            &["--inject-delay-us", v],
            &[&format!("--inject-delay-us {shown}: must be")],
        );
        rows.row(
            &[Logger],
            &["--duration", v],
            &[&format!("--duration {shown}: must be")],
        );
        rows.row(
            &[Logger],
            &["--loop-timeout", v],
            &[&format!("--loop-timeout {shown}: must be")],
        );
        rows.row(
            &[Logger],
            &["--poll-ms", v],
            &[&format!("--poll-ms {shown}: must be")],
        );
    }
    rows.row(
        &[Controller],
        &["--wait-for-plant", "0"],
        &["--wait-for-plant 0: must be"],
    );
    rows.row(
        &[Logger],
        &["--wait-for-loop", "0"],
        &["--wait-for-loop 0: must be"],
    );
}

fn output_folders_that_cannot_be_made(rows: &mut FlagRows) {
    // Output folders that cannot be made (every --out creates a missing
    // one: `out_folders_that_do_not_exist_are_created`): under a file.
    rows.row(
        &[Plant, Controller],
        &["--out", "/dev/null/dir"],
        &["--out /dev/null/dir: cannot create the folder: Not a directory"],
    );
    rows.row(
        &[Logger],
        &["--out", "/dev/null/dir/x.csv"],
        &["--out /dev/null/dir/x.csv: cannot create the folder /dev/null/dir: Not a directory"],
    );
    rows.row(
        &[Logger],
        &["--json", "/dev/null/dir/x.json"],
        &["--json /dev/null/dir/x.json: cannot create the folder /dev/null/dir: Not a directory"],
    );
    for flag in ["--csv", "--json", "--plot"] {
        rows.row(&[Sim], &[flag, "/no/such/dir/f"], &["/no/such/dir"]);
    }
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
    let _one = integration_tests::one_loop();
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
    let _one = integration_tests::one_loop();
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
    let _one = integration_tests::one_loop();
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
    let _one = integration_tests::one_loop();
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
