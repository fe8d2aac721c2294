//! `controller-proc`: the adaptive-gain smooth sliding observer-controller as
//! a real-time process.
//!
//! For each sensor sample on `<prefix>/sensor`: compute the torque with the
//! same `step()` as `bench sim` (law first, published at once on
//! `<prefix>/torque`, then the observer's integration over the period, off
//! the critical path), and publish the observer's state on
//! `<prefix>/telemetry`. It serves whichever process publishes the sensor
//! service.

use std::path::Path;
use std::process::ExitCode;

use clap::Parser;
use common::alloc_count::AllocCount;
use common::channel::{self, Kind, ServiceNames};
use common::cli::{CoreArg, LoopArgs, ParamArgs};
use common::msg::{flags, SensorSample, Telemetry, TorqueSample};
use common::report::{self, ControllerReport, EndReason};
use common::rt::{self, RtReport};
use common::stats::LatencyHistogram;
use common::step::StepOutput;
use common::wait::{self, Receiver, Waited};

#[global_allocator]
static ALLOC: common::alloc_count::CountingAllocator = common::alloc_count::CountingAllocator;

const MAX_RECORD_ROWS: u64 = 2_000_000;

#[derive(Parser)]
#[command(
    name = "controller-proc",
    version,
    about = "Real-time adaptive sliding observer-controller process"
)]
struct Args {
    /// The whole loop as one file (what `bench pair` writes; `-`: standard
    /// input) instead of the scenario and loop flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["ParamArgs", "SchedArgs", "prefix", "core"])]
    spec: Option<std::path::PathBuf>,
    #[command(flatten)]
    params: ParamArgs,
    #[command(flatten)]
    lp: LoopArgs,
    /// Core to pin to, or none.
    #[arg(long, default_value = "1")]
    core: CoreArg,
    /// How long to wait for the first sensor sample (s).
    #[arg(
        long,
        default_value_t = 30.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    wait_for_plant: f64,
    /// The plant counts as gone after this long without a sample, once running (s).
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    plant_timeout: f64,
    /// Test tool: busy-wait this long before answering (µs), to provoke misses.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "US",
        hide = true,
        allow_hyphen_values = true
    )]
    inject_delay_us: f64,
    /// Test tool: delay only every N-th sample (by sequence number).
    #[arg(long, default_value_t = 1, value_name = "N", hide = true, value_parser = clap::value_parser!(u64).range(1..))]
    inject_every: u64,
    /// Test tool: answer every --inject-every-th sample with a bad torque
    /// (nan, inf, huge = 1e6 N·m, wrong-seq = seq + 1000), to check the plant's guard.
    #[arg(long, value_enum, hide = true)]
    inject_torque: Option<BadTorque>,
}

/// Bad answers `--inject-torque` sends.
#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
enum BadTorque {
    Nan,
    Inf,
    Huge,
    WrongSeq,
}

impl BadTorque {
    /// The torque sample corrupted this way.
    #[inline(always)]
    fn corrupt(self, t: &mut TorqueSample) {
        match self {
            BadTorque::Nan => t.u = f64::NAN,
            BadTorque::Inf => t.u = f64::INFINITY,
            BadTorque::Huge => t.u = 1e6,
            BadTorque::WrongSeq => t.seq += 1000,
        }
    }
}

fn fail(msg: String, code: u8) -> ExitCode {
    common::say!("controller-proc: error: {msg}");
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
        args.core = s.cores.controller.map_or(CoreArg::None, CoreArg::Core);
    }
    if args.params.duration == Some(0.0) {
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
    for (flag, v) in [
        ("--wait-for-plant", args.wait_for_plant),
        ("--plant-timeout", args.plant_timeout),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return fail(
                format!("{flag} {v}: must be a positive number of seconds"),
                2,
            );
        }
    }
    if !(args.inject_delay_us.is_finite() && args.inject_delay_us >= 0.0) {
        return fail(
            format!(
                "--inject-delay-us {}: must be a finite number ≥ 0",
                args.inject_delay_us
            ),
            2,
        );
    }
    if let Err(e) = common::cli::check_clock(&cfg) {
        return fail(e, 2);
    }
    if let Err(e) = args.lp.sched.validate() {
        return fail(e, 2);
    }
    if let Err(e) = ServiceNames::new(&args.lp.prefix) {
        return fail(e.to_string(), 2);
    }
    if let Err(e) = common::cli::check_out_dir(args.lp.out.as_deref()) {
        return fail(e, 2);
    }
    match run(&args, &cfg) {
        Ok(code) => code,
        Err(e) => fail(e, 1),
    }
}

