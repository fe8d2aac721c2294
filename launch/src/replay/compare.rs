//! What is compared, bit for bit, and what a replay found.

use common::config::Config;
use flexjoint_recording::{parts, Row};
use serde::Serialize;

/// The replayed controller's answer to one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Answer {
    /// The torque sample's u.
    pub u: f64,
    /// The telemetry's (the law's) u.
    pub u_law: f64,
    pub z_hat: [f64; 4],
    pub theta: [f64; 4],
    pub eta: f64,
    pub s: f64,
    /// Periods coasted over before this sample.
    pub coasted: u64,
}

/// The compared signals, in the order they are checked and tabled.
pub const SIGNALS: [&str; 12] = [
    "u", "z_hat1", "z_hat2", "z_hat3", "z_hat4", "theta1", "theta2", "theta3", "theta4", "eta",
    "s", "coasted",
];

/// (recorded, replayed) of every signal, in [`SIGNALS`] order.
pub fn pairs(row: &Row, a: &Answer) -> [(f64, f64); 12] {
    // A recording whose torque sample was lost has the law's u in its place.
    let u = if row.has(parts::TORQUE) { a.u } else { a.u_law };
    let z = |i: usize| (row.z_hat[i], a.z_hat[i]);
    let t = |i: usize| (row.theta[i], a.theta[i]);
    [
        (row.u, u),
        z(0),
        z(1),
        z(2),
        z(3),
        t(0),
        t(1),
        t(2),
        t(3),
        (row.eta, a.eta),
        (row.s, a.s),
        (f64::from(row.coasted), a.coasted as f64),
    ]
}

/// The first value that differs.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Divergence {
    pub seq: u64,
    pub signal: std::borrow::Cow<'static, str>,
    pub recorded: f64,
    pub replayed: f64,
}

/// The first signal of this cycle whose bits differ.
pub fn first_difference(row: &Row, a: &Answer) -> Option<Divergence> {
    SIGNALS
        .iter()
        .zip(pairs(row, a))
        .find(|(_, (r, p))| r.to_bits() != p.to_bits())
        .map(|(name, (recorded, replayed))| Divergence {
            seq: row.seq,
            signal: std::borrow::Cow::Borrowed(name),
            recorded,
            replayed,
        })
}

/// One signal's differences over the replay.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct SignalStats {
    pub max_abs: f64,
    pub at_seq: Option<u64>,
    #[serde(skip)]
    sum_sq: f64,
    pub rms: f64,
    /// Cycles whose bits differ.
    pub differing: u64,
}

/// The recorded and the replayed values kept for the plot.
#[derive(Clone, Copy, Debug)]
pub struct Point {
    pub t: f64,
    pub recorded: [f64; 5],
    pub replayed: [f64; 5],
}

/// Every signal over a whole replay, and a thinned series of u and ẑ.
#[derive(Debug)]
pub struct Stats {
    pub signals: [SignalStats; 12],
    pub points: Vec<Point>,
    /// Keep one cycle in this many for the plot.
    every: u64,
}

impl Stats {
    /// For about `cycles` compared cycles: keeps some 4000 points.
    pub fn new(cycles: u64) -> Self {
        Self {
            signals: [SignalStats::default(); 12],
            points: Vec::new(),
            every: cycles.div_ceil(4000).max(1),
        }
    }

    pub fn add(&mut self, n: u64, row: &Row, a: &Answer) {
        let pairs = pairs(row, a);
        for (st, (r, p)) in self.signals.iter_mut().zip(pairs) {
            if r.to_bits() == p.to_bits() {
                continue;
            }
            st.differing += 1;
            let d = (p - r).abs();
            // NaN against a number counts as an infinite difference.
            let d = if d.is_nan() { f64::INFINITY } else { d };
            st.sum_sq += d * d;
            if d > st.max_abs || st.at_seq.is_none() {
                st.max_abs = d;
                st.at_seq = Some(row.seq);
            }
        }
        if n.is_multiple_of(self.every) {
            let five = |p: &[(f64, f64); 12], pick: fn(&(f64, f64)) -> f64| {
                std::array::from_fn(|i| pick(&p[i]))
            };
            self.points.push(Point {
                t: row.sim_time,
                recorded: five(&pairs, |p| p.0),
                replayed: five(&pairs, |p| p.1),
            });
        }
    }

