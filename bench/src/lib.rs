//! The library behind the `bench` command: one module a subcommand
//! ([`commands`]: parse, call a library, render), the shared pieces they
//! use, and the typed JSON document each command writes (each a
//! [`common::report::Document`], read back by the tests).

pub mod commands;
pub mod failure;
pub mod point;
pub mod render;
pub mod watch;
pub mod workers;

pub use failure::Failure;
