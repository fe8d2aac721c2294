//! A ROS 2 bag's storage file as `bench reindex` reads it (a live bag
//! whose writer was killed, or any `.mcap` a user points it at): read to
//! its last whole record, written again whole, metadata.yaml made.
#![no_main]
use flexjoint_fuzz::scratch_dir;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = scratch_dir("bag");
    std::fs::write(dir.join("bag_0.mcap"), data).expect("the scratch file is writable");
    let _ = flexjoint_export::rosbag2::reindex(&dir);
});
