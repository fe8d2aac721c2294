//! `bench link`: what a link between two iceoryx2 domains (iceoryx2's
//! `iox2 link tunnel zenoh`, docs/remote.md) does to the loop's samples,
//! measured by [`flexjoint_measure::link`]: run on the remote domain, it
//! subscribes to `<prefix>/sensor` and `<prefix>/plant-state` as a logger
//! does, drains them every `--poll-us`, and for `--duration` s from the
//! first sample (or until the plant's END) records each sample's one-way
//! delay, the samples received, the seqs lost and the throughput; run on
//! the loop's own domain it gives the baseline. The delay is meaningful
//! only when both clocks are one machine's ([`CLOCK_NOTE`]).

pub mod ready;

use std::time::Duration;

use common::channel::{self, ServiceNames};
pub use flexjoint_measure::link::{Ended, Report};
use flexjoint_measure::link::{
    Figures, LinkError, LinkOptions, Meter, CLOCK_NOTE, PLANT_STATE_NOTE,
};

use crate::Failure;

#[derive(clap::Args)]
pub struct LinkArgs {
    /// Prefix of the loop's services.
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// How long to measure from the first sample (s); 0: until the plant's
    /// END sample, the loop's silence (--loop-timeout) or a signal.
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub duration: f64,
    /// Sleep between two drains (µs); 0 spins (a core's worth of CPU).
    #[arg(long, default_value_t = 500, value_name = "US")]
    pub poll_us: u64,
    /// How long to wait for the first sample (s); then exit 1.
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub wait_for_loop: f64,
    /// Once measuring, the loop counts as gone after this long without a
    /// sample (s); the figures so far are printed.
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub loop_timeout: f64,
    /// Print the figures as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn validate(args: &LinkArgs) -> Result<(), Failure> {
    let checks = [
        ("--duration", args.duration, 0.0),
        ("--wait-for-loop", args.wait_for_loop, f64::MIN_POSITIVE),
        ("--loop-timeout", args.loop_timeout, f64::MIN_POSITIVE),
    ];
    for (flag, v, least) in checks {
        if !(v.is_finite() && v >= least && v <= 86_400.0) {
            let range = if least == 0.0 {
                "in [0, 86400]"
            } else {
                "in (0, 86400]"
            };
            return Err(Failure::flag(flag, v, format!("must be {range} s")));
        }
    }
    if args.poll_us > 1_000_000 {
        return Err(Failure::flag(
            "--poll-us",
            args.poll_us,
            "must be at most 1000000 (1 s)",
        ));
    }
    Ok(())
}

pub fn run(args: &LinkArgs) -> Result<(), Failure> {
    validate(args)?;
    let names = ServiceNames::new(&args.prefix)?;
    common::rt::install_stop_handler();
    let meter = Meter::open(&names)?;
    // A start barrier for whoever starts the loop after this (tests, scripts).
    common::say!(
        "bench link: subscribed to {}/{{sensor,plant-state}}",
        args.prefix
    );
    let opts = LinkOptions {
        prefix: args.prefix.clone(),
        duration: Duration::from_secs_f64(args.duration),
        poll: Duration::from_micros(args.poll_us),
        wait_for_loop: Duration::from_secs_f64(args.wait_for_loop),
        loop_timeout: Duration::from_secs_f64(args.loop_timeout),
    };
    let report = meter.run(&opts).map_err(|e| failure(e, args))?;
    if args.json {
        let json = serde_json::to_string_pretty(&report).map_err(|source| Failure::Json {
            what: "the figures",
            source,
        })?;
        println!("{json}");
    } else {
        print_table(&report);
    }
    if report.ended_by == Ended::Signal {
        return Err(Failure::Stopped { then: None });
    }
    Ok(())
}

/// The measurement's failure in the command's words.
fn failure(e: LinkError, args: &LinkArgs) -> Failure {
    match e {
        LinkError::Channel(e) => e.into(),
        LinkError::Stopped => Failure::Stopped {
            then: Some(" before any sample".into()),
        },
        LinkError::NoSample {
            prefix, publisher, ..
        } => Failure::NotWithin {
            what: format!("no sample on '{prefix}/sensor' nor '{prefix}/plant-state'"),
            within_s: args.wait_for_loop,
            why: format!(": {}", flexjoint_measure::link::no_sample_why(publisher)).into(),
        },
    }
}

