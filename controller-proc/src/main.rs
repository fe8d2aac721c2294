//! `controller-proc`: the adaptive-gain smooth sliding observer-controller as
//! a real-time process.
//!
//! For each sensor sample on `<prefix>/sensor`: compute the torque with the
//! same `step()` as `bench sim` (law first, published at once on
//! `<prefix>/torque`, then the observer's integration over the period, off
//! the critical path), and publish the observer's state on
//! `<prefix>/telemetry`. It serves whichever process publishes the sensor
//! service. The cycle is `flexjoint_runtime`'s
//! [`Runner::run_controller`](flexjoint_runtime::Runner::run_controller).

mod args;
mod ports;

use std::process::ExitCode;

use clap::Parser;
use common::report::{self, ControllerReport, EndReason, Leg};
use common::rt::{self, RtReport};
use flexjoint_runtime::spool::{self, Spool};
use flexjoint_runtime::{
    ControllerCycle, ControllerRun, ControllerSchedule, ControllerTask, Runner,
};

use args::{Args, ControllerError};

fn main() -> ExitCode {
    common::cli::exit("controller-proc", run(Args::parse()))
}

fn run(args: Args) -> Result<ExitCode, ControllerError> {
    let (spec, timing) = args.spec()?;
    // Before any helper thread: they inherit this mask, off the loop's cores
    // where the machine has others.
    let helpers = rt::keep_helpers_off(&spec.cores.loop_cores());
    let tools = args.check()?;
    rt::install_stop_handler();
    // Before pinning and SCHED_FIFO, which its writer thread must not inherit.
    let mut spool = args
        .record
        .as_deref()
        .map(|p| Spool::<ControllerCycle>::create(p, spool::ring_rows(timing.period_ns)))
        .transpose()?;
    // From here on, small blocks come from the pre-faulted pool: iceoryx2's
    // per-loan state, and its connections to the peers it meets, those
    // made as the ports open and while waiting for the first peer too. A
    // connection made from the system allocator was freed in the cycle
    // when its peer left (a system free: `bench chaos`, a controller
    // restarted beside a running plant that was killed later).
    common::alloc_count::arm_pool();
    let mut ports = ports::open(&spec.prefix, spec.wait, timing.hybrid)?;
    let mut rt_report = RtReport::apply(spec.cores.controller, spec.rt, spec.priority)
        .hold_cpu_latency(spec.cpu_latency);
    rt_report.steps.insert(0, helpers);
    // Released when the process ends, whichever way.
    let _cpu_latency = rt_report.cpu_latency.clone();
    for step in &rt_report.steps {
        common::say!("controller-proc: {step}");
    }
    let mut task = ControllerTask::new(&spec.scenario)?;
    let waiting_since = rt::now_ns();
    if ports.wait_for_plant(args.wait_for_plant, args.allow_remote_plant)?
        == ports::PlantAt::AnotherHost
    {
        common::say!(
            "controller-proc: serving a plant on another host (--allow-remote-plant): the loop closes over the link"
        );
    }
    let waited_ns = rt::now_ns() - waiting_since;
    let schedule = ControllerSchedule {
        period_ns: timing.period_ns,
        first_sample_ns: ((args.wait_for_plant * 1e9) as u64).saturating_sub(waited_ns),
        plant_timeout_ns: (args.plant_timeout * 1e9) as u64,
        record_rows: spec.cycles().min(flexjoint_runtime::MAX_RECORD_ROWS) as usize,
        tools,
        warm_path: !args.cold_path,
    };
    if args.audit_syscalls {
        rt::syscall_audit::install()?;
        common::say!("controller-proc: syscall audit: every call of the cycle thread from the end of warm-up is counted");
    }
    let run = Runner::new(rt::Monotonic)
        .run_controller(&mut task, &mut ports.cycle, &schedule, &mut spool)
        .map_err(|_| ControllerError::NoPlant {
            service: ports.sensor_name.clone(),
            prefix: spec.prefix.clone(),
            waited_s: args.wait_for_plant,
        })?;
    let mut rep = ControllerReport {
        rt: rt_report.steps,
        hybrid: ports.cycle.sensor.hybrid_report(),
        ..Default::default()
    };
    run.fill(&mut rep);
    let code = finish(&args, &rep, &run, spool);
    match run.mismatch {
        Some((seq, sim_time)) => Err(ControllerError::RateMismatch {
            service: ports.sensor_name,
            seq,
            sim_time,
            rate: spec.scenario.sim.rate,
        }),
        None => Ok(code),
    }
}

/// The summary line, then the files (small to big); the exit code.
fn finish(
    args: &Args,
    rep: &ControllerReport,
    run: &ControllerRun,
    spool: Option<Spool<ControllerCycle>>,
) -> ExitCode {
    let c = rep.latency_ns[&Leg::Compute];
    common::say!(
        "controller-proc: {} samples answered from {} plant episode(s) ({} periods never seen, {} gaps re-synchronised over {} periods), compute p50 {} ns p99 {} ns max {} ns, ended: {}",
        rep.answered, rep.plant_episodes, rep.gaps, rep.resyncs, rep.resynced_periods, c.p50, c.p99, c.max, rep.end_reason
    );
    common::say!(
        "controller-proc: {}",
        report::lines::sensor_rejections(&rep.sensor_rejections)
    );
    if let Some(l) = report::lines::foreign("sensor samples", &rep.foreign_sensors) {
        common::say!("controller-proc: {l}");
    }
    let mut failed = Vec::new();
    if let Some(spool) = spool {
        let path = spool.path().display().to_string();
        match spool.finish() {
            Ok(end) => common::say!(
                "controller-proc: recorded {} answers to {path} ({} dropped: ring full)",
                end.rows,
                end.dropped
            ),
            Err(e) => failed.push(e.to_string()),
        }
    }
    if let Some(dir) = &args.loop_args.out {
        let mut w = report::ResultsWriter::new(dir);
        w.json(report::CONTROLLER_REPORT, rep);
        for (leg, h) in report::CONTROLLER_HISTOGRAMS.iter().zip(&run.histograms) {
            w.hgrm(leg.name(), h);
        }
        w.telemetry_csv(report::CONTROLLER_TELEMETRY, run.record.rows());
        failed.extend(w.failed);
    }
    for f in &failed {
        common::say!("controller-proc: error: {f}");
    }
    match rep.end_reason {
        EndReason::End | EndReason::Signal if !failed.is_empty() => ExitCode::FAILURE,
        EndReason::End => ExitCode::SUCCESS,
        EndReason::Signal => ExitCode::from(130),
        _ => ExitCode::from(3),
    }
}

/// Counts every allocation, so that the report can show the cycle made none.
#[global_allocator]
static ALLOC: common::alloc_count::CountingAllocator = common::alloc_count::CountingAllocator;
