use flexjoint_launch::{Launch, LoopSpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut spec = LoopSpec {
        prefix: format!("my-loop-{}", std::process::id()),
        ..LoopSpec::default()
    };
    spec.scenario.sim.duration = 1.0; // s, at the default 1 kHz
    let mut run = Launch::new(spec).out("runs/my-loop").run()?;
    run.write_files();
    let summary = run.summary.as_ref().map_err(|e| e.to_string())?;
    println!(
        "{} misses of {} cycles",
        summary.plant.deadline_misses,
        summary.measured_cycles()
    );
    for line in flexjoint_launch::Verdict::of(summary).lines() {
        println!("{line}");
    }
    Ok(run.outcome()?)
}