fn us(ns: Option<u64>) -> String {
    ns.map_or_else(|| "-".into(), |v| format!("{:.1}", v as f64 / 1e3))
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "-".into(), |v| format!("{v:.decimals$}"))
}

fn print_row(name: &str, f: &Figures) {
    let d = f.delay_ns.as_ref();
    println!(
        "  {:<12}{:>9} {:>9} {:>9} {:>9} {:>10} {:>7} {:>7} {:>11} {:>11}",
        name,
        us(d.map(|d| d.p50)),
        us(d.map(|d| d.p99)),
        us(d.map(|d| d.p999)),
        us(d.map(|d| d.max)),
        f.received,
        f.lost,
        format!("{:.3}", f.lost_pct),
        opt(f.rate_hz, 1),
        opt(f.bytes_per_s, 0),
    );
}

fn print_table(r: &Report) {
    let ended = match r.ended_by {
        Ended::Duration => "after --duration".to_string(),
        Ended::End => format!("at the plant's END (seq {})", r.end_seq.unwrap_or(0)),
        Ended::Silence => "loop silent for --loop-timeout".to_string(),
        Ended::Signal => "by a signal".to_string(),
    };
    println!(
        "bench link {}: {:.1} s measured, ended {ended}, drained every {} µs",
        r.prefix, r.measured_s, r.poll_us
    );
    println!("  {CLOCK_NOTE}\n");
    println!("  {:<12}{:^39}", "", "one-way delay (µs)");
    println!(
        "  {:<12}{:>9} {:>9} {:>9} {:>9} {:>10} {:>7} {:>7} {:>11} {:>11}",
        "service",
        "p50",
        "p99",
        "p99.9",
        "max",
        "received",
        "lost",
        "loss %",
        "samples/s",
        "bytes/s"
    );
    print_row("sensor", &r.sensor);
    print_row("plant-state", &r.plant_state);
    for (name, f) in [("sensor", &r.sensor), ("plant-state", &r.plant_state)] {
        if f.out_of_order > 0 || f.clock_behind > 0 {
            println!(
                "  {name}: {} out of order (a duplicate, a reordering or a new loop), {} stamped before their sample (clocks differ)",
                f.out_of_order, f.clock_behind
            );
        }
    }
    println!("\n  {PLANT_STATE_NOTE}");
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spoils one value of good arguments.
    type Spoil = fn(&mut LinkArgs);

    fn args() -> LinkArgs {
        LinkArgs {
            prefix: "p".into(),
            duration: 10.0,
            poll_us: 500,
            wait_for_loop: 10.0,
            loop_timeout: 2.0,
            json: false,
        }
    }

    #[test]
    fn bad_values_are_refused_by_flag_name_with_exit_code_2() {
        let cases: [(Spoil, &str); 6] = [
            (
                |a| a.duration = -1.0,
                "--duration -1: must be in [0, 86400] s",
            ),
            (|a| a.duration = f64::NAN, "--duration NaN"),
            (
                |a| a.wait_for_loop = 0.0,
                "--wait-for-loop 0: must be in (0, 86400] s",
            ),
            (|a| a.loop_timeout = f64::INFINITY, "--loop-timeout inf"),
            (
                |a| a.poll_us = 2_000_000,
                "--poll-us 2000000: must be at most",
            ),
            (|a| a.duration = 1e6, "--duration 1000000"),
        ];
        for (spoil, want) in cases {
            let mut a = args();
            spoil(&mut a);
            let e = validate(&a).expect_err(want);
            assert!(e.to_string().starts_with(want), "{e} (want {want})");
            assert_eq!(e.exit_code(), 2);
        }
        let mut a = args();
        a.duration = 0.0;
        a.poll_us = 0;
        assert!(validate(&a).is_ok(), "0 s: until END; 0 µs: spin");
    }
}
