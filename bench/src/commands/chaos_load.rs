//! `bench chaos-load`: the storm's built-in CPU load, so the in-suite run
//! needs nothing outside the project: a thread pinned to each of the
//! loop's cores, spinning at the default priority for the hold.

use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct ChaosLoadArgs {
    /// How long to spin (s).
    #[arg(long, value_name = "S")]
    pub seconds: f64,
    /// The cores to load, comma-separated (default: every core online).
    #[arg(long, value_delimiter = ',')]
    pub cores: Vec<usize>,
}

pub fn run(args: &ChaosLoadArgs) -> Result<(), crate::Failure> {
    if !(args.seconds.is_finite() && args.seconds >= 0.0) {
        return Err(crate::Failure::flag(
            "--seconds",
            args.seconds,
            "must be a time in seconds",
        ));
    }
    let cores = if args.cores.is_empty() {
        (0..common::rt::cores_online()).collect()
    } else {
        args.cores.clone()
    };
    let until = Instant::now() + Duration::from_secs_f64(args.seconds);
    let spinners: Vec<_> = cores
        .into_iter()
        .map(|core| {
            std::thread::spawn(move || {
                let _ = common::rt::pin_to_core(core);
                let mut x = 1u64;
                while Instant::now() < until {
                    for _ in 0..10_000 {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                }
            })
        })
        .collect();
    for s in spinners {
        let _ = s.join();
    }
    Ok(())
}
