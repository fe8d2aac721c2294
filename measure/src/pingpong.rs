//! A bare iceoryx2 ping-pong of the loop's own payloads between two pinned
//! processes: the transport's share of the loop's round trip, with no
//! control code and no schedule. `bench pair --pingpong N` runs it in the
//! same run as the loop, so that the two can be compared side by side.

use std::process::{Command, Stdio};

use common::channel::{self, Kind};
use common::cli::CoreArg;
use common::msg::{flags, SensorSample, TorqueSample};
use common::rt;
use common::stats::LatencyHistogram;
use common::wait::{self, Receiver, WaitStrategy, Waited};
use iceoryx2::prelude::*;

use crate::Failure;

/// A ping or pong that could not be published ends the measurement: its
/// round would time out and count as a slow one.
fn unsent(e: common::channel::SendFailure) -> Failure {
    Failure::Run(format!("ping-pong: publishing failed at the {e:?} step"))
}

/// The hidden `bench pingpong-echo` subcommand: the answering side.
#[derive(clap::Args)]
pub struct EchoArgs {
    #[arg(long)]
    pub prefix: String,
    #[arg(long, default_value = "1")]
    pub core: CoreArg,
    #[arg(long, default_value = "spin", value_parser = |s: &str| s.parse::<WaitStrategy>())]
    pub wait: WaitStrategy,
}

/// Ping, pong and their event services under `prefix`.
struct Names {
    ping: ServiceName,
    pong: ServiceName,
    ping_event: ServiceName,
    pong_event: ServiceName,
}

fn names(prefix: &str) -> Result<Names, Failure> {
    let n = |s: &str| {
        ServiceName::new(&format!("{prefix}/pingpong/{s}"))
            .map_err(|e| Failure::Usage(format!("prefix '{prefix}': {e:?}")))
    };
    Ok(Names {
        ping: n("ping")?,
        pong: n("pong")?,
        ping_event: n("ping-event")?,
        pong_event: n("pong-event")?,
    })
}

fn io<E: std::fmt::Display>(e: E) -> Failure {
    Failure::Run(e.to_string())
}

/// Answers every ping with a pong of the same sequence number until END.
pub fn echo(args: &EchoArgs) -> Result<(), Failure> {
    let n = names(&args.prefix)?;
    let node = channel::node("pingpong-echo")?;
    let ping_svc = channel::pubsub::<SensorSample>(&node, &n.ping, Kind::Loop)?;
    let pong_svc = channel::pubsub::<TorqueSample>(&node, &n.pong, Kind::Loop)?;
    let publisher = channel::publisher(&pong_svc)?;
    let notifier = wait::notifier_for(&node, &n.pong_event, args.wait)?;
    let mut rx = Receiver::open(&node, &ping_svc, &n.ping_event, args.wait, 0)?;
    if let Some(c) = args.core.get() {
        rt::pin_to_core(c);
    }
    let give_up_after = 10_000_000_000;
    loop {
        match rx.wait(rt::now_ns() + give_up_after, 0, |_| true) {
            Waited::Got(s) if s.flags & flags::END != 0 => return Ok(()),
            Waited::Got(s) => {
                channel::publish(
                    &publisher,
                    TorqueSample {
                        seq: s.seq,
                        t_sample_ns: s.t_sample_ns,
                        ..Default::default()
                    },
                )
                .map_err(unsent)?;
                let _ = channel::notify(notifier.as_ref());
            }
            _ => return Err(Failure::Run("pingpong-echo: no ping for 10 s".into())),
        }
    }
}

/// Runs `rounds` round trips after `warmup` unrecorded ones, the pinging
/// side on a thread pinned to `ping_core`, the echo in a child process on
/// `echo_core`; one ping every `pace_ns` (0: back to back).
///
/// The pace matters: back to back, caches and branch predictors stay hot;
/// at a loop's pace they cool between rounds and the same transport
/// measures slower (docs/benchmarks.md, §2), so the loop is compared with
/// the ping-pong paced like the loop.
pub fn measure(
    prefix: &str,
    ping_core: CoreArg,
    echo_core: CoreArg,
    warmup: u64,
    rounds: u64,
    pace_ns: u64,
    wait: WaitStrategy,
) -> Result<LatencyHistogram, Failure> {
    let prefix = format!("{prefix}-pp{}", std::process::id());
    let n = names(&prefix)?;
    let (ping, pong) = (&n.ping, &n.pong);
    let exe = std::env::current_exe().map_err(io)?;
    let mut child = Command::new(exe)
        .args([
            "pingpong-echo",
            "--prefix",
            &prefix,
            "--core",
            &echo_core.to_string(),
            "--wait",
            &wait.to_string(),
        ])
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| Failure::Run(format!("cannot start the ping-pong echo: {e}")))?;
    let result = std::thread::scope(|scope| {
        scope
            .spawn(|| -> Result<LatencyHistogram, Failure> {
                let node = channel::node("pingpong")?;
                let ping_svc = channel::pubsub::<SensorSample>(&node, ping, Kind::Loop)?;
                let pong_svc = channel::pubsub::<TorqueSample>(&node, pong, Kind::Loop)?;
                let publisher = channel::publisher(&ping_svc)?;
                let notifier = wait::notifier_for(&node, &n.ping_event, wait)?;
                let mut rx = Receiver::open(&node, &pong_svc, &n.pong_event, wait, 0)?;
                let deadline = rt::now_ns() + 10_000_000_000;
                while pong_svc.dynamic_config().number_of_publishers() == 0
                    || ping_svc.dynamic_config().number_of_subscribers() == 0
                {
                    if rt::now_ns() > deadline {
                        return Err(Failure::Run(
                            "ping-pong echo did not connect within 10 s".into(),
                        ));
                    }
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                if let Some(c) = ping_core.get() {
                    rt::pin_to_core(c);
                }
                let mut hist = LatencyHistogram::new();
                let mut lost = 0u64;
                let start = rt::now_ns();
                for seq in 0..warmup + rounds {
                    if pace_ns > 0 {
                        // Same absolute schedule as the plant's.
                        rt::spin_until_ns(start + seq * pace_ns);
                    }
                    let t0 = rt::now_ns();
                    channel::publish(
                        &publisher,
                        SensorSample {
                            seq,
                            t_sample_ns: t0,
                            ..Default::default()
                        },
                    )
                    .map_err(unsent)?;
                    let _ = channel::notify(notifier.as_ref());
                    match rx.wait(t0 + 100_000_000, t0, |t: &TorqueSample| t.seq == seq) {
                        Waited::Got(_) if seq >= warmup => hist.record(rt::now_ns() - t0),
                        Waited::Got(_) => {}
                        _ => lost += 1,
                    }
                }
                channel::publish(
                    &publisher,
                    SensorSample {
                        seq: warmup + rounds,
                        flags: flags::END,
                        ..Default::default()
                    },
                )
                .map_err(unsent)?;
                let _ = channel::notify(notifier.as_ref());
                if lost > 0 {
                    eprintln!("bench: ping-pong: {lost} pongs lost (waited 100 ms each)");
                }
                Ok(hist)
            })
            .join()
            .unwrap_or_else(|_| Err(Failure::Run("ping-pong thread panicked".into())))
    });
    let status = child.wait().map_err(io)?;
    if !status.success() && result.is_ok() {
        return Err(Failure::Run(format!("ping-pong echo ended with {status}")));
    }
    result
}
