//! The common crate's integration tests that share a process well, one
//! module per file, in one binary (linked once). The allocation proofs and
//! `heap_reserve.rs` measure the whole process and stay binaries of their
//! own: `cargo test --release -p common --test common_suite <file>::`.

mod closed_loop;
mod faults;
mod iceoryx2_imports;
mod laws;
mod layers;
mod wire_contract;
