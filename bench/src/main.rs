//! `bench`: the launcher, offline simulation and benchmarks of the
//! flexible-joint observer-controller loop.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use bench::commands::{
    chaos, chaos_flood, chaos_load, clean, design, export, foxglove, hostile, jitter, laws, link,
    pair, reindex, replay, robust, rtcheck, sim, soak, sweep, top, transports, tune,
};
use bench::Failure;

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
    /// Feeds a recording (bench pair --record, logger-proc --record) to a real controller-proc in lockstep and compares every answer bit for bit.
    Replay(replay::ReplayArgs),
    /// Writes a recording as MCAP (Foxglove), a Perfetto timeline of both processes, or a ROS 2 bag.
    Export(export::ExportArgs),
    /// Makes a ROS 2 bag whose writer was killed whole again (its storage file and metadata.yaml), as ros2 bag reindex.
    Reindex(reindex::ReindexArgs),
    /// Closed loop offline, in one process, with the controller's own step().
    Sim(sim::SimArgs),
    /// Prints the gain design (Γ, Θ, poles, P) and the paper's bounds.
    Design(design::DesignArgs),
    /// Ping-pong of the loop's payloads over iceoryx2, the shared-memory floor, sockets and pipes.
    Transports(transports::TransportsArgs),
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
    /// A live view of a running loop from the wire: rates, latency, misses and their causes, plots.
    Top(top::TopArgs),
    /// Serves the running loop to Foxglove over its WebSocket protocol, live, from the wire.
    Foxglove(foxglove::FoxgloveArgs),
    /// Hostile clients against a live server (bench foxglove): silent, dripped, oversized, flooding, garbage, a storm.
    Hostile(hostile::HostileArgs),
    /// One-way delay, loss and throughput of the loop's samples as received here (run on a domain a link bridges the loop to).
    Link(link::LinkArgs),
    /// Waits until the iceoryx2 links to another domain on this machine carry the loop's samples across (start the plant after it).
    LinkReady(link::ready::ReadyArgs),
    /// Monte Carlo and grid sweeps of the true plant around the nominal: where the loop holds.
    Robust(robust::RobustArgs),
    /// Chooses gains by measurement: Nelder-Mead over a set of plants, reported on a held-out set.
    Tune(tune::TuneArgs),
    /// Every controller law, literature and tuned gains, on the same held-out plants and faults, side by side.
    Laws(laws::LawsArgs),
    /// A loop under a seeded storm of overlapping faults and load, every cycle of every process life accounted.
    Chaos(chaos::ChaosArgs),
    /// The built-in CPU load of bench chaos (a spinning thread on each core).
    #[command(hide = true)]
    ChaosLoad(chaos_load::ChaosLoadArgs),
    /// A rogue peer on one of the loop's services (forged samples, a hoarding subscriber, publisher churn).
    #[command(hide = true)]
    ChaosFlood(chaos_flood::ChaosFloodArgs),
    /// Prints the full configuration (defaults, or what --config and flags give) as TOML.
    Config(sim::ConfigArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Every command may draw: the shipped font, before any picture.
    bench::render::canvas::register_fonts();
    let result = match cli.command {
        Command::Pair(args) => pair::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Export(args) => export::run(&args),
        Command::Reindex(args) => reindex::run(&args),
        Command::Sim(args) => sim::run(&args),
        Command::Design(args) => design::run(&args),
        Command::Config(args) => sim::print_config(&args),
        Command::Jitter(args) => jitter::run(&args),
        Command::Sweep(args) => sweep::run(&args),
        Command::Soak(args) => soak::run(&args),
        Command::Transports(args) => transports::run(&args),
        Command::RtCheck(args) => rtcheck::run(&args),
        Command::Clean(args) => clean::run(&args),
        Command::Top(args) => top::run(&args),
        Command::Foxglove(args) => foxglove::run(&args),
        Command::Hostile(args) => hostile::run(&args),
        Command::Link(args) => link::run(&args),
        Command::LinkReady(args) => link::ready::run(&args),
        Command::Robust(args) => robust::run(&args),
        Command::Tune(args) => tune::run(&args),
        Command::Laws(args) => laws::run(&args),
        Command::Chaos(args) => chaos::run(&args),
        Command::ChaosLoad(args) => chaos_load::run(&args),
        Command::ChaosFlood(args) => chaos_flood::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // A stop by a signal and a "differs" are answers, not errors.
        Err(e) if e.exit_code() == 130 || matches!(e, Failure::Differs(_)) => {
            eprintln!("bench: {e}");
            ExitCode::from(e.exit_code())
        }
        Err(e) => {
            eprintln!("bench: error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
