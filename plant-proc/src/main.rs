//! `plant-proc`: the simulated flexible-joint arm as a real-time process.
//!
//! Every period T, on an absolute schedule `t_k = t_0 + k T`: wake, publish
//! the motor angle on `<prefix>/sensor`, wait for the torque answering it
//! until `t_k + budget`, apply it (or hold the last one on a miss), drive
//! the arm over the period, publish the ground truth on
//! `<prefix>/plant-state`. The cycle is `flexjoint_runtime`'s
//! [`Runner::run_plant`](flexjoint_runtime::Runner::run_plant); this file
//! parses, opens the ports, runs and reports.

mod args;
mod ports;
mod record;

use std::process::ExitCode;

use clap::Parser;
use common::report::process::BlackboxReport;
use common::report::{self, Leg, PlantReport};
use common::rt::{self, RtReport};
use common::spec::{LoopSpec, Timing};
use flexjoint_runtime::plant::LateWake;
use flexjoint_runtime::{
    FlightRecorder, Incident, PlantCycle, PlantRun, PlantSchedule, PlantSink, PlantTask, Runner,
};

use args::{Args, PlantError};

fn main() -> ExitCode {
    common::cli::exit("plant-proc", run(Args::parse()))
}

fn run(args: Args) -> Result<ExitCode, PlantError> {
    let (spec, timing) = args.spec()?;
    // Before any helper thread: they inherit this mask, off the loop's cores
    // where the machine has others.
    let helpers = rt::keep_helpers_off(&spec.cores.loop_cores());
    args.check()?;
    rt::install_stop_handler();
    let spool = record::open(args.record.as_deref(), timing.period_ns)?;
    // From here on, small blocks come from the pre-faulted pool: iceoryx2's
    // per-loan state, and its connections to the peers it meets, those
    // made as the ports open and while waiting for the first peer too. A
    // connection made from the system allocator was freed in the cycle
    // when its peer left (a system free: `bench chaos`, a controller
    // restarted beside a running plant that was killed later).
    common::alloc_count::arm_pool();
    let mut ports = ports::open(&spec.prefix, spec.wait, timing.hybrid)?;
    if !ports.wait_for_controller(
        &spec.prefix,
        args.wait_for_controller,
        args.allow_remote_controller,
    )? {
        return Ok(ExitCode::from(130));
    }
    // Before the real-time set-up: its writer thread stays an ordinary one.
    let mut sinks = (Sinks(flight_recorder(&args, &spec)?), spool);
    // So does the steal sampler: started after the pinning and SCHED_FIFO,
    // it ran on the loop's core at its priority (issue 37).
    let sampler = rt::steal::start_sampler();
    let mut rt_report = RtReport::apply(spec.cores.plant, spec.rt, spec.priority)
        .hold_cpu_latency(spec.cpu_latency);
    rt_report.steps.insert(0, helpers);
    // Released when the process ends, whichever way.
    let _cpu_latency = rt_report.cpu_latency.clone();
    for step in &rt_report.steps {
        common::say!("plant-proc: {step}");
    }
    for f in &spec.scenario.faults {
        common::say!("plant-proc: fault {f} scheduled");
    }
    common::say!("plant-proc: {sampler}");
    let w = spec.watchdog;
    let mut task = PlantTask::new(&spec.scenario, w.safe_torque, w.safe_damping);
    let schedule = PlantSchedule {
        late_wake: (args.inject_late_wake_us > 0.0).then_some(LateWake {
            every: args.inject_late_wake_every.max(1),
            delay_ns: (args.inject_late_wake_us * 1e3) as u64,
        }),
        skip_publish: args.inject_skip_publish,
        warm_path: !args.cold_path,
        ..schedule(&spec, &timing)
    };
    if args.audit_syscalls {
        rt::syscall_audit::install()?;
        common::say!("plant-proc: syscall audit: every call of the cycle thread from the end of warm-up is counted");
    }
    let run =
        Runner::new(rt::Monotonic).run_plant(&mut task, &mut ports.cycle, &schedule, &mut sinks);
    let (mut rep, mut failed) = (report(&spec, &timing, rt_report, &run), Vec::new());
    let (Sinks(recorder), spool) = sinks;
    failed.extend(record::close(spool));
    if let Some(recorder) = recorder {
        match recorder.finish() {
            Ok(b) => rep.blackbox = b,
            Err(e) => failed.push(e.to_string()),
        }
    }
    Ok(finish(&args, &rep, run, failed))
}

/// The flight recorder, with `--out` and `--blackbox-s` > 0.
fn flight_recorder(args: &Args, spec: &LoopSpec) -> Result<Option<FlightRecorder>, PlantError> {
    let rate = spec.scenario.sim.rate;
    let (Some(dir), Some(c)) = (
        &args.loop_args.out,
        args.blackbox.cycles(rate, spec.cycles()),
    ) else {
        return Ok(None);
    };
    if c.shortened {
        common::say!(
            "plant-proc: blackbox: {} s + {} s at {rate} Hz is more than a ring holds ({} rows): keeping {} cycles before an incident and {} after",
            args.blackbox.before_s,
            args.blackbox.after_s,
            flexjoint_runtime::blackbox::MAX_RING_ROWS,
            c.before,
            c.after
        );
    }
    let recorder = FlightRecorder::new(dir, c.before, c.after, args.blackbox.dumps)?;
    Ok(Some(recorder))
}

/// What the runner hands each finished cycle to.
struct Sinks(Option<FlightRecorder>);

impl PlantSink for Sinks {
    #[inline]
    fn cycle(&mut self, row: &PlantCycle) {
        if let Some(r) = &mut self.0 {
            r.cycle(row);
        }
    }
    #[inline]
    fn incident(&mut self, seq: u64, what: Incident) {
        if let Some(r) = &mut self.0 {
            r.incident(seq, what);
        }
    }
}

