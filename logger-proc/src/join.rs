//! Joins the plant-state and telemetry streams by sequence number, in order.
//!
//! Either stream's sample for period k may arrive first. A plant-state row
//! waits for its telemetry until the plant is `window` periods further on;
//! then it is written without (the controller missed that period, or the
//! logger lost the sample). Telemetry whose plant-state row never came is
//! counted and dropped.

use std::collections::BTreeMap;

use common::msg::{PlantState, Telemetry};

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
}
