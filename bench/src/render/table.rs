//! The tables bench prints: `bench pair`'s summary and the fault responses
//! it shares with `bench sim`.

use std::path::Path;

use common::report::summary::ByProcess;
use common::report::{Leg, PairSummary, PortFailures, Verdict};
use common::sim::FaultResponse;
use common::stats::Summary;

/// A value as summary.json shows it (`1000.0`, `null`): the table prints
/// the same figures as the file.
fn json<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

fn us(ns: Option<u64>) -> String {
    ns.map_or("-".into(), |v| format!("{:.2}", v as f64 / 1e3))
}

/// One line of the percentile table, values in µs ("-" for a leg not measured).
fn print_row(label: &str, l: Option<&Summary>) {
    let v = |f: fn(&Summary) -> u64| us(l.map(f));
    println!(
        "  {:<22}{:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>11}",
        label,
        v(|s| s.min),
        v(|s| s.p50),
        v(|s| s.p90),
        v(|s| s.p99),
        v(|s| s.p999),
        v(|s| s.p9999),
        v(|s| s.max)
    );
}

/// `bench pair`'s table: what summary.json says, for a person.
pub fn print_pair_summary(s: &PairSummary, out: &Path) {
    println!(
        "bench pair: {} cycles at {} Hz ({} warm-up), wait = {}, budget {} µs",
        s.plant.cycles,
        json(&s.plant.rate_hz),
        s.plant.warmup_cycles,
        s.plant.wait,
        us(Some(s.plant.budget_ns))
    );
    print_verdict(s);
    print_latencies(s);
    print_details(s);
    print_guards(s);
    print_fault_responses(&s.faults);
    print_processes(s, out);
}

/// What auto chose and why, with the margins the hybrid waits learned, in
/// one line.
fn print_wait(s: &PairSummary) {
    let learned = |h: Option<&common::rt::nap::HybridReport>| {
        h.and_then(|h| h.learned).map_or("none".into(), |l| {
            format!("{:.1} µs", l.margin_ns as f64 / 1e3)
        })
    };
    let plant = learned(s.plant.hybrid.as_ref());
    let controller = learned(s.controller.as_ref().and_then(|c| c.hybrid.as_ref()));
    let margins = format!(
        "margins learned from each process's wake-ups: plant {plant}, controller {controller}"
    );
    match &s.wait_choice {
        Some(why) => println!("  wait: {why}; {margins}"),
        None if s.plant.hybrid.is_some_and(|h| h.learned.is_some()) => {
            println!("  wait: {margins}")
        }
        None => {}
    }
}

fn print_latencies(s: &PairSummary) {
    println!(
        "\n  {:<22}{:>9} {:>9} {:>9} {:>9} {:>10} {:>10} {:>11}   (µs)",
        "leg", "min", "p50", "p90", "p99", "p99.9", "p99.99", "max"
    );
    for leg in Leg::ALL {
        match leg.is_part() {
            // A plant or controller that is not ours measures no parts.
            true if s.leg(leg).is_none_or(|l| l.count == 0) => {}
            true => print_row(&format!("  {}", leg.name()), s.leg(leg)),
            false => print_row(leg.name(), s.leg(leg)),
        }
    }
    println!("  (round_trip: answers in time only; round_trip_all_cycles: every measured cycle, late answers at when the plant had them, unanswered ones at the next sample; a leg's publish and receive: the sender's stamp to its send's return, and the start of the poll that found the sample to the receiver's stamp; the rest of the leg is the handover)");
    if let Some(pp) = &s.pingpong {
        print_row("ping-pong, loop's pace", Some(&pp.round_trip));
        print_row("ping-pong, back to back", Some(&pp.back_to_back));
        println!(
            "\n  loop round trip p50 / bare iceoryx2 ping-pong p50 = {:.2} at the loop's pace, {:.2} back to back (same cores, same run)",
            pp.loop_p50_over_pingpong_p50, pp.loop_p50_over_back_to_back_p50
        );
    }
}

/// The answer first: two to four lines computed from the run
/// ([`common::report::Verdict`]), before any table.
fn print_verdict(s: &PairSummary) {
    for line in Verdict::of(s).lines() {
        println!("  {line}");
    }
}

/// What the verdict rests on, below the tables: allocations, the flight
/// recorder, the watchdog, with misses the steal they met.
fn print_details(s: &PairSummary) {
    println!(
        "\n  misses: {} in warm-up (not counted), longest run {}, {} late answers discarded",
        s.plant.warmup_misses, s.plant.longest_miss_run, s.plant.stale_torques
    );
    let a = &s.allocations();
    println!(
        "  system allocations in the cycle: plant {}, controller {} (pool blocks for iceoryx2's per-loan state: {} and {})",
        a.plant,
        json(&a.controller),
        a.plant_pool,
        json(&a.controller_pool)
    );
    print_blackbox(&s.plant.blackbox);
    let w = &s.plant.watchdog;
    if w.safe_entries > 0 {
        println!(
            "  watchdog: {}",
            common::report::lines::safe_state(w, &s.plant.safe_torque)
        );
    }
}

fn print_blackbox(b: &common::report::BlackboxReport) {
    for d in &b.dumps {
        match &d.error {
            None => println!(
                "  flight recorder: {} — {} at seq {}, seqs {}..={} ({} rows)",
                d.file, d.incident, d.incident_seq, d.first_seq, d.last_seq, d.rows
            ),
            Some(e) => println!("  flight recorder: {} not written: {e}", d.file),
        }
    }
    if b.over_limit + b.writer_busy > 0 {
        println!(
            "  flight recorder: {} incident(s) not dumped ({} past the limit, {} with the writer busy)",
            b.over_limit + b.writer_busy,
            b.over_limit,
            b.writer_busy
        );
    }
}

