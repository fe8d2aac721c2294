//! A bare iceoryx2 ping-pong of the loop's own payloads between two pinned
//! processes: the transport's share of the loop's round trip, with no
//! control code and no schedule. `bench pair --pingpong N` runs it in the
//! same run as the loop, so that the two can be compared side by side.

use std::process::{Command, Stdio};

use common::channel::{self, Kind, ServiceName};
use common::cli::CoreArg;
use common::msg::{flags, SensorSample, TorqueSample};
use common::rt;
use common::rt::nap::Hybrid;
use common::stats::LatencyHistogram;
use common::wait::{self, Receiver, WaitStrategy, Waited};

use crate::{echo_binary, MeasureError};

/// `flexjoint-echo pingpong`: the answering side.
#[derive(Clone, Debug, clap::Args)]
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

fn names(prefix: &str) -> Result<Names, MeasureError> {
    let n = |s: &str| channel::service_name(prefix, &format!("pingpong/{s}"));
    Ok(Names {
        ping: n("ping")?,
        pong: n("pong")?,
        ping_event: n("ping-event")?,
        pong_event: n("pong-event")?,
    })
}

/// Answers every ping with a pong of the same sequence number until END.
pub fn echo(args: &EchoArgs) -> Result<(), MeasureError> {
    let n = names(&args.prefix)?;
    let node = channel::node("pingpong-echo")?;
    let ping_svc = channel::pubsub::<SensorSample>(&node, &n.ping, Kind::Loop)?;
    let pong_svc = channel::pubsub::<TorqueSample>(&node, &n.pong, Kind::Loop)?;
    let publisher = channel::publisher(&pong_svc)?;
    let notifier = wait::notifier_for(&node, &n.pong_event, args.wait)?;
    let mut rx = Receiver::open(
        &node,
        &ping_svc,
        &n.ping_event,
        args.wait,
        Hybrid::default(),
    )?;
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
                .map_err(MeasureError::Unsent)?;
                let _ = channel::notify(notifier.as_ref());
            }
            _ => return Err(MeasureError::NoPing("pingpong-echo")),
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
) -> Result<LatencyHistogram, MeasureError> {
    let prefix = format!("{prefix}-pp{}", std::process::id());
    let n = names(&prefix)?;
    let mut child = Command::new(echo_binary()?)
        .args([
            "pingpong",
            "--prefix",
            &prefix,
            "--core",
            &echo_core.to_string(),
            "--wait",
            &wait.to_string(),
        ])
        .stdin(Stdio::null())
        .spawn()
        .map_err(MeasureError::io("cannot start the ping-pong echo"))?;
    let result = std::thread::scope(|scope| {
        scope
            .spawn(|| ping(&n, ping_core, warmup, rounds, pace_ns, wait))
            .join()
            .unwrap_or_else(|_| Err(MeasureError::Panicked("ping-pong")))
    });
    let status = child
        .wait()
        .map_err(MeasureError::io("waiting for the ping-pong echo"))?;
    if !status.success() && result.is_ok() {
        return Err(MeasureError::EchoEnded {
            peer: "ping-pong echo".into(),
            status,
        });
    }
    result
}

/// The pinging side, on a thread of its own pinned to `ping_core`: `warmup`
/// unrecorded and `rounds` recorded round trips, one every `pace_ns`.
fn ping(
    n: &Names,
    ping_core: CoreArg,
    warmup: u64,
    rounds: u64,
    pace_ns: u64,
    wait: WaitStrategy,
) -> Result<LatencyHistogram, MeasureError> {
    let node = channel::node("pingpong")?;
    let ping_svc = channel::pubsub::<SensorSample>(&node, &n.ping, Kind::Loop)?;
    let pong_svc = channel::pubsub::<TorqueSample>(&node, &n.pong, Kind::Loop)?;
    let publisher = channel::publisher(&ping_svc)?;
    let notifier = wait::notifier_for(&node, &n.ping_event, wait)?;
    let mut rx = Receiver::open(&node, &pong_svc, &n.pong_event, wait, Hybrid::default())?;
    let deadline = rt::now_ns() + 10_000_000_000;
    while channel::publishers(&pong_svc) == 0 || channel::subscribers(&ping_svc) == 0 {
        if rt::now_ns() > deadline {
            return Err(MeasureError::NoPeer {
                peer: "ping-pong echo",
                within_s: 10,
            });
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
        .map_err(MeasureError::Unsent)?;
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
    .map_err(MeasureError::Unsent)?;
    let _ = channel::notify(notifier.as_ref());
    if lost > 0 {
        eprintln!("bench: ping-pong: {lost} pongs lost (waited 100 ms each)");
    }
    Ok(hist)
}