/// One line a dump, one for what was not dumped; the failed ones' errors.
fn say_dumps(b: &BlackboxReport, max_dumps: usize) -> Vec<String> {
    for d in b.dumps.iter().filter(|d| d.error.is_none()) {
        common::say!(
            "plant-proc: blackbox: {}: {} at seq {} ({} incident(s)), {} rows, seqs {}..={}",
            d.file,
            d.incident,
            d.incident_seq,
            d.incidents,
            d.rows,
            d.first_seq,
            d.last_seq
        );
    }
    if b.over_limit > 0 || b.writer_busy > 0 {
        common::say!(
            "plant-proc: blackbox: not dumped: {} incident(s) past --blackbox-dumps {max_dumps}, {} with the writer still busy",
            b.over_limit,
            b.writer_busy
        );
    }
    b.dumps.iter().filter_map(|d| d.error.clone()).collect()
}

fn schedule(spec: &LoopSpec, timing: &Timing) -> PlantSchedule {
    let cycles = spec.cycles();
    PlantSchedule {
        cycles,
        warmup_cycles: spec.warmup_cycles,
        period_ns: timing.period_ns,
        budget_ns: timing.budget_ns,
        wake: ports::wake(spec.wait, timing.hybrid),
        lead_ns: 2_000_000,
        warm_path: true,
        learn_margin: timing.hybrid.learn,
        safe_after: spec.watchdog.safe_after,
        resume_after: spec.watchdog.resume_after,
        record_rows: cycles.min(flexjoint_runtime::MAX_RECORD_ROWS) as usize,
        lockstep: spec
            .lockstep
            .then_some((spec.controller_timeout_s * 1e9) as u64),
        late_wake: None,
        skip_publish: None,
    }
}

fn report(spec: &LoopSpec, timing: &Timing, rt: RtReport, run: &PlantRun) -> PlantReport {
    let mut rep = PlantReport {
        rate_hz: spec.scenario.sim.rate,
        warmup_cycles: spec.warmup_cycles,
        budget_ns: timing.budget_ns,
        wait: spec.wait,
        lockstep: spec.lockstep,
        rt: rt.steps,
        safe_torque: spec.watchdog.safe_torque.to_string(),
        ..Default::default()
    };
    run.fill(&mut rep);
    rep
}

/// The summary line first, then the files (small to big); the exit code.
fn finish(args: &Args, rep: &PlantReport, run: PlantRun, mut failed: Vec<String>) -> ExitCode {
    let rtt = rep.latency_ns[&Leg::RoundTrip];
    let all = rep.latency_ns[&Leg::RoundTripAllCycles];
    let budget = if rep.lockstep {
        "in lockstep".to_string()
    } else {
        format!("of a {} µs budget", rep.budget_ns as f64 / 1e3)
    };
    common::say!(
        "plant-proc: {} cycles at {} Hz ({} warm-up), {} misses {budget}, round trip (answered in time) p50 {} ns p99 {} ns max {} ns; all cycles p99.9 {} ns max {} ns",
        rep.cycles,
        rep.rate_hz,
        rep.warmup_cycles,
        rep.deadline_misses,
        rtt.p50,
        rtt.p99,
        rtt.max,
        all.p999,
        all.max
    );
    if rep.deadline_misses > 0 {
        let causes: Vec<String> = rep
            .misses_by_cause
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(c, n)| format!("{c} {n}"))
            .collect();
        common::say!(
            "plant-proc: misses by cause: {} ({} in a second with hypervisor steal)",
            causes.join(", "),
            rep.misses_with_steal
        );
    }
    common::say!(
        "plant-proc: {}",
        report::lines::safe_state(&rep.watchdog, &rep.safe_torque)
    );
    common::say!(
        "plant-proc: {}",
        report::lines::torque_rejections(&rep.torque_rejections)
    );
    for (what, f) in [
        ("torques", &rep.foreign_torques),
        ("telemetry samples", &rep.foreign_telemetry),
    ] {
        if let Some(l) = report::lines::foreign(what, f) {
            common::say!("plant-proc: {l}");
        }
    }
    if rep.controller_episodes != 1 {
        common::say!(
            "plant-proc: answers came from {} controllers one after the other",
            rep.controller_episodes
        );
    }
    if let Some(seq) = rep.controller_gone {
        common::say!(
            "plant-proc: the controller is gone: no answer to seq {seq} within the lockstep timeout"
        );
    }
    failed.extend(say_dumps(&rep.blackbox, args.blackbox.dumps));
    let Some(dir) = &args.loop_args.out else {
        for f in &failed {
            common::say!("plant-proc: error: {f}");
        }
        return exit_code(rep, &failed);
    };
    let mut w = report::ResultsWriter::new(dir);
    w.json(report::PLANT_REPORT, rep);
    for (leg, h) in report::PLANT_HISTOGRAMS.iter().zip(&run.histograms) {
        w.hgrm(leg.name(), h);
    }
    w.plant_csv(report::PLANT_TRAJECTORY, &run.record.into_rows());
    // The dumps were written during the run; their failures come last.
    w.failed.extend(failed);
    for f in &w.failed {
        common::say!("plant-proc: error: {f}");
    }
    exit_code(rep, &w.failed)
}

fn exit_code(rep: &PlantReport, failed: &[String]) -> ExitCode {
    if !failed.is_empty() || rep.controller_gone.is_some() {
        ExitCode::FAILURE
    } else if rep.stopped_by_signal {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    }
}

/// Counts every allocation, so that the report can show the cycle made none.
#[global_allocator]
static ALLOC: common::alloc_count::CountingAllocator = common::alloc_count::CountingAllocator;
