//! `flexjoint-echo`: the answering side of the ping-pongs, a process of its
//! own as the loop's controller is. Started by the measurements
//! ([`flexjoint_measure::pingpong::measure`],
//! [`flexjoint_measure::transports::turn`]), not by hand; it answers until
//! the pinging side sends its end mark.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use flexjoint_measure::{pingpong, transports};

#[derive(Parser)]
#[command(
    name = "flexjoint-echo",
    version,
    about = "The answering side of flexjoint-measure's ping-pongs (started by them)"
)]
struct Cli {
    #[command(subcommand)]
    echo: Echo,
}

#[derive(Subcommand)]
enum Echo {
    /// Answers the loop's payloads over iceoryx2 (`pingpong::measure`).
    Pingpong(pingpong::EchoArgs),
    /// Answers over one transport (`transports::turn`).
    Transport(transports::EchoArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().echo {
        Echo::Pingpong(args) => pingpong::echo(&args),
        Echo::Transport(args) => transports::echo(args.transport, &args.dir, args.core),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("flexjoint-echo: error: {e}");
            ExitCode::FAILURE
        }
    }
}
