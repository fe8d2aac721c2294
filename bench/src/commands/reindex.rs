//! `bench reindex BAG`: a ROS 2 bag of `logger-proc --rosbag2` whose
//! writer was killed made whole, as `ros2 bag reindex` does for rosbag2's
//! own: its storage file written again up to its last whole chunk, with
//! the summary and footer readers such as rosbags need, and its
//! `metadata.yaml` (docs/viewers.md). A whole bag is left as it is, its
//! metadata.yaml written again.

use std::path::PathBuf;

use flexjoint_export::rosbag2::{reindex, ReindexedFile};

use crate::Failure;

#[derive(clap::Args)]
pub struct ReindexArgs {
    /// The bag's folder (`logger-proc --rosbag2 DIR`, `bench pair --rosbag2 DIR`).
    #[arg(value_name = "BAG")]
    pub bag: PathBuf,
    /// Print what was done as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &ReindexArgs) -> Result<(), Failure> {
    let done = reindex(&args.bag)?;
    for f in &done.files {
        eprintln!("bench reindex: {}", said(f));
    }
    eprintln!(
        "bench reindex: {}: metadata.yaml written: {} messages on {} topics",
        args.bag.display(),
        done.messages.values().sum::<u64>(),
        done.messages.len()
    );
    if args.json {
        let json = serde_json::to_string_pretty(&done).map_err(|source| Failure::Json {
            what: "the reindex report",
            source,
        })?;
        println!("{json}");
    }
    Ok(())
}

fn said(f: &ReindexedFile) -> String {
    if f.whole {
        format!("{}: whole, {} messages", f.path.display(), f.messages)
    } else {
        format!(
            "{}: cut; written again whole with its {} messages, the {} bytes after its last whole chunk left out",
            f.path.display(),
            f.messages,
            f.dropped_bytes
        )
    }
}