    /// RMS over `compared` cycles.
    pub fn close(&mut self, compared: u64) {
        for st in &mut self.signals {
            st.rms = (st.sum_sq / compared.max(1) as f64).sqrt();
        }
    }
}

/// What a replay found.
#[derive(Debug)]
pub struct Outcome {
    /// Cycles fed to the controller and compared.
    pub compared: u64,
    /// Cycles the live controller never saw, skipped as live (it coasted).
    pub skipped: u64,
    pub first: Option<Divergence>,
    /// The first seq the recording lost, where the replay stopped.
    pub stopped_at: Option<u64>,
    /// With a whole replay.
    pub stats: Option<Stats>,
    pub seconds: f64,
}

impl Outcome {
    pub fn cycles_per_s(&self) -> f64 {
        self.compared as f64 / self.seconds.max(1e-9)
    }

    /// One line: identical, or the first divergence.
    pub fn verdict(&self) -> String {
        let speed = format!("{:.0} cycles/s", self.cycles_per_s());
        let stop = self.stopped_at.map_or(String::new(), |seq| {
            format!("; stopped at seq {seq}, which the recording lost: the rest cannot be replayed")
        });
        match &self.first {
            None => format!(
                "identical, {} cycles ({} skipped as live: the live controller never saw them){stop} [{speed}]",
                self.compared, self.skipped
            ),
            Some(d) => format!(
                "diverged at seq {}, {}: recorded {:?} ({:#018x}), replayed {:?} ({:#018x}){stop} [{speed}]",
                d.seq,
                d.signal,
                d.recorded,
                d.recorded.to_bits(),
                d.replayed,
                d.replayed.to_bits()
            ),
        }
    }
}

/// `key: recorded → replayed` for every value of the scenario that differs.
pub fn changes(recorded: &Config, replayed: &Config) -> Vec<String> {
    let flat = |c: &Config| {
        let mut out = Vec::new();
        let value = toml::Value::try_from(c).expect("a Config is TOML");
        flatten("", &value, &mut out);
        out
    };
    let (a, b) = (flat(recorded), flat(replayed));
    let mut v = Vec::new();
    for (key, new) in &b {
        let old = a.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
        if old != Some(new.as_str()) {
            v.push(format!("{key}: {} → {new}", old.unwrap_or("(none)")));
        }
    }
    for (key, old) in &a {
        if !b.iter().any(|(k, _)| k == key) {
            v.push(format!("{key}: {old} → (none)"));
        }
    }
    v
}

fn flatten(prefix: &str, v: &toml::Value, out: &mut Vec<(String, String)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_gain_is_named_with_both_values() {
        let a = Config::default();
        let mut b = a.clone();
        b.controller.phi = 20.0;
        assert_eq!(changes(&a, &b), ["controller.phi: 10.0 → 20.0"]);
        assert!(changes(&a, &a).is_empty());
    }

    #[test]
    fn the_first_differing_bits_are_named_nan_included() {
        let mut row = Row::new(7);
        row.parts = parts::TORQUE;
        row.u = 1.0;
        row.eta = f64::NAN;
        let mut a = Answer {
            u: 1.0,
            eta: f64::NAN,
            ..Default::default()
        };
        assert_eq!(first_difference(&row, &a), None);
        a.z_hat[2] = -0.0;
        let d = first_difference(&row, &a).unwrap();
        assert_eq!((d.seq, d.signal.as_ref()), (7, "z_hat3"));
        let mut st = Stats::new(1);
        st.add(0, &row, &a);
        st.close(1);
        assert_eq!(st.signals[3].differing, 1);
        assert_eq!(st.signals[3].max_abs, 0.0, "-0 and 0 differ in bits only");
    }
}
