//! The measurements against their echo process, `flexjoint-echo` (which
//! cargo builds for these tests, and which the measurements find beside
//! the running program as the launcher finds the loop's binaries).

use std::process::Command;

use common::cli::CoreArg;
use common::stats::LatencyHistogram;
use common::wait::WaitStrategy;
use flexjoint_measure::pingpong;
use flexjoint_measure::transports::{self, Transport, Turn};

#[test]
fn a_pingpong_times_every_round_it_was_asked_for_against_the_echo_process() {
    let prefix = format!("test-measure-{}", std::process::id());
    let (warmup, rounds) = (100, 2_000);
    let h = pingpong::measure(
        &prefix,
        CoreArg::None,
        CoreArg::None,
        warmup,
        rounds,
        0,
        WaitStrategy::Spin,
    )
    .unwrap();
    let s = h.summary();
    // Only the rounds after the warm-up are timed, each once.
    assert_eq!(s.count, rounds, "{s:?}");
    assert!(s.min > 0 && s.min <= s.p50 && s.p50 <= s.max, "{s:?}");
}

#[test]
fn a_transport_turn_over_a_unix_socket_times_every_trip() {
    let turn = Turn {
        warmup: 50,
        trips: 500,
        ping_core: CoreArg::None,
        echo_core: CoreArg::None,
        loop_period_ns: 1_000_000,
    };
    let mut h = LatencyHistogram::new();
    transports::turn(Transport::UdsDgramSpin, &turn, &mut h).unwrap();
    assert_eq!(h.summary().count, 500);
}

#[test]
fn the_echo_refuses_what_it_does_not_know_with_exit_code_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_flexjoint-echo"))
        .args(["pingpong", "--wait", "sometimes", "--prefix", "x"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sometimes"));
}
