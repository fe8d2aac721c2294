//! The bag's messages as CDR: one struct per type of
//! [`super::interfaces`], field for field in the order of its `.msg`
//! (CDR has no names: the order is the format), serialised by
//! `cdr-encoding` after the 4-byte encapsulation header of little-endian
//! plain CDR, as ROS 2's middleware frames a message.

use byteorder::LittleEndian;
use serde::Serialize;

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// A Unix time in ns (up to 2038, as `int32 sec` is).
    pub fn of_unix_ns(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`: no frame (the loop's values are joint angles).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: &'static str,
}

impl Header {
    pub fn at(unix_ns: u64) -> Self {
        Self {
            stamp: Time::of_unix_ns(unix_ns),
            frame_id: "",
        }
    }
}

/// `sensor_msgs/msg/JointState`: arrays empty or one value per name.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JointState<'a> {
    pub header: Header,
    pub name: &'a [&'a str],
    pub position: &'a [f64],
    pub velocity: &'a [f64],
    pub effort: &'a [f64],
}

/// `std_msgs/msg/Float64`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Float64 {
    pub data: f64,
}

/// `flexjoint_msgs/msg/Cycle`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Cycle<'a> {
    pub header: Header,
    pub seq: u64,
    pub t_due_ns: u64,
    pub t_sample_ns: u64,
    pub t_recv_ns: u64,
    pub t_send_ns: u64,
    pub t_torque_ns: u64,
    pub wake_us: f64,
    pub sensor_us: f64,
    pub compute_us: f64,
    pub torque_us: f64,
    pub round_trip_us: f64,
    pub miss: bool,
    pub cause: &'a str,
    pub miss_run: u32,
    pub coasted: u32,
    pub safe: bool,
    pub rejected: bool,
    pub saturated: bool,
    pub steal: bool,
    pub warmup: bool,
}

/// `flexjoint_msgs/msg/Incident`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Incident<'a> {
    pub header: Header,
    pub seq: u64,
    pub kind: &'a str,
    pub cause: &'a str,
}

/// `flexjoint_msgs/msg/ObserverController`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ObserverController {
    pub header: Header,
    pub seq: u64,
    pub z_hat: [f64; 4],
    pub theta: [f64; 4],
    pub eta: f64,
    pub s: f64,
}

/// Plain CDR, little endian (`CDR_LE`), options 0.
const ENCAPSULATION: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// `msg` as a ROS 2 serialised message, into `buf` (cleared first: one
/// buffer serves every message).
pub fn encode<T: Serialize>(msg: &T, buf: &mut Vec<u8>) -> Result<(), cdr_encoding::Error> {
    buf.clear();
    buf.extend_from_slice(&ENCAPSULATION);
    // Alignment counts from after the encapsulation header: the
    // serializer counts from where it starts.
    cdr_encoding::to_writer::<_, LittleEndian, _>(&mut *buf, msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layout by hand from the CDR rules: each primitive aligned to
    /// its size from the payload's start, a string as its length with the
    /// NUL, its bytes and the NUL, a sequence as its count then its items.
    #[test]
    fn a_joint_state_is_laid_out_as_cdr_says() {
        let mut buf = Vec::new();
        let msg = JointState {
            header: Header {
                stamp: Time { sec: 7, nanosec: 9 },
                frame_id: "",
            },
            name: &["m"],
            position: &[1.5],
            velocity: &[],
            effort: &[],
        };
        encode(&msg, &mut buf).unwrap();
        let mut want = vec![0, 1, 0, 0];
        want.extend(7i32.to_le_bytes());
        want.extend(9u32.to_le_bytes());
        want.extend(1u32.to_le_bytes()); // frame_id: just the NUL
        want.push(0);
        want.extend([0, 0, 0]); // to 4
        want.extend(1u32.to_le_bytes()); // one name
        want.extend(2u32.to_le_bytes());
        want.extend(b"m\0");
        want.extend([0, 0]); // to 4
        want.extend(1u32.to_le_bytes()); // one position, at 32: aligned to 8
        want.extend(1.5f64.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        want.extend(0u32.to_le_bytes());
        assert_eq!(buf, want);
    }

    #[test]
    fn a_unix_time_splits_into_seconds_and_nanoseconds() {
        assert_eq!(
            Time::of_unix_ns(1_766_000_000_123_456_789),
            Time {
                sec: 1_766_000_000,
                nanosec: 123_456_789
            }
        );
    }
}
