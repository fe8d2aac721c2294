//! `bench rt-check`: the machine's real-time readiness on one screen.

use std::borrow::Cow;

use common::report::Document;
use common::rt::{Environment, IdleReport};
use serde::{Deserialize, Serialize};

use crate::Failure;

#[derive(clap::Args)]
pub struct RtCheckArgs {
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `bench rt-check --json`: what was read, each check, the idle states.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RtCheck {
    pub schema_version: u32,
    pub environment: Environment,
    pub checks: Vec<Item>,
    pub idle: IdleReport,
    pub idle_meaning: Vec<String>,
}

common::report::document!(RtCheck, "bench rt-check --json", 1);

/// One line of the verdict: what was read, whether it is fine for a hard
/// real-time loop, and what it means.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Item {
    pub item: Cow<'static, str>,
    pub value: String,
    pub ok: bool,
    pub meaning: String,
}

fn mib(b: u64) -> String {
    format!("{:.0} MiB", b as f64 / (1024.0 * 1024.0))
}

pub fn assess(e: &Environment) -> Vec<Item> {
    let mut v = kernel(e);
    v.extend(clocks(e));
    v.extend(memory(e));
    v
}

/// The kernel's scheduling: preemption, throttling, isolated and online cores.
fn kernel(e: &Environment) -> Vec<Item> {
    let mut v = Vec::new();
    let rt = e.preemption == "PREEMPT_RT";
    v.push(Item {
        item: Cow::Borrowed("preemption model"),
        value: e.preemption.clone(),
        ok: rt,
        meaning: if rt {
            "fully preemptible kernel: bounded scheduling latency".into()
        } else {
            "not PREEMPT_RT: kernel sections can delay a wake-up by hundreds of µs; expect long tails".into()
        },
    });
    let throttle = e
        .sched_rt_runtime_us
        .clone()
        .unwrap_or_else(|| "unknown".into());
    v.push(Item {
        item: Cow::Borrowed("RT throttling"),
        ok: throttle == "-1",
        meaning: if throttle == "-1" {
            "off: a SCHED_FIFO loop may use the whole core".into()
        } else {
            format!("sched_rt_runtime_us = {throttle}: SCHED_FIFO tasks are stopped for the rest of every second once they used that much; a spinning --rt loop stalls ~50 ms/s (echo -1 > /proc/sys/kernel/sched_rt_runtime_us)")
        },
        value: throttle,
    });
    let iso = e.isolated_cores.clone().unwrap_or_default();
    v.push(Item {
        item: Cow::Borrowed("isolated cores"),
        ok: !iso.is_empty(),
        meaning: if iso.is_empty() {
            "none: the scheduler and interrupts share the loop's cores (isolcpus=, nohz_full= on the kernel command line)".into()
        } else {
            "the loop can be pinned to cores nothing else runs on".into()
        },
        value: if iso.is_empty() { "none".into() } else { iso },
    });
    v.push(Item {
        item: Cow::Borrowed("cores online"),
        value: e.cores_online.to_string(),
        ok: e.cores_online >= 2,
        meaning: "plant and controller each want a core of their own".into(),
    });
    v
}

/// Time: the clock source, the frequency governor, the timer slack.
fn clocks(e: &Environment) -> Vec<Item> {
    let mut v = Vec::new();
    let cs = e.clocksource.clone().unwrap_or_else(|| "unknown".into());
    v.push(Item {
        item: Cow::Borrowed("clock source"),
        ok: cs == "tsc",
        meaning: if cs == "tsc" {
            "TSC: CLOCK_MONOTONIC is read in the vDSO, tens of ns".into()
        } else {
            format!("{cs}: clock reads may need a syscall or a slow device; timestamps cost more")
        },
        value: cs,
    });
    let gov = e.governor.clone();
    v.push(Item {
        item: Cow::Borrowed("CPU frequency governor"),
        ok: gov.as_deref().is_none_or(|g| g == "performance"),
        meaning: match gov.as_deref() {
            None => "not exposed (typical of a VM): the host decides".into(),
            Some("performance") => "fixed at the highest frequency".into(),
            Some(g) => format!("{g}: frequency changes add latency; set performance"),
        },
        value: gov.unwrap_or_else(|| "n/a".into()),
    });
    let slack = e.timer_slack_ns;
    v.push(Item {
        item: Cow::Borrowed("default timer slack"),
        value: slack.map_or("unknown".into(), |s| format!("{s} ns")),
        ok: true,
        meaning: "the loop processes set their own to 1 ns (unprivileged); the default 50 µs would make every sleep late".into(),
    });
    v
}

