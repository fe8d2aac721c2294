//! The façade every process uses: the layer crates under one name, plus the
//! command-line types the processes share ([`cli`]).
//!
//! | layer | crate | what |
//! |---|---|---|
//! | control | `flexjoint-control` | plant, observer, controller, `step()`, offline sim, faults (no I/O) |
//! | rt | `flexjoint-rt` | scheduling, pinning, clock, signals, counting allocator, histograms |
//! | wire | `flexjoint-wire` | payloads, services, QoS, ports, wait strategies (iceoryx2) |
//! | report | `flexjoint-report` | typed results and their files |
//!
//! A program that only wants the control law depends on `flexjoint-control`
//! alone.
//!
//! ```
//! use common::config::Config;
//! use common::sim::Simulation;
//!
//! let mut cfg = Config::default();
//! cfg.sim.duration = 1.0;
//! let run = Simulation::new(&cfg).unwrap().run();
//! assert_eq!(run.rows.len(), 1000);
//! ```

pub mod cli;
pub mod spec;

pub use flexjoint_control::{
    adapt, arm, compare, config, controller, design, fault, guard, integrate, law, mjcf, model,
    names, observer, quantile, reference, robust, sim, step, switching, transform, watchdog, Vec4,
};
pub use flexjoint_report as report;
pub use flexjoint_rt::{alloc_count, clock, say, stats};

/// Real-time set-up, the clock and its injected form.
pub mod rt {
    pub use flexjoint_rt::clock::{Clock, Monotonic, Wake};
    pub use flexjoint_rt::cpu::{CpuReport, CpuUsage};
    pub use flexjoint_rt::pm_qos::{
        cpu_latency_in_force, hold_cpu_latency, probe_idle, CpuLatency, IdleReport,
    };
    pub use flexjoint_rt::probe::{
        cores_online, rss_kb, running_as_root, steal_ms_by_core, Environment, Resources,
    };
    pub use flexjoint_rt::sched::{
        allowed_cpus, core_exists, keep_helpers_off, lock_memory, pin_to_core, prefault_stack,
        reserve_heap, set_fifo, set_idle, set_nice, set_timer_slack, RtReport, RtStep,
    };
    pub use flexjoint_rt::signals::{install_stop_handler, spawn_deaf, stop_requested};
    pub use flexjoint_rt::time::{clock_resolution_ns, now_ns, sleep_until_ns, spin_until_ns};
    pub use flexjoint_rt::{nap, steal, syscall_audit};
}
pub use flexjoint_wire::{census, channel, link, msg, observe, port, wait};
