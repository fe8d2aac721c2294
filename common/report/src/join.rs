//! Joins the plant-state and telemetry records by sequence number: a
//! plant-state row's telemetry is the sample with the same seq (of several,
//! the last); a row without one has NaN estimates.
//!
//! [`Joiner`] does it online, for logger-proc: either stream's sample for
//! period k may arrive first. A plant-state row waits for its telemetry until
//! the plant is `window` periods further on; then it is handed over without
//! (the controller missed that period, or the logger lost the sample).
//! Telemetry whose plant-state row never came is counted and dropped.
//! [`rows`] does it offline, for `bench pair`, over the two whole records.

use std::collections::BTreeMap;

use flexjoint_control::config::Config;
use flexjoint_control::model::FlexJointCoeffs;
use flexjoint_control::sim::Row;
use flexjoint_control::{transform, Vec4};
use flexjoint_wire::msg::{flags, PlantState, Telemetry};

/// The online join: rows come out in seq order, as soon as they are whole
/// or have waited `window` periods.
pub struct Joiner {
    window: u64,
    plant: BTreeMap<u64, PlantState>,
    telemetry: BTreeMap<u64, Telemetry>,
    newest: u64,
    /// Rows written so far have seq below this.
    next: u64,
    pub telemetry_unmatched: u64,
    pub rows_without_telemetry: u64,
}

impl Joiner {
    pub fn new(window: u64) -> Self {
        Self {
            window,
            plant: BTreeMap::new(),
            telemetry: BTreeMap::new(),
            newest: 0,
            next: 0,
            telemetry_unmatched: 0,
            rows_without_telemetry: 0,
        }
    }

    /// Grows the heap once to what a full window of waiting rows needs, so
    /// that a later stall of the controller reuses that memory instead of
    /// raising the process's resident size in the middle of a run.
    pub fn prefault(&mut self) {
        for seq in 0..self.window {
            self.plant.insert(seq, PlantState::default());
            self.telemetry.insert(seq, Telemetry::default());
        }
        self.plant.clear();
        self.telemetry.clear();
    }

    /// Whether a plant-state of `seq` begins a new plant episode (a plant
    /// restarted on the prefix counts from 0 again): it is no newer than
    /// rows already seen. Then [`Joiner::finish`] and [`Joiner::restart`]
    /// first, or its rows would be taken for old ones and dropped.
    pub fn new_episode(&self, seq: u64) -> bool {
        (self.next > 0 || !self.plant.is_empty()) && seq <= self.newest
    }

    /// Starts over at seq 0, for a new plant episode (after [`Joiner::finish`]).
    pub fn restart(&mut self) {
        self.next = 0;
        self.newest = 0;
    }

    pub fn plant(&mut self, p: PlantState) {
        if p.seq >= self.next {
            self.newest = self.newest.max(p.seq);
            self.plant.insert(p.seq, p);
        }
    }

    pub fn telemetry(&mut self, t: Telemetry) {
        if t.seq >= self.next {
            self.telemetry.insert(t.seq, t);
        } else {
            self.telemetry_unmatched += 1;
        }
    }

    /// Hands every row that is complete, or waited long enough, to `out`, in
    /// sequence order.
    pub fn drain(&mut self, out: &mut impl FnMut(&PlantState, Option<&Telemetry>)) {
        self.emit(false, out);
    }

    /// Hands over everything left (end of the run).
    pub fn finish(&mut self, out: &mut impl FnMut(&PlantState, Option<&Telemetry>)) {
        self.emit(true, out);
        self.telemetry_unmatched += self.telemetry.len() as u64;
        self.telemetry.clear();
    }

    fn emit(&mut self, all: bool, out: &mut impl FnMut(&PlantState, Option<&Telemetry>)) {
        while let Some((&seq, _)) = self.plant.first_key_value() {
            let tel = self.telemetry.get(&seq).copied();
            if tel.is_none() && !all && seq + self.window > self.newest {
                return;
            }
            let p = self.plant.remove(&seq).expect("first key");
            // Telemetry older than this row has no plant-state row any more.
            while let Some((&t, _)) = self.telemetry.first_key_value() {
                if t > seq {
                    break;
                }
                self.telemetry.remove(&t);
                if t < seq {
                    self.telemetry_unmatched += 1;
                }
            }
            if tel.is_none() {
                self.rows_without_telemetry += 1;
            }
            out(&p, tel.as_ref());
            self.next = seq + 1;
        }
    }
}

/// The plant's record joined with the controller's telemetry, one [`Row`]
/// per plant-state row in its order. Without telemetry the estimates are
/// NaN and the reference is the configured one at that time.
pub fn rows(cfg: &Config, plant: &[PlantState], telemetry: &[Telemetry]) -> Vec<Row> {
    let true_c = cfg.plant.coeffs();
    let mut by_seq: BTreeMap<u64, &Telemetry> = BTreeMap::new();
    for t in telemetry {
        by_seq.insert(t.seq, t);
    }
    plant
        .iter()
        .map(|p| row(cfg, &true_c, p, by_seq.get(&p.seq).copied()))
        .collect()
}

