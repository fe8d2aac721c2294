//! One cycle of a recording: the sensor sample of seq k, the plant's state
//! over period k, and the controller's answer to k, each marked present or
//! not, in 208 little-endian bytes.
//!
//! | offset | type | field | from |
//! |---|---|---|---|
//! | 0 | u64 | `seq` | |
//! | 8 | u32 | `parts` ([`parts`]) | |
//! | 12 | u32 | `sample_flags` | sensor sample |
//! | 16 | u32 | `state_flags` (miss cause in bits 8..11) | plant-state |
//! | 20 | u32 | `miss_run` | plant-state |
//! | 24 | u32 | `torque_flags` | torque |
//! | 28 | u32 | `coasted`: periods the controller coasted over before this answer | controller |
//! | 32 | u64 | `t_sample_ns` (CLOCK_MONOTONIC) | sensor sample |
//! | 40 | u32 | `wake_ns` = t_sample − t_k (the plant's own stream only) | plant |
//! | 44 | u32 | `recv_ns` = t_recv − t_sample | torque / telemetry |
//! | 48 | u32 | `compute_ns` = t_send − t_recv | torque / telemetry |
//! | 52 | u32 | `torque_ns` = t_torque − t_sample (in time; 0: none) | plant-state |
//! | 56 | u32 | `answer_ns` = when the plant had the answer − t_sample (late ones too) | plant |
//! | 60 | u32 | reserved | |
//! | 64 | f64 | `sim_time` | sensor sample |
//! | 72 | f64 | `y` | sensor sample |
//! | 80 | 4 × f64 | `x` = [q1, q1', q2, q2'] | plant-state |
//! | 112 | f64 | `u_applied` | plant-state |
//! | 120 | f64 | `u` as sent | torque (telemetry's if the torque was lost) |
//! | 128 | 4 × f64 | `z_hat` | telemetry |
//! | 160 | 4 × f64 | `theta` | telemetry |
//! | 192 | f64 | `eta` | telemetry |
//! | 200 | f64 | `s` | telemetry |
//!
//! Every value replay compares, and every input it feeds, is the f64 the
//! processes had, bit for bit. Time differences are u32 ns, saturating at
//! 4.29 s (`u32::MAX`).

use flexjoint_runtime::spool::{Le, LeRead};
use flexjoint_wire::msg::{PlantState, SensorSample, Telemetry, TorqueSample};

/// Bytes of one row.
pub const ROW_SIZE: usize = 208;

/// Bits of [`Row::parts`].
pub mod parts {
    /// `sample_flags`, `t_sample_ns`, `sim_time`, `y` hold the sensor sample.
    pub const SAMPLE: u32 = 1 << 0;
    /// `state_flags`, `miss_run`, `torque_ns`, `x`, `u_applied` hold the plant-state.
    pub const STATE: u32 = 1 << 1;
    /// The controller answered this sample (the live run saw it; replay sends it).
    pub const ANSWERED: u32 = 1 << 2;
    /// `u`, `torque_flags` are the torque sample's.
    pub const TORQUE: u32 = 1 << 3;
    /// `z_hat`, `theta`, `eta`, `s` are the telemetry's.
    pub const TELEMETRY: u32 = 1 << 4;
    /// The recorder lost part of this seq and does not know all the
    /// controller did with it: replay stops here.
    pub const LOST: u32 = 1 << 5;
    /// `wake_ns` holds the plant's wake-up.
    pub const PLANT_WAKE: u32 = 1 << 6;
    /// `answer_ns` holds when the plant had an answer (in time or late).
    pub const PLANT_SAW_ANSWER: u32 = 1 << 7;
    /// That answer came after the deadline.
    pub const PLANT_SAW_LATE: u32 = 1 << 8;
}

/// One decoded row; see the module's table.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Row {
    pub seq: u64,
    pub parts: u32,
    pub sample_flags: u32,
    pub state_flags: u32,
    pub miss_run: u32,
    pub torque_flags: u32,
    pub coasted: u32,
    pub t_sample_ns: u64,
    pub wake_ns: u32,
    pub recv_ns: u32,
    pub compute_ns: u32,
    pub torque_ns: u32,
    pub answer_ns: u32,
    pub sim_time: f64,
    pub y: f64,
    pub x: [f64; 4],
    pub u_applied: f64,
    pub u: f64,
    pub z_hat: [f64; 4],
    pub theta: [f64; 4],
    pub eta: f64,
    pub s: f64,
}

