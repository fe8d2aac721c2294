//! A bag's `metadata.yaml`, in version 8 of rosbag2's format: the newest
//! both Humble and Jazzy read. Humble's reader has no version check and
//! skips the keys it does not know, but takes `offered_qos_profiles` as a
//! string of integer policies; version 9 (what Jazzy writes) makes it a
//! YAML list of names, which Humble refuses ("Exception on parsing info
//! file"). Jazzy reads 8 and needs its `custom_data` (from 6),
//! `type_description_hash` (from 7) and `ros_distro` (from 8). Read off
//! rosbag2's `metadata_io.cpp` (humble) and `yaml.hpp` (jazzy); the keys
//! are in the order rosbag2 writes them.

use std::collections::BTreeMap;

/// The version written.
pub const VERSION: u32 = 8;

/// What metadata.yaml says of a bag.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct BagMetadata {
    pub topics: Vec<TopicInfo>,
    pub files: Vec<FileInfo>,
    /// Kept as rosbag2 keeps a recorder's `--custom-data`.
    pub custom_data: BTreeMap<String, String>,
}

/// A topic and how many messages the bag holds of it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TopicInfo {
    pub name: String,
    pub ty: String,
    pub offered_qos_profiles: String,
    pub type_description_hash: String,
    pub message_count: u64,
}

/// One storage file: its name in the bag's folder, its first message's
/// log time and the span to its last (ns), and its message count.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct FileInfo {
    pub path: String,
    pub starting_ns: u64,
    pub duration_ns: u64,
    pub message_count: u64,
}

impl BagMetadata {
    /// The bag's first log time and span over its files.
    fn span(&self) -> (u64, u64) {
        let start = self.files.iter().map(|f| f.starting_ns).min().unwrap_or(0);
        let end = self
            .files
            .iter()
            .map(|f| f.starting_ns + f.duration_ns)
            .max()
            .unwrap_or(0);
        (start, end.saturating_sub(start))
    }

    /// The whole file: `rosbag2_bagfile_information:` and the fields under it.
    pub fn to_yaml(&self) -> String {
        let mut out = String::from("rosbag2_bagfile_information:\n");
        self.fields(&mut out, "  ");
        out
    }

    /// The fields alone, as rosbag2 keeps them in the MCAP file's
    /// `rosbag2` metadata record (`serialized_metadata`), for a reader
    /// without metadata.yaml.
    pub fn serialized(&self) -> String {
        let mut out = String::new();
        self.fields(&mut out, "");
        out
    }

    fn fields(&self, out: &mut String, at: &str) {
        use std::fmt::Write;
        let (start, duration) = self.span();
        let count: u64 = self.files.iter().map(|f| f.message_count).sum();
        let _ = writeln!(out, "{at}version: {VERSION}");
        let _ = writeln!(out, "{at}storage_identifier: mcap");
        let _ = writeln!(out, "{at}duration:\n{at}  nanoseconds: {duration}");
        let _ = writeln!(
            out,
            "{at}starting_time:\n{at}  nanoseconds_since_epoch: {start}"
        );
        let _ = writeln!(out, "{at}message_count: {count}");
        let _ = writeln!(out, "{at}topics_with_message_count:");
        for t in &self.topics {
            let _ = writeln!(out, "{at}  - topic_metadata:");
            let _ = writeln!(out, "{at}      name: {}", quoted(&t.name));
            let _ = writeln!(out, "{at}      type: {}", quoted(&t.ty));
            let _ = writeln!(out, "{at}      serialization_format: cdr");
            let _ = writeln!(
                out,
                "{at}      offered_qos_profiles: {}",
                quoted(&t.offered_qos_profiles)
            );
            let _ = writeln!(
                out,
                "{at}      type_description_hash: {}",
                quoted(&t.type_description_hash)
            );
            let _ = writeln!(out, "{at}    message_count: {}", t.message_count);
        }
        let _ = writeln!(out, "{at}compression_format: \"\"");
        let _ = writeln!(out, "{at}compression_mode: \"\"");
        let _ = writeln!(out, "{at}relative_file_paths:");
        for f in &self.files {
            let _ = writeln!(out, "{at}  - {}", quoted(&f.path));
        }
        let _ = writeln!(out, "{at}files:");
        for f in &self.files {
            let _ = writeln!(out, "{at}  - path: {}", quoted(&f.path));
            let _ = writeln!(
                out,
                "{at}    starting_time:\n{at}      nanoseconds_since_epoch: {}",
                f.starting_ns
            );
            let _ = writeln!(
                out,
                "{at}    duration:\n{at}      nanoseconds: {}",
                f.duration_ns
            );
            let _ = writeln!(out, "{at}    message_count: {}", f.message_count);
        }
        if self.custom_data.is_empty() {
            let _ = writeln!(out, "{at}custom_data: ~");
        } else {
            let _ = writeln!(out, "{at}custom_data:");
            for (k, v) in &self.custom_data {
                let _ = writeln!(out, "{at}  {}: {}", quoted(k), quoted(v));
            }
        }
        // No ROS distribution recorded this bag.
        let _ = writeln!(out, "{at}ros_distro: \"\"");
    }
}

/// A YAML double-quoted scalar: JSON's string escapes are YAML's.
fn quoted(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_span_runs_from_the_first_files_start_to_the_last_ones_end_and_strings_are_quoted() {
        let m = BagMetadata {
            topics: vec![TopicInfo {
                name: "/a".into(),
                ty: "std_msgs/msg/Float64".into(),
                offered_qos_profiles: "- history: 1\n  depth: 10".into(),
                type_description_hash: String::new(),
                message_count: 3,
            }],
            files: vec![
                FileInfo {
                    path: "b_0.mcap".into(),
                    starting_ns: 100,
                    duration_ns: 50,
                    message_count: 2,
                },
                FileInfo {
                    path: "b_1.mcap".into(),
                    starting_ns: 160,
                    duration_ns: 10,
                    message_count: 1,
                },
            ],
            custom_data: BTreeMap::from([("k".into(), "a \"b\"".into())]),
        };
        let y = m.to_yaml();
        for line in [
            "  duration:\n    nanoseconds: 70\n",
            "  starting_time:\n    nanoseconds_since_epoch: 100\n",
            "  message_count: 3\n",
            "      offered_qos_profiles: \"- history: 1\\n  depth: 10\"\n",
            "  custom_data:\n    \"k\": \"a \\\"b\\\"\"\n",
        ] {
            assert!(y.contains(line), "{line:?} not in\n{y}");
        }
        assert!(m.serialized().starts_with("version: 8\n"));
    }
}
