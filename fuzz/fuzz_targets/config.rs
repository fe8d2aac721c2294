//! `--config` TOML (and `spec.toml`'s scenario): parsed, validated, and the
//! observer-controller and the law it chooses built from what was accepted
//! (a baseline's design solves a Riccati equation and exponentiates its
//! model: neither may panic nor hang on what a table says).
#![no_main]
use flexjoint_control::config::Config;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(cfg) = Config::from_toml_str(text) else {
        return;
    };
    let _ = cfg.build_observer_controller();
    let _ = cfg.build_law();
});