/// `later − earlier` in ns, as the row keeps it.
#[inline]
pub fn span_ns(earlier: u64, later: u64) -> u32 {
    later.saturating_sub(earlier).min(u32::MAX as u64) as u32
}

impl Row {
    /// Seq `seq` with nothing known yet.
    pub fn new(seq: u64) -> Self {
        Self {
            seq,
            ..Default::default()
        }
    }

    #[inline]
    pub fn has(&self, bits: u32) -> bool {
        self.parts & bits == bits
    }

    /// Replay cannot go past this row.
    #[inline]
    pub fn lost(&self) -> bool {
        self.has(parts::LOST)
    }

    /// The controller answered this seq live.
    #[inline]
    pub fn answered(&self) -> bool {
        self.has(parts::ANSWERED)
    }

    /// What replay needs of an answered row: the sample it was given and
    /// what it answered with.
    pub fn complete_answer(&self) -> bool {
        self.has(parts::ANSWERED | parts::SAMPLE | parts::TELEMETRY)
    }

    /// The sensor sample as the controller was given it.
    pub fn sample(&self) -> SensorSample {
        SensorSample {
            seq: self.seq,
            t_sample_ns: self.t_sample_ns,
            sim_time: self.sim_time,
            y: self.y,
            flags: self.sample_flags,
            reserved: 0,
        }
    }

    pub fn set_sample(&mut self, s: &SensorSample) {
        self.parts |= parts::SAMPLE;
        self.sample_flags = s.flags;
        self.t_sample_ns = s.t_sample_ns;
        self.sim_time = s.sim_time;
        self.y = s.y;
    }

    pub fn set_state(&mut self, p: &PlantState) {
        self.parts |= parts::STATE;
        self.state_flags = p.flags;
        self.miss_run = p.miss_run;
        self.torque_ns = if p.t_torque_ns == 0 {
            0
        } else {
            span_ns(p.t_sample_ns, p.t_torque_ns)
        };
        self.x = p.x;
        self.u_applied = p.u;
    }

    /// The controller's torque sample for this seq (it answered).
    pub fn set_torque(&mut self, t: &TorqueSample) {
        self.parts |= parts::ANSWERED | parts::TORQUE;
        self.torque_flags = t.flags;
        self.u = t.u;
        self.recv_ns = span_ns(t.t_sample_ns, t.t_recv_ns);
        self.compute_ns = span_ns(t.t_recv_ns, t.t_send_ns);
    }

    /// The controller's telemetry for this seq (it answered); its `u` stands
    /// in for a torque sample the recorder lost.
    pub fn set_telemetry(&mut self, t: &Telemetry) {
        if !self.has(parts::TORQUE) {
            self.u = t.u;
            self.compute_ns = span_ns(t.t_recv_ns, t.t_send_ns);
        }
        self.parts |= parts::ANSWERED | parts::TELEMETRY;
        self.z_hat = t.z_hat;
        self.theta = t.theta;
        self.eta = t.eta;
        self.s = t.s;
    }

    /// The plant's own view of its cycle: when it was due, when the answer came.
    pub fn set_plant_timing(&mut self, t_scheduled_ns: u64, answer_seen_ns: Option<(u64, bool)>) {
        self.parts |= parts::PLANT_WAKE;
        self.wake_ns = span_ns(t_scheduled_ns, self.t_sample_ns);
        if let Some((t, late)) = answer_seen_ns {
            self.parts |= parts::PLANT_SAW_ANSWER;
            if late {
                self.parts |= parts::PLANT_SAW_LATE;
            }
            self.answer_ns = span_ns(self.t_sample_ns, t);
        }
    }

    pub fn encode(&self) -> [u8; ROW_SIZE] {
        let mut b = [0u8; ROW_SIZE];
        let mut w = Le::new(&mut b);
        w.u64s(&[self.seq]);
        w.u32s(&[
            self.parts,
            self.sample_flags,
            self.state_flags,
            self.miss_run,
            self.torque_flags,
            self.coasted,
        ]);
        w.u64s(&[self.t_sample_ns]);
        w.u32s(&[
            self.wake_ns,
            self.recv_ns,
            self.compute_ns,
            self.torque_ns,
            self.answer_ns,
            0,
        ]);
        w.f64s(&[self.sim_time, self.y]);
        w.f64s(&self.x);
        w.f64s(&[self.u_applied, self.u]);
        w.f64s(&self.z_hat);
        w.f64s(&self.theta);
        w.f64s(&[self.eta, self.s]);
        debug_assert_eq!(w.written(), ROW_SIZE);
        b
    }

