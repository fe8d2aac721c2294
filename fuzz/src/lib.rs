//! What the fuzz targets share: the readers under test take paths, so each
//! input is written to a file of this process's own in memory (/dev/shm
//! where there is one) and read back from there.

use std::path::PathBuf;

/// Writes `bytes` to this process's scratch file `name` and returns its
/// path: one file per name and process, overwritten by each input.
pub fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let path = scratch_path(name);
    std::fs::write(&path, bytes).expect("the scratch file is writable");
    path
}

/// This process's scratch folder `name`, made empty: for the targets
/// whose reader takes a folder (a ROS 2 bag).
pub fn scratch_dir(name: &str) -> PathBuf {
    let path = scratch_path(name);
    let _ = std::fs::remove_dir_all(&path);
    std::fs::create_dir_all(&path).expect("the scratch folder can be made");
    path
}

fn scratch_path(name: &str) -> PathBuf {
    let dir = ["/dev/shm", "/tmp"]
        .iter()
        .map(PathBuf::from)
        .find(|d| d.is_dir())
        .unwrap_or_else(std::env::temp_dir);
    dir.join(format!("flexjoint-fuzz-{}-{name}", std::process::id()))
}

/// Splits one input in two at a length its first two bytes give, for the
/// targets that read two files (the merge's plant and controller spools).
pub fn split2(data: &[u8]) -> (&[u8], &[u8]) {
    if data.len() < 2 {
        return (data, &[]);
    }
    let at = (u16::from_le_bytes([data[0], data[1]]) as usize).min(data.len() - 2);
    data[2..].split_at(at)
}

/// Most rows a target reads of one input: the readers stream, so a file
/// that claims more rows than it has must end in an error, not a loop.
pub const MAX_ROWS: usize = 1 << 16;
