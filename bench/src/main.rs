//! `bench`: the launcher, offline simulation and benchmarks of the
//! flexible-joint observer-controller loop.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod clean;
mod design_cmd;
mod jitter;
mod output;
mod pair;
mod pingpong;
mod plot;
mod progress;
mod rtcheck;
mod sim_cmd;
mod soak;
mod sweep;
mod transports;

#[derive(Parser)]
#[command(
    name = "bench",
    version,
    about = "Flexible-joint observer-controller: offline simulation, design and benchmarks"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Launches plant-proc and controller-proc over iceoryx2 and reports whether the loop met its budget.
    Pair(pair::PairArgs),
    /// Closed loop offline, in one process, with the controller's own step().
    Sim(sim_cmd::SimArgs),
    /// Prints the gain design (Γ, Θ, poles, P) and the paper's bounds.
    Design(design_cmd::DesignArgs),
    /// The answering side of the bare ping-pong (started by bench itself).
    #[command(hide = true)]
    PingpongEcho(pingpong::EchoArgs),
    /// Ping-pong of the loop's payloads over iceoryx2, the shared-memory floor, sockets and pipes.
    Transports(transports::TransportsArgs),
    /// The answering side of `bench transports` (started by bench itself).
    #[command(hide = true)]
    TransportEcho(transports::EchoArgs),
    /// The closed loop across rates and wait strategies: misses, round trip, CPU; table and plot.
    Sweep(sweep::SweepArgs),
    /// Long runs with the logger attached: allocations, resident memory, every sample and miss accounted.
    Soak(soak::SoakArgs),
    /// Cyclictest-style wake-up latency of the periodic timer alone.
    Jitter(jitter::JitterArgs),
    /// The machine's real-time readiness: kernel, throttling, cores, clocks, limits.
    RtCheck(rtcheck::RtCheckArgs),
    /// Removes what dead iceoryx2 nodes left on a prefix; lists what live processes still use.
    Clean(clean::CleanArgs),
    /// Prints the full configuration (defaults, or what --config and flags give) as TOML.
    Config(sim_cmd::ConfigArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Pair(args) => pair::run(&args),
        Command::Sim(args) => sim_cmd::run(&args),
        Command::Design(args) => design_cmd::run(&args),
        Command::Config(args) => sim_cmd::print_config(&args),
        Command::PingpongEcho(args) => pingpong::echo(&args),
        Command::Jitter(args) => jitter::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Soak(args) => soak::run(&args),
        Command::Transports(args) => transports::run(&args),
        Command::TransportEcho(args) => transports::echo(&args),
        Command::RtCheck(args) => rtcheck::run(&args),
        Command::Clean(args) => clean::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ Failure::Stopped(_)) => {
            eprintln!("bench: {e}");
            ExitCode::from(e.exit_code())
        }
        Err(e) => {
            eprintln!("bench: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// An error that ends a command: bad input (exit 2) or a failed run (exit 1).
#[derive(Debug)]
pub enum Failure {
    Usage(String),
    Run(String),
    /// Ended early by SIGINT/SIGTERM, cleanly (exit 130).
    Stopped(String),
}

impl Failure {
    fn exit_code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Run(_) => 1,
            Failure::Stopped(_) => 130,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Usage(m) | Failure::Run(m) | Failure::Stopped(m) => f.write_str(m),
        }
    }
}

impl From<common::config::ConfigError> for Failure {
    fn from(e: common::config::ConfigError) -> Self {
        Failure::Usage(e.to_string())
    }
}