    pub fn decode(b: &[u8; ROW_SIZE]) -> Self {
        let mut r = LeRead::new(b);
        let seq = r.u64();
        let [parts, sample_flags, state_flags, miss_run, torque_flags, coasted] = r.u32s();
        let t_sample_ns = r.u64();
        let [wake_ns, recv_ns, compute_ns, torque_ns, answer_ns, _] = r.u32s();
        let [sim_time, y] = r.f64s();
        let x = r.f64s();
        let [u_applied, u] = r.f64s();
        let z_hat = r.f64s();
        let theta = r.f64s();
        let [eta, s] = r.f64s();
        Self {
            seq,
            parts,
            sample_flags,
            state_flags,
            miss_run,
            torque_flags,
            coasted,
            t_sample_ns,
            wake_ns,
            recv_ns,
            compute_ns,
            torque_ns,
            answer_ns,
            sim_time,
            y,
            x,
            u_applied,
            u,
            z_hat,
            theta,
            eta,
            s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row with a different, awkward value in every field.
    pub fn odd_row(seq: u64) -> Row {
        Row {
            seq,
            parts: 0x1ff,
            sample_flags: 2,
            state_flags: 0x504,
            miss_run: 7,
            torque_flags: 9,
            coasted: 3,
            t_sample_ns: u64::MAX - seq,
            wake_ns: 11,
            recv_ns: 12,
            compute_ns: 13,
            torque_ns: 14,
            answer_ns: u32::MAX,
            sim_time: seq as f64 * 1e-3,
            y: f64::from_bits(0x7ff8_0000_0000_0001), // a NaN with a payload
            x: [-0.0, f64::MIN_POSITIVE, 1.0 / 3.0, f64::MAX],
            u_applied: -50.0,
            u: f64::INFINITY,
            z_hat: [1e-300, -1e300, 0.1, 0.2],
            theta: [1.0, 150.0, 7500.0, 125000.0],
            eta: 5e-324,
            s: -2.0,
        }
    }

    #[test]
    fn a_row_decodes_to_the_same_bits() {
        let r = odd_row(42);
        let back = Row::decode(&r.encode());
        // NaN != NaN: compare the bytes.
        assert_eq!(back.encode(), r.encode());
        assert_eq!(back.y.to_bits(), r.y.to_bits());
        assert_eq!(
            (back.seq, back.parts, back.answer_ns),
            (42, 0x1ff, u32::MAX)
        );
        assert_eq!(back.x[0].to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn the_layout_is_the_documented_one() {
        let b = odd_row(1).encode();
        let f64_at = |o: usize| f64::from_le_bytes(b[o..o + 8].try_into().unwrap());
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        assert_eq!(u32_at(8), 0x1ff);
        assert_eq!(u32_at(28), 3);
        assert_eq!(u32_at(56), u32::MAX);
        assert_eq!(f64_at(64), 1e-3);
        assert_eq!(f64_at(104), f64::MAX);
        assert_eq!(f64_at(120), f64::INFINITY);
        assert_eq!(f64_at(152), 0.2);
        assert_eq!(f64_at(184), 125000.0);
        assert_eq!(f64_at(200), -2.0);
    }

    #[test]
    fn a_lost_torque_takes_the_telemetrys_u_and_spans_saturate() {
        let mut r = Row::new(5);
        r.set_telemetry(&Telemetry {
            seq: 5,
            t_recv_ns: 100,
            t_send_ns: 100 + 5_000_000_000,
            u: 1.5,
            eta: 0.25,
            ..Default::default()
        });
        assert!(r.answered() && !r.has(parts::TORQUE));
        assert_eq!((r.u, r.eta, r.compute_ns), (1.5, 0.25, u32::MAX));
        r.set_torque(&TorqueSample {
            seq: 5,
            u: 2.5,
            ..Default::default()
        });
        r.set_telemetry(&Telemetry {
            seq: 5,
            u: 1.5,
            ..Default::default()
        });
        assert_eq!(r.u, 2.5, "the torque sample's u is the one sent");
    }
}
