//! Every multi-process and command-line integration test of the loop, one
//! module per file, in one binary: linked once instead of once per file.
//! A test that starts the loop's processes takes
//! [`integration_tests::one_loop`], so no two loops share the two cores.
//! One file's tests: `cargo test --release -p integration-tests --test suite <file>::`.

mod access;
mod bad_input;
mod bad_outputs;
mod bench_cli;
mod bench_documents;
mod binaries;
mod blackbox;
mod chaos;
mod cpu_latency;
mod crashes;
mod cycle_syscalls;
mod faults;
mod first_screen;
mod frozen_controller;
mod guards;
mod hostile_clients;
mod iox2_cli;
mod launch;
mod law_comparison;
mod link;
mod lockstep;
mod logger;
mod loop_faults;
mod miss_causes;
mod mujoco;
mod pair;
mod peer_churn;
mod plant_episodes;
mod python_peers;
mod remote;
mod replay;
mod restart;
mod robust;
mod rogue_peers;
mod rosbag2;
mod same_rows;
mod sample_accounting;
mod signals;
mod soak;
mod threads;
mod top;
mod viewers;
mod vs_cyclictest;
mod wire_contract_live;
mod wrong_peers;
