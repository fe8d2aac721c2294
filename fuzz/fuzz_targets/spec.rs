//! `spec.toml` (`--spec`, and the spec a recording carries into `bench
//! replay`): parsed with its scenario validated, then every check both
//! processes make before they start.
#![no_main]
use common::spec::LoopSpec;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(spec) = LoopSpec::from_toml_str(text, "fuzz") else {
        return;
    };
    if spec.check().is_ok() {
        let _ = spec.cycles();
        let _ = spec.to_toml();
    }
});
