//! `.fjs` spools (each loop process's `--record` stream): opened as the
//! plant's and as the controller's, every slot read.
#![no_main]
use flexjoint_fuzz::{scratch, MAX_ROWS};
use flexjoint_runtime::spool::{SpoolReader, SpoolRow};
use flexjoint_runtime::{ControllerCycle, PlantCycle};
use libfuzzer_sys::fuzz_target;

fn read_all<T: SpoolRow>(path: &std::path::Path) {
    let Ok(reader) = SpoolReader::<T>::open(path) else {
        return;
    };
    for slot in reader.take(MAX_ROWS) {
        if slot.is_err() {
            break;
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let path = scratch("spool.fjs", data);
    read_all::<PlantCycle>(&path);
    read_all::<ControllerCycle>(&path);
});
