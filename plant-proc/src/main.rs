//! `plant-proc`: the simulated flexible-joint arm as a real-time process.
//!
//! Every period T, on an absolute schedule `t_k = t_0 + k T`: wake, publish
//! the motor angle on `<prefix>/sensor`, wait for the torque answering it
//! until `t_k + budget`, apply it (or hold the last one on a miss), integrate
//! the physics over the period, publish the ground truth on
//! `<prefix>/plant-state`. Everything is allocated and touched before the
//! first cycle; the cycle itself only computes, publishes and waits.

use std::path::Path;
use std::process::ExitCode;

use clap::Parser;
use common::alloc_count::AllocCount;
use common::channel::{self, Kind, ServiceNames};
use common::cli::{CoreArg, LoopArgs, ParamArgs};
use common::guard::TorqueVerdict;
use common::msg::{flags, PlantState, SensorSample, TorqueSample};
use common::report::{self, PlantReport};
use common::rt::{self, RtReport};
use common::stats::LatencyHistogram;
use common::wait::{self, Receiver, WaitStrategy, Waited};

#[global_allocator]
static ALLOC: common::alloc_count::CountingAllocator = common::alloc_count::CountingAllocator;

/// Most trajectory rows kept in memory (about 160 MB).
const MAX_RECORD_ROWS: u64 = 2_000_000;

#[derive(Parser)]
#[command(
    name = "plant-proc",
    version,
    about = "Real-time flexible-joint plant process"
)]
struct Args {
    /// The whole loop as one file (what `bench pair` writes; `-`: standard
    /// input) instead of the scenario, loop, cycle and watchdog flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["ParamArgs", "SchedArgs", "CycleArgs", "WatchdogArgs", "prefix", "core"])]
    spec: Option<std::path::PathBuf>,
    #[command(flatten)]
    params: ParamArgs,
    #[command(flatten)]
    lp: LoopArgs,
    /// Core to pin to, or none.
    #[arg(long, default_value = "0")]
    core: CoreArg,
    #[command(flatten)]
    cycle: common::cli::CycleArgs,
    #[command(flatten)]
    watchdog: common::cli::WatchdogArgs,
    /// How long to wait for a controller to connect (s).
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    wait_for_controller: f64,
}

fn fail(msg: String, code: u8) -> ExitCode {
    common::say!("plant-proc: error: {msg}");
    ExitCode::from(code)
}

fn main() -> ExitCode {
    let mut args = Args::parse();
    let spec = match args.spec.as_deref().map(common::spec::LoopSpec::from_file) {
        Some(Ok(s)) => Some(s),
        Some(Err(e)) => return fail(e.to_string(), 2),
        None => None,
    };
    if let Some(s) = &spec {
        args.lp.prefix = s.prefix.clone();
        args.lp.sched.wait = s.wait;
        args.lp.sched.spin_margin_us = s.spin_margin_us;
        args.lp.sched.rt = s.rt;
        args.lp.sched.priority = s.priority;
        args.core = s.cores.plant.map_or(CoreArg::None, CoreArg::Core);
        args.cycle.budget_us = s.budget_us;
        args.cycle.warmup_cycles = s.warmup_cycles;
        args.watchdog.safe_after = s.watchdog.safe_after;
        args.watchdog.resume_after = s.watchdog.resume_after;
        args.watchdog.safe_torque = s.watchdog.safe_torque;
        args.watchdog.safe_damping = s.watchdog.safe_damping;
    }
    // --duration 0: run until Ctrl-C.
    let mut forever = args.params.duration == Some(0.0);
    if forever {
        args.params.duration = None;
    }
    let cfg = match spec
        .map(|s| s.scenario)
        .ok_or(())
        .or_else(|_| args.params.resolve())
    {
        Ok(c) => c,
        Err(e) => return fail(e.to_string(), 2),
    };
    forever |= cfg.sim.duration == 0.0;
    let period_ns = cfg.sim.period_ns();
    if let Err(e) = common::cli::check_clock(&cfg) {
        return fail(e, 2);
    }
    let budget_ns = match common::cli::budget_ns(args.cycle.budget_us, period_ns) {
        Ok(b) => b,
        Err(e) => return fail(e, 2),
    };
    if let Err(e) = args.lp.sched.validate() {
        return fail(e, 2);
    }
    if !(args.watchdog.safe_damping.is_finite() && args.watchdog.safe_damping >= 0.0) {
        return fail(
            format!(
                "--safe-damping {}: must be a finite number ≥ 0",
                args.watchdog.safe_damping
            ),
            2,
        );
    }
    if !(args.wait_for_controller.is_finite() && args.wait_for_controller >= 0.0) {
        return fail(
            format!(
                "--wait-for-controller {}: must be a finite number of seconds ≥ 0",
                args.wait_for_controller
            ),
            2,
        );
    }
    if let Err(e) = ServiceNames::new(&args.lp.prefix) {
        return fail(e.to_string(), 2);
    }
    if let Err(e) = common::cli::check_out_dir(args.lp.out.as_deref()) {
        return fail(e, 2);
    }
    let cycles = if forever { u64::MAX } else { cfg.sim.cycles() };
    match run(&args, &cfg, cycles, period_ns, budget_ns) {
        Ok(code) => code,
        Err(e) => fail(e, 1),
    }
}