fn print_guards(s: &PairSummary) {
    let tr = &s.plant.torque_rejections;
    let sr = s.controller.as_ref().map(|c| &c.sensor_rejections);
    let refused = tr.nan + tr.infinite + tr.late + tr.foreign_seq + tr.saturated;
    if refused + sr.map_or(0, |r| r.non_finite_y + r.non_finite_time + r.stale) > 0 {
        println!(
            "  guards: plant {}; controller {}",
            common::report::lines::torque_rejections(tr),
            sr.map_or("-".into(), common::report::lines::sensor_rejections)
        );
    }
    let c = s.controller.as_ref();
    for line in [
        common::report::lines::foreign("torques", &s.plant.foreign_torques),
        common::report::lines::foreign("telemetry samples", &s.plant.foreign_telemetry),
        c.and_then(|c| common::report::lines::foreign("sensor samples", &c.foreign_sensors)),
    ]
    .into_iter()
    .flatten()
    {
        println!("  rogue peers: {line}");
    }
    print_port_failures(&s.port_failures());
}

/// A line only when a port failed somewhere.
fn print_port_failures(p: &ByProcess<PortFailures>) {
    if p.plant.total() + p.controller.map_or(0, |c| c.total()) == 0 {
        return;
    }
    let counts = |f: Option<&PortFailures>| {
        f.map_or("-".into(), |f| {
            format!(
                "{} loan, {} send, {} notify, {} receive",
                f.loan, f.send, f.notify, f.receive
            )
        })
    };
    println!(
        "  port failures: plant {}; controller {}",
        counts(Some(&p.plant)),
        counts(p.controller.as_ref())
    );
}

fn print_processes(s: &PairSummary, out: &Path) {
    if let Some(lg) = &s.logger {
        println!(
            "  logger-proc: {} rows in {}; plant-state received {} (missed {}), telemetry {} (missed {})",
            lg.rows_written,
            lg.csv,
            lg.plant_state.received,
            lg.plant_state.missed,
            lg.telemetry.received,
            lg.telemetry.missed
        );
    }
    let cpu = s.cpu();
    let per_s = |c: Option<f64>| c.map_or("-".into(), |x| format!("{x:.2}"));
    println!(
        "  CPU per second of loop: plant {} ({} preemptions), controller {} ({} preemptions)",
        per_s(Some(cpu.plant.cpu_per_s)),
        cpu.plant.involuntary_switches,
        per_s(cpu.controller.map(|c| c.cpu_per_s)),
        json(&cpu.controller.map(|c| c.involuntary_switches))
    );
    print_wait(s);
    // What each process held of the CPU wake-up latency request (its rt step).
    let held = |steps: Option<&Vec<common::rt::RtStep>>| {
        steps
            .and_then(|v| v.iter().find(|st| st.step == "cpu latency"))
            .map_or("-".to_string(), |st| {
                format!("{}{}", if st.ok { "" } else { "FAILED: " }, st.detail)
            })
    };
    println!(
        "  CPU latency request: plant {}; controller {}",
        held(Some(&s.plant.rt)),
        held(s.controller.as_ref().map(|c| &c.rt))
    );
    let by_core: Vec<String> = s
        .steal_ms_per_s
        .iter()
        .map(|(c, v)| format!("core {c} {v:.1}"))
        .collect();
    println!(
        "  time stolen by the hypervisor (ms per s of run, /proc/stat): {}",
        by_core.join(", ")
    );
    let e = &s.environment;
    println!(
        "  machine: {} | {} | sched_rt_runtime_us {} | {} cores, isolated [{}] | governor {} | clock {}",
        e.kernel,
        e.preemption,
        e.sched_rt_runtime_us.as_deref().unwrap_or("?"),
        e.cores_online,
        e.isolated_cores.as_deref().unwrap_or(""),
        e.governor.as_deref().unwrap_or("n/a"),
        e.clocksource.as_deref().unwrap_or("?")
    );
    println!("  results in {}", out.display());
}

/// The fault-response table of `bench sim` and `bench pair`: each fault's
/// first second and the rest of the run, with the fault and without it.
pub fn print_fault_responses(responses: &[FaultResponse]) {
    if responses.is_empty() {
        return;
    }
    println!("  faults (with the fault / without it, same window):");
    for r in responses {
        for (label, w) in [("first", &r.first), ("rest", &r.rest)] {
            let th: Vec<String> = (0..4)
                .map(|i| format!("{:.2}", w.theta_max.with_fault[i] / w.theta_max.without[i]))
                .collect();
            println!(
                "    {:<22} {:>5} [{:.1}, {:.1}) s: tracking rms {:.3} / {:.3} rad | max |z1-ẑ1| {:.3} / {:.3} rad | max η {:.3} / {:.3} | max θ ratio [{}]{}",
                if label == "first" { r.fault.as_str() } else { "" },
                label,
                w.from,
                w.to,
                w.tracking_rms.with_fault,
                w.tracking_rms.without,
                w.motor_angle_error_max.with_fault,
                w.motor_angle_error_max.without,
                w.eta_max.with_fault,
                w.eta_max.without,
                th.join(", "),
                if w.finite { "" } else { "  (not finite)" }
            );
        }
    }
}
