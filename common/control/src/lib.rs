//! The control core of the flexible-joint loop, free of I/O.
//!
//! The plant of the paper's eq. (52) ([`model`]) and the arm a loop
//! drives, the plant with its faults ([`arm`]), the observer coordinates
//! ([`transform`]), the adaptive-gain smooth sliding observer ([`observer`])
//! and controller ([`controller`]) with their switching functions
//! ([`switching`]) and λ-modification laws ([`adapt`]), the references
//! ([`reference`]), the gain design and the paper's bounds ([`design`]), the
//! per-period [`step`](step::ObserverController::step) that both the offline
//! simulation and the real-time controller call, the offline closed loop
//! ([`sim`]), the fault model ([`fault`]), the plant's judgement of an answer
//! ([`guard`]) and its watchdog ([`watchdog`]), one run's verdict over a
//! space of true plants ([`robust`]), comparisons of runs in which a NaN
//! or a missing row is a difference ([`compare`]), the one quantile of a
//! set of runs ([`quantile`]), the TOML configuration
//! ([`config`]) and the name tables of its enums ([`names`]).
//!
//! Nothing here reaches iceoryx2, clap or libc (a test reads `cargo
//! metadata` to keep it so): the crate builds for an embedded target or a
//! program without IPC. See `../shared/design/model.md` for the reading of
//! the paper's equations implemented here.
//!
//! ```
//! use flexjoint_control::config::Config;
//! use flexjoint_control::sim::Simulation;
//!
//! let mut cfg = Config::default();
//! cfg.sim.duration = 1.0;
//! let run = Simulation::new(&cfg).unwrap().run();
//! assert_eq!(run.rows.len(), 1000);
//! assert!(run.rows.iter().all(|r| r.y.is_finite()));
//! ```

pub mod adapt;
pub mod arm;
pub mod compare;
pub mod config;
pub mod controller;
pub mod design;
pub mod fault;
pub mod guard;
pub mod integrate;
pub mod law;
pub mod mjcf;
pub mod model;
pub mod names;
pub mod observer;
pub mod quantile;
pub mod reference;
pub mod robust;
pub mod sim;
pub mod step;
pub mod switching;
pub mod transform;
pub mod watchdog;

/// State vectors of the fourth-order plant and observer.
pub type Vec4 = nalgebra::Vector4<f64>;
