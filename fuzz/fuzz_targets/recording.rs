//! `.fjr` recordings (`bench replay`, `bench export`): open, then every row.
#![no_main]
use flexjoint_fuzz::{scratch, MAX_ROWS};
use flexjoint_recording::Recording;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = scratch("recording.fjr", data);
    let Ok(rec) = Recording::open(&path) else {
        return;
    };
    let Ok(rows) = rec.rows() else { return };
    for row in rows.take(MAX_ROWS) {
        if row.is_err() {
            break;
        }
    }
});
