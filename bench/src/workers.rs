//! The worker threads and results folder of the many-run commands
//! (`bench robust`, `bench tune`).

use std::path::PathBuf;

use crate::Failure;

/// Where `bench robust` and `bench tune` run and write.
#[derive(clap::Args)]
pub struct Workers {
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Results folder, created if missing; default a fresh folder under runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

impl Workers {
    /// `--out`, or a fresh folder `runs/<kind>-…`; created.
    pub fn out_dir(&self, kind: &str) -> Result<PathBuf, Failure> {
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| flexjoint_launch::fresh_run_dir(kind));
        std::fs::create_dir_all(&out).map_err(|e| Failure::io("create", &out, e))?;
        Ok(out)
    }
}