fn run(
    args: &Args,
    cfg: &common::config::Config,
    cycles: u64,
    period_ns: u64,
    budget_ns: u64,
) -> Result<ExitCode, String> {
    rt::install_stop_handler();
    let names = ServiceNames::new(&args.lp.prefix)?;
    let node = channel::node_for("plant", &[&names.sensor, &names.torque, &names.plant_state])?;
    let sensor_svc = channel::pubsub::<SensorSample>(&node, &names.sensor, Kind::Loop)?;
    let torque_svc = channel::pubsub::<TorqueSample>(&node, &names.torque, Kind::Loop)?;
    let state_svc = channel::pubsub::<PlantState>(&node, &names.plant_state, Kind::Observation)?;
    let sensor_pub = channel::publisher(&sensor_svc)?;
    let state_pub = channel::publisher(&state_svc)?;
    let sensor_notifier = wait::notifier_for(&node, &names.sensor_event, args.lp.sched.wait)?;
    let mut torque_rx = Receiver::open(
        &node,
        &torque_svc,
        &names.torque_event,
        args.lp.sched.wait,
        args.lp.sched.spin_margin_ns(),
    )?;

    // Wait for a controller: a torque publisher and a sensor subscriber.
    use iceoryx2::prelude::PortFactory;
    let give_up = rt::now_ns() + (args.wait_for_controller * 1e9) as u64;
    loop {
        let connected = torque_svc.dynamic_config().number_of_publishers() >= 1
            && sensor_svc.dynamic_config().number_of_subscribers() >= 1;
        if connected {
            break;
        }
        if rt::stop_requested() {
            return Ok(ExitCode::from(130));
        }
        if rt::now_ns() >= give_up {
            return Err(format!(
                "no controller on prefix '{}' after {} s (start controller-proc --prefix {})",
                args.lp.prefix, args.wait_for_controller, args.lp.prefix
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }

    let rt_report = RtReport::apply(args.core.get(), args.lp.sched.rt, args.lp.sched.priority);
    for step in &rt_report.steps {
        common::say!("plant-proc: {step}");
    }

    let mut plant = cfg.build_plant();
    let mut faults = common::fault::FaultSchedule::new(&cfg.faults, plant.coeffs);
    for f in &cfg.faults {
        common::say!("plant-proc: fault {f} scheduled");
    }
    let period = 1.0 / cfg.sim.rate;
    let u_max = cfg.controller.u_max;
    let keep = cycles.min(MAX_RECORD_ROWS) as usize;
    // Touch every page of the record now, not in the cycle.
    let mut rows = vec![PlantState::default(); keep];
    let mut round_trip = LatencyHistogram::new();
    let mut p2c = LatencyHistogram::new();
    let mut c2p = LatencyHistogram::new();
    let mut wake_jitter = LatencyHistogram::new();
    let mut rep = PlantReport {
        rate_hz: cfg.sim.rate,
        warmup_cycles: args.cycle.warmup_cycles,
        budget_ns,
        wait: args.lp.sched.wait.to_string(),
        rt: rt_report.steps.clone(),
        ..Default::default()
    };

    let mut u = 0.0;
    let mut miss_run: u64 = 0;
    let mut watchdog =
        common::watchdog::Watchdog::new(args.watchdog.safe_after, args.watchdog.resume_after);
    // From here on, small blocks (iceoryx2's per-loan state) come from the pre-faulted pool.
    common::alloc_count::arm_pool();
    let mut allocs_at_warmup_end = AllocCount::now();
    let mut cpu_at_warmup_end = rt::CpuUsage::now();
    let mut loans: u64 = 0;
    let t0 = rt::now_ns() + 2_000_000;
    let mut k: u64 = 0;
    while k < cycles {
        if rt::stop_requested() {
            rep.stopped_by_signal = true;
            break;
        }
        let warm = k < args.cycle.warmup_cycles;
        if k == args.cycle.warmup_cycles {
            allocs_at_warmup_end = AllocCount::now();
            // One getrusage, once: not blocking, and outside the timed part.
            cpu_at_warmup_end = rt::CpuUsage::now();
            loans = 0;
        }
        let t_k = t0 + k * period_ns;
        match args.lp.sched.wait {
            WaitStrategy::Spin => rt::spin_until_ns(t_k),
            WaitStrategy::Event => rt::sleep_until_ns(t_k),
            WaitStrategy::Hybrid => {
                rt::sleep_until_ns(t_k.saturating_sub(torque_rx.spin_margin_ns));
                rt::spin_until_ns(t_k);
            }
        }
        let woke = rt::now_ns();
        let x = plant.state();
        let sim_time = k as f64 * period;
        let t_sample = rt::now_ns();
        let sample = SensorSample {
            seq: k,
            t_sample_ns: t_sample,
            sim_time,
            y: faults.measure(sim_time, plant.output()),
            flags: if warm { flags::WARMUP } else { 0 },
            reserved: 0,
        };
        loans += 1;
        if rep
            .port_failures
            .count(channel::publish(&sensor_pub, sample))
        {
            rep.port_failures
                .count(channel::notify(sensor_notifier.as_ref()));
        }

        let mut state_flags = if warm { flags::WARMUP } else { 0 };
        let mut t_torque = 0;
        let rejections = &mut rep.torque_rejections;
        match torque_rx.wait(t_k + budget_ns, t_sample, |t: &TorqueSample| {
            rejections.answers(t.seq, k)
        }) {
            Waited::Got(t) => match rejections.count(TorqueVerdict::of(t.u, u_max)) {
                Some(applied) => {
                    t_torque = rt::now_ns();
                    if applied != t.u {
                        state_flags |= flags::SATURATED;
                    }
                    u = applied;
                    miss_run = 0;
                    if !warm {
                        round_trip.record(t_torque - t_sample);
                        p2c.record(t.t_recv_ns.saturating_sub(t_sample));
                        c2p.record(t_torque.saturating_sub(t.t_send_ns));
                    }
                }
                // NaN or ∞: refused, the cycle is a miss (hold or safe torque).
                None => {
                    state_flags |= flags::REJECTED | flags::MISS;
                    miss_run += 1;
                }
            },
            Waited::Stopped => {
                rep.stopped_by_signal = true;
                break;
            }
            Waited::Timeout | Waited::Failed => {
                state_flags |= flags::MISS;
                miss_run += 1;
            }
        }
        // The watchdog overrides whatever the controller said (or did not).
        if watchdog.cycle(k, miss_run) {
            u = args
                .watchdog
                .safe_torque
                .torque(x[3], args.watchdog.safe_damping);
            state_flags |= flags::SAFE;
        }
        if miss_run > 0 {
            if warm {
                rep.warmup_misses += 1;
            } else {
                rep.deadline_misses += 1;
                rep.longest_miss_run = rep.longest_miss_run.max(miss_run);
            }
        }
        if !warm {
            wake_jitter.record(woke.saturating_sub(t_k));
        }

        // The faults change the arm, not what the controller said: the
        // record shows the torque delivered.
        let faulted = faults.plant_at(sim_time);
        plant.coeffs = faulted.coeffs;
        let delivered = u * faulted.actuator_gain;
        let state = PlantState {
            seq: k,
            t_sample_ns: t_sample,
            t_torque_ns: t_torque,
            sim_time,
            x: x.into(),
            u: delivered,
            flags: state_flags,
            miss_run: miss_run.min(u32::MAX as u64) as u32,
        };
        plant.step(delivered, period);
        loans += 1;
        rep.port_failures.count(channel::publish(&state_pub, state));
        if let Some(slot) = rows.get_mut(k as usize) {
            *slot = state;
        } else {
            rep.rows_dropped += 1;
        }
        k += 1;
    }
    rep.cycles = k;
    rep.stale_torques = rep.torque_rejections.late;
    rep.cpu = cpu_at_warmup_end.since();
    let allocated = allocs_at_warmup_end.since();
    rep.allocations_in_cycle = allocated.system;
    rep.pool_allocations_in_cycle = allocated.pool;
    rep.transport_loans_in_cycle = loans;
    // After the count: to_string allocates.
    rep.watchdog = watchdog.report;
    rep.safe_torque = args.watchdog.safe_torque.to_string();

    // Tell the controller the run is over (seq = cycles run).
    {
        let end = SensorSample {
            seq: k,
            t_sample_ns: rt::now_ns(),
            sim_time: k as f64 * period,
            y: plant.output(),
            flags: flags::END,
            reserved: 0,
        };
        let _ = channel::publish(&sensor_pub, end);
    }
    let _ = channel::notify(sensor_notifier.as_ref());

    let hists = [&round_trip, &p2c, &c2p, &wake_jitter];
    for (leg, h) in report::PLANT_HISTOGRAMS.iter().zip(hists) {
        rep.latency_ns.insert(*leg, h.summary());
    }
    rows.truncate(k.min(keep as u64) as usize);
    let rt_summary = rep.latency_ns[&report::Leg::RoundTrip];
    common::say!(
        "plant-proc: {} cycles at {} Hz ({} warm-up), {} misses of a {} µs budget, round trip p50 {} ns p99 {} ns max {} ns",
        rep.cycles,
        rep.rate_hz,
        rep.warmup_cycles,
        rep.deadline_misses,
        budget_ns as f64 / 1e3,
        rt_summary.p50,
        rt_summary.p99,
        rt_summary.max
    );
    // The summary is on screen; now the files, each on its own.
    let failed = match &args.lp.out {
        Some(dir) => write_results(dir, &rep, &rows, hists),
        None => Vec::new(),
    };
    for f in &failed {
        common::say!("plant-proc: error: {f}");
    }
    Ok(if !failed.is_empty() {
        ExitCode::FAILURE
    } else if rep.stopped_by_signal {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// Small files first, so that a nearly full disk still takes them: the
/// report, the histograms, then the trajectory. Returns what failed.
fn write_results(
    dir: &Path,
    rep: &PlantReport,
    rows: &[PlantState],
    hists: [&LatencyHistogram; 4],
) -> Vec<String> {
    let mut w = report::ResultsWriter::new(dir);
    w.json(report::PLANT_REPORT, rep);
    for (leg, h) in report::PLANT_HISTOGRAMS.iter().zip(hists) {
        w.hgrm(leg.name(), h);
    }
    w.plant_csv(report::PLANT_TRAJECTORY, rows);
    w.failed
}
