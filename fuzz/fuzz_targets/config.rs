//! `--config` TOML (and `spec.toml`'s scenario): parsed, validated, and the
//! observer-controller built from what was accepted.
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
});