fn run(args: &Args, cfg: &common::config::Config) -> Result<ExitCode, String> {
    rt::install_stop_handler();
    let names = ServiceNames::new(&args.lp.prefix)?;
    let node = channel::node_for(
        "controller",
        &[&names.sensor, &names.torque, &names.telemetry],
    )?;
    let sensor_svc = channel::pubsub::<SensorSample>(&node, &names.sensor, Kind::Loop)?;
    let torque_svc = channel::pubsub::<TorqueSample>(&node, &names.torque, Kind::Loop)?;
    let telemetry_svc = channel::pubsub::<Telemetry>(&node, &names.telemetry, Kind::Observation)?;
    let torque_pub = channel::publisher(&torque_svc)?;
    let telemetry_pub = channel::publisher(&telemetry_svc)?;
    let torque_notifier = wait::notifier_for(&node, &names.torque_event, args.lp.sched.wait)?;
    let mut sensor_rx = Receiver::open(
        &node,
        &sensor_svc,
        &names.sensor_event,
        args.lp.sched.wait,
        args.lp.sched.spin_margin_ns(),
    )?;

    let rt_report = RtReport::apply(args.core.get(), args.lp.sched.rt, args.lp.sched.priority);
    for step in &rt_report.steps {
        common::say!("controller-proc: {step}");
    }

    let mut oc = cfg.build_observer_controller().map_err(|e| e.to_string())?;
    let period_ns = cfg.sim.period_ns();
    // The plant's sim_time is k times this same f64 (not the rounded
    // period_ns, which is off by up to 0.05 %: compared with it, a plant at
    // the same rate drifted out of the half-period tolerance after 0.5 / 0.05 %
    // = 1000 cycles at rates near 1 MHz, 500 000 cycles at 3 kHz).
    let period_s = cfg.sim.period();
    let keep = if cfg.sim.duration > 0.0 {
        cfg.sim.cycles().min(MAX_RECORD_ROWS)
    } else {
        MAX_RECORD_ROWS
    };
    let mut rows = vec![Telemetry::default(); keep as usize];
    let mut compute = LatencyHistogram::new();
    let mut jitter = LatencyHistogram::new();
    // From here on, small blocks (iceoryx2's per-loan state) come from the pre-faulted pool.
    common::alloc_count::arm_pool();
    let mut rep = ControllerReport {
        rt: rt_report.steps.clone(),
        ..Default::default()
    };

    let mut next_seq: Option<u64> = None;
    let mut mismatch: Option<(u64, f64)> = None;
    let mut last: Option<(f64, StepOutput)> = None;
    let mut last_recv: u64 = 0;
    let mut last_sample_ns: u64 = 0;
    let mut allocs_at_warmup_end: Option<AllocCount> = None;
    let mut cpu_at_warmup_end: Option<rt::CpuUsage> = None;
    let mut loans: u64 = 0;
    let first_deadline = rt::now_ns() + (args.wait_for_plant * 1e9) as u64;
    let plant_timeout_ns = (args.plant_timeout * 1e9) as u64;
    let inject_ns = (args.inject_delay_us.max(0.0) * 1e3) as u64;
    rep.end_reason = EndReason::End;
    loop {
        let (deadline, expected) = match next_seq {
            None => (first_deadline, 0),
            // The next sample is due one period after the last one was sent.
            Some(_) => (last_recv + plant_timeout_ns, last_sample_ns + period_ns),
        };
        let floor = next_seq.unwrap_or(0);
        let s = match sensor_rx.wait(deadline, expected, |s: &SensorSample| {
            // END's seq is the number of cycles run, which equals the last
            // sample's when the plant was stopped while waiting for its answer.
            s.seq >= floor || s.flags & flags::END != 0
        }) {
            Waited::Got(s) => s,
            Waited::Stopped => {
                rep.stopped_by_signal = true;
                rep.end_reason = EndReason::Signal;
                break;
            }
            Waited::Timeout if next_seq.is_none() => {
                return Err(format!(
                    "no plant published on '{}' within {} s (start plant-proc --prefix {})",
                    names.sensor, args.wait_for_plant, args.lp.prefix
                ));
            }
            Waited::Timeout => {
                rep.end_reason = EndReason::PlantGone;
                break;
            }
            Waited::Failed => {
                rep.end_reason = EndReason::TransportFailed;
                break;
            }
        };
        let t_recv = rt::now_ns();
        // Periods never seen: before the first sample we got (a late
        // start) and, at END (whose seq is the number of cycles), after the
        // last one. Between two samples they are counted below.
        match next_seq {
            None => rep.gaps += s.seq,
            Some(expect) if s.flags & flags::END != 0 => rep.gaps += s.seq.saturating_sub(expect),
            _ => {}
        }
        if s.flags & flags::END != 0 {
            break;
        }
        // The plant's clock is seq·T (checked below); a NaN time would make
        // the reference, and so the torque, NaN.
        let sim_time = if s.sim_time.is_finite() {
            s.sim_time
        } else {
            rep.sensor_rejections.non_finite_time += 1;
            s.seq as f64 * period_s
        };
        // A plant at another rate would make the observer integrate over
        // the wrong period: refuse it (one comparison, no allocation).
        if (sim_time - s.seq as f64 * period_s).abs() > 0.5 * period_s {
            mismatch = Some((s.seq, s.sim_time));
            rep.end_reason = EndReason::RateMismatch;
            break;
        }
        let warm = s.flags & flags::WARMUP != 0;
        if !warm && allocs_at_warmup_end.is_none() {
            allocs_at_warmup_end = Some(AllocCount::now());
            cpu_at_warmup_end = Some(rt::CpuUsage::now());
            loans = 0;
        }
        // Periods overwritten before we saw them: the plant held our last
        // torque over them (its fallback), so the observer coasts the same way.
        if let (Some(expect), Some((y, out))) = (next_seq, &last) {
            for _ in expect..s.seq {
                let _ = oc.advance(*y, out);
                rep.gaps += 1;
            }
        }
        let consecutive = next_seq == Some(s.seq);

        // The law needs only the estimate; y enters the observer below.
        let out = oc.output(sim_time);

        if inject_ns > 0 && s.seq % args.inject_every == 0 {
            rt::spin_until_ns(t_recv + inject_ns);
        }
        let t_send = rt::now_ns();
        let mut torque = TorqueSample {
            seq: s.seq,
            t_sample_ns: s.t_sample_ns,
            t_recv_ns: t_recv,
            t_send_ns: t_send,
            u: out.u,
            flags: 0,
            reserved: 0,
        };
        if let Some(bad) = args.inject_torque {
            if s.seq % args.inject_every == 0 {
                bad.corrupt(&mut torque);
            }
        }
        loans += 1;
        if rep
            .port_failures
            .count(channel::publish(&torque_pub, torque))
        {
            rep.port_failures
                .count(channel::notify(torque_notifier.as_ref()));
        }
        // advance() refuses a NaN angle (holds the last valid one).
        if !oc.advance(s.y, &out) {
            rep.sensor_rejections.non_finite_y += 1;
        }

        let tel = Telemetry {
            seq: s.seq,
            t_recv_ns: t_recv,
            t_send_ns: t_send,
            z_hat: out.z_hat.into(),
            theta: out.theta.into(),
            eta: out.eta,
            s: out.s,
            yr: out.r.r,
            u: out.u,
            compute_ns: t_send - t_recv,
        };
        loans += 1;
        rep.port_failures
            .count(channel::publish(&telemetry_pub, tel));
        if !warm {
            compute.record(t_send - t_recv);
            if consecutive {
                jitter.record((t_recv - last_recv).abs_diff(period_ns));
            }
        }
        if let Some(slot) = rows.get_mut(rep.answered as usize) {
            *slot = tel;
        } else {
            rep.rows_dropped += 1;
        }
        rep.answered += 1;
        last = Some((s.y, out));
        last_recv = t_recv;
        last_sample_ns = s.t_sample_ns;
        next_seq = Some(s.seq + 1);
    }
    let allocated = allocs_at_warmup_end.map(|a| a.since()).unwrap_or_default();
    rep.allocations_in_cycle = allocated.system;
    rep.pool_allocations_in_cycle = allocated.pool;
    rep.transport_loans_in_cycle = loans;
    rep.cpu = cpu_at_warmup_end.map(|c| c.since()).unwrap_or_default();
    for (leg, h) in report::CONTROLLER_HISTOGRAMS
        .iter()
        .zip([&compute, &jitter])
    {
        rep.latency_ns.insert(*leg, h.summary());
    }
    rows.truncate(rep.answered.min(keep) as usize);
    let c = rep.latency_ns[&report::Leg::Compute];
    common::say!(
        "controller-proc: {} samples answered ({} gaps), compute p50 {} ns p99 {} ns max {} ns, ended: {}",
        rep.answered, rep.gaps, c.p50, c.p99, c.max, rep.end_reason
    );
    let failed = match &args.lp.out {
        Some(dir) => write_results(dir, &rep, &rows, &compute, &jitter),
        None => Vec::new(),
    };
    for f in &failed {
        common::say!("controller-proc: error: {f}");
    }
    if let Some((seq, sim_time)) = mismatch {
        return Err(format!(
            "the plant on '{}' runs at another rate: sample {seq} has sim_time {sim_time} s, {} s at this controller's {} Hz (start both with the same --rate)",
            names.sensor,
            seq as f64 / cfg.sim.rate,
            cfg.sim.rate
        ));
    }
    Ok(match rep.end_reason {
        EndReason::End | EndReason::Signal if !failed.is_empty() => ExitCode::FAILURE,
        EndReason::End => ExitCode::SUCCESS,
        EndReason::Signal => ExitCode::from(130),
        _ => ExitCode::from(3),
    })
}

/// Small files first (report, histograms, then the telemetry); returns what failed.
fn write_results(
    dir: &Path,
    rep: &ControllerReport,
    rows: &[Telemetry],
    compute: &LatencyHistogram,
    jitter: &LatencyHistogram,
) -> Vec<String> {
    let mut w = report::ResultsWriter::new(dir);
    w.json(report::CONTROLLER_REPORT, rep);
    for (leg, h) in report::CONTROLLER_HISTOGRAMS.iter().zip([compute, jitter]) {
        w.hgrm(leg.name(), h);
    }
    w.telemetry_csv(report::CONTROLLER_TELEMETRY, rows);
    w.failed
}
