//! bench's command-line tests, one module per file, in one binary (linked
//! once): `cargo test --release -p bench --test bench_suite <file>::`.

mod cli;
mod documents;
mod thin_commands;
