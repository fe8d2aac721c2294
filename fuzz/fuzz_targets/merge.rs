//! The merge of a plant's and a controller's spool into a recording (what
//! `bench pair --record` does after the run), then the recording read back.
#![no_main]
use flexjoint_fuzz::{scratch, split2, MAX_ROWS};
use flexjoint_recording::{merge, Meta, Recording};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (plant, controller) = split2(data);
    let p = scratch("merge-plant.fjs", plant);
    let c = scratch("merge-controller.fjs", controller);
    let out = scratch("merge-out.fjr", &[]);
    let meta = Meta::new("fuzz", "flexjoint", 1000.0);
    // The launcher bounds a run's seqs by its schedule and its time.
    if merge(&p, &c, meta, &out, 1 << 16).is_err() {
        return;
    }
    let rec = Recording::open(&out).expect("a merged recording opens");
    for row in rec.rows().expect("its rows read").take(MAX_ROWS) {
        row.expect("a merged recording's rows read back");
    }
});