fn row(cfg: &Config, true_c: &FlexJointCoeffs, p: &PlantState, tel: Option<&Telemetry>) -> Row {
    let nan4 = [f64::NAN; 4];
    let z_hat = tel.map_or(nan4, |t| t.z_hat);
    let z = transform::to_z(true_c, Vec4::from(p.x));
    Row {
        t: p.sim_time,
        y: p.x[2],
        yr: tel.map_or_else(|| cfg.reference.sample(p.sim_time).r, |t| t.yr),
        u: p.u,
        q: p.x,
        z_hat,
        theta: tel.map_or(nan4, |t| t.theta),
        eta: tel.map_or(f64::NAN, |t| t.eta),
        s: tel.map_or(f64::NAN, |t| t.s),
        z_err: std::array::from_fn(|i| z[i] - z_hat[i]),
        saturated: p.flags & flags::SATURATED != 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(seq: u64) -> PlantState {
        PlantState {
            seq,
            u: seq as f64,
            ..Default::default()
        }
    }
    fn t(seq: u64) -> Telemetry {
        Telemetry {
            seq,
            yr: seq as f64,
            ..Default::default()
        }
    }

    fn collect(j: &mut Joiner, finish: bool) -> Vec<(u64, Option<u64>)> {
        let mut v = Vec::new();
        let mut out = |p: &PlantState, t: Option<&Telemetry>| v.push((p.seq, t.map(|t| t.seq)));
        if finish {
            j.finish(&mut out);
        } else {
            j.drain(&mut out);
        }
        v
    }

    #[test]
    fn joins_in_order_whichever_stream_comes_first() {
        let mut j = Joiner::new(4);
        j.telemetry(t(0));
        j.plant(p(1));
        j.plant(p(0));
        assert_eq!(collect(&mut j, false), [(0, Some(0))]);
        j.telemetry(t(1));
        assert_eq!(collect(&mut j, false), [(1, Some(1))]);
    }

    #[test]
    fn a_row_waits_for_its_telemetry_only_for_the_window() {
        let mut j = Joiner::new(3);
        for k in 0..3 {
            j.plant(p(k));
        }
        j.telemetry(t(1));
        j.telemetry(t(2));
        assert!(
            collect(&mut j, false).is_empty(),
            "row 0 still within the window"
        );
        j.plant(p(3));
        assert_eq!(
            collect(&mut j, false),
            [(0, None), (1, Some(1)), (2, Some(2))]
        );
        assert_eq!(j.rows_without_telemetry, 1);
        assert_eq!(collect(&mut j, true), [(3, None)]);
    }

    #[test]
    fn a_new_plant_episode_is_joined_from_its_seq_0_not_dropped_as_old() {
        let mut j = Joiner::new(10);
        for k in 0..5 {
            j.plant(p(k));
            j.telemetry(t(k));
        }
        let first = collect(&mut j, false);
        assert_eq!(first.len(), 5);
        assert!(!j.new_episode(5));
        assert!(j.new_episode(0) && j.new_episode(2));
        j.finish(&mut |_, _| {});
        j.restart();
        for k in 0..3 {
            j.plant(p(k));
            j.telemetry(t(k));
        }
        assert_eq!(
            collect(&mut j, true),
            vec![(0, Some(0)), (1, Some(1)), (2, Some(2))]
        );
    }

    #[test]
    fn telemetry_without_its_plant_row_is_counted() {
        let mut j = Joiner::new(2);
        j.telemetry(t(0));
        j.plant(p(1));
        j.telemetry(t(1));
        assert_eq!(collect(&mut j, false), [(1, Some(1))]);
        assert_eq!(j.telemetry_unmatched, 1);
        j.telemetry(t(0)); // late, its row is gone
        j.telemetry(t(5));
        collect(&mut j, true);
        assert_eq!(j.telemetry_unmatched, 3);
    }

    #[test]
    fn rows_copy_the_telemetry_of_each_seq_and_nan_without() {
        let cfg = Config::default();
        let plant: Vec<PlantState> = (0..3u64)
            .map(|k| PlantState {
                seq: k,
                sim_time: k as f64 * 1e-3,
                x: [0.1, -0.2, 0.3 + k as f64, 0.4],
                u: 1.5,
                flags: if k == 2 { flags::SATURATED } else { 0 },
                ..Default::default()
            })
            .collect();
        // No telemetry for seq 1.
        let tel: Vec<Telemetry> = [0u64, 2]
            .iter()
            .map(|&k| Telemetry {
                seq: k,
                z_hat: [1.0 / 3.0, 2.0, -1e-17, k as f64],
                theta: [0.5, 0.25, 0.125, k as f64],
                eta: 7.0 + k as f64,
                s: -0.1,
                yr: 0.9 + k as f64,
                ..Default::default()
            })
            .collect();
        let rows = rows(&cfg, &plant, &tel);
        assert_eq!(rows.len(), 3);
        for (r, p) in rows.iter().zip(&plant) {
            assert_eq!((r.t, r.y, r.u, r.q), (p.sim_time, p.x[2], p.u, p.x));
            assert_eq!(r.saturated, p.seq == 2);
        }
        for (r, t) in [(&rows[0], &tel[0]), (&rows[2], &tel[1])] {
            assert_eq!(r.z_hat, t.z_hat);
            assert_eq!(r.theta, t.theta);
            assert_eq!((r.eta, r.s, r.yr), (t.eta, t.s, t.yr));
            assert!(r.z_err.iter().all(|e| e.is_finite()));
        }
        let missing = &rows[1];
        assert!(missing
            .z_hat
            .iter()
            .chain(&missing.theta)
            .all(|v| v.is_nan()));
        assert!(missing.eta.is_nan() && missing.s.is_nan());
        assert!(missing.z_err.iter().all(|e| e.is_nan()));
        assert_eq!(missing.yr, cfg.reference.sample(plant[1].sim_time).r);
    }
}