/// Memory: the memlock limit, /dev/shm.
fn memory(e: &Environment) -> Vec<Item> {
    let mut v = Vec::new();
    let memlock = e.memlock_limit_bytes;
    let root = common::rt::running_as_root();
    v.push(Item {
        item: Cow::Borrowed("memlock limit"),
        value: memlock.map_or("unlimited".into(), mib),
        ok: root || memlock.is_none_or(|m| m >= 512 * 1024 * 1024),
        meaning: if root {
            "running as root: mlockall() is not bound by the limit (CAP_IPC_LOCK)".into()
        } else {
            "--rt calls mlockall(); a process larger than the limit (without CAP_IPC_LOCK) is refused".into()
        },
    });
    v.push(Item {
        item: Cow::Borrowed("/dev/shm"),
        value: match (e.shm_total_bytes, e.shm_free_bytes) {
            (Some(t), Some(f)) => format!("{} free of {}", mib(f), mib(t)),
            _ => "not mounted".into(),
        },
        ok: e.shm_free_bytes.is_some_and(|f| f >= 64 * 1024 * 1024),
        meaning: "iceoryx2 keeps its shared-memory segments here".into(),
    });
    v
}

pub fn run(args: &RtCheckArgs) -> Result<(), Failure> {
    let env = Environment::probe();
    let items = assess(&env);
    let idle = common::rt::probe_idle();
    if args.json {
        let doc = RtCheck {
            schema_version: RtCheck::SCHEMA_VERSION,
            idle_meaning: idle.meaning(),
            environment: env,
            checks: items,
            idle,
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).map_err(|source| Failure::Json {
                what: "the checks",
                source,
            })?
        );
        return Ok(());
    }
    println!(
        "real-time readiness of {} ({})",
        env.hostname.as_deref().unwrap_or("?"),
        env.kernel
    );
    for i in &items {
        println!(
            "  [{}] {:<26} {:<28} {}",
            if i.ok { "ok  " } else { "warn" },
            i.item,
            i.value,
            i.meaning
        );
    }
    print_idle(&idle);
    let warns = items.iter().filter(|i| !i.ok).count();
    println!(
        "\n  {warns} of {} checks warn; medians and same-run ratios stay meaningful, tails are the machine's",
        items.len()
    );
    Ok(())
}

/// The idle states and the PM QoS request: how fast a sleeping loop wakes.
fn print_idle(idle: &common::rt::IdleReport) {
    println!(
        "\n  CPU idle: driver {}, governor {}, request in force {}",
        idle.driver.as_deref().unwrap_or("none"),
        idle.governor.as_deref().unwrap_or("none"),
        idle.request_in_force
            .map_or("unknown (root only)".into(), |v| format!("{v} µs"))
    );
    for s in idle.states.iter().filter(|s| s.cpu == 0) {
        println!(
            "    cpu0 {:<14} exit {:>5} µs  residency {:>5} µs  {}  entered {} times",
            s.name,
            s.latency_us,
            s.residency_us,
            if s.disabled { "disabled" } else { "enabled " },
            s.usage
        );
    }
    for m in idle.meaning() {
        println!("    - {m}");
    }
}
