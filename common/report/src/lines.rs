//! The one-line accounts of what the guards and the watchdog did, as the
//! loop processes print them at the end of a run and `bench pair` prints
//! them in its table: one wording for one count.

use flexjoint_control::guard::{SensorRejections, TorqueRejections};
use flexjoint_control::watchdog::WatchdogReport;
use flexjoint_wire::wait::Foreign;

/// The watchdog's safe state: entries, cycles in it, exits.
pub fn safe_state(w: &WatchdogReport, safe_torque: &str) -> String {
    if w.safe_entries == 0 {
        return format!(
            "safe state ({safe_torque} torque, after {} misses in a row): never entered",
            w.safe_after
        );
    }
    format!(
        "safe state ({safe_torque} torque) entered {} times after {} misses in a row (first at seq {}), {} cycles in it, left {} times after {} valid answers",
        w.safe_entries,
        w.safe_after,
        w.first_safe_seq.map_or("-".into(), |s| s.to_string()),
        w.safe_cycles,
        w.safe_exits,
        w.resume_after
    )
}

/// The plant's torque guard, by kind.
pub fn torque_rejections(r: &TorqueRejections) -> String {
    format!(
        "torque answers refused: {} NaN, {} infinite; discarded: {} late, {} foreign-seq; saturated to u_max: {}",
        r.nan, r.infinite, r.late, r.foreign_seq, r.saturated
    )
}

/// The controller's sensor guard, by kind.
pub fn sensor_rejections(r: &SensorRejections) -> String {
    format!(
        "sensor samples: {} non-finite angles held over, {} non-finite times replaced by seq·T, {} stale not answered",
        r.non_finite_y, r.non_finite_time, r.stale
    )
}

/// What a receiver set aside as not its peer's (`what`: "sensor samples"),
/// or `None` when it set nothing aside.
pub fn foreign(what: &str, f: &Foreign) -> Option<String> {
    (f.samples + f.drains_cut > 0).then(|| {
        format!(
            "{} {what} set aside from {} publisher(s) not of the peer's process, {} polls cut short by a flood",
            f.samples, f.publishers, f.drains_cut
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_count_is_named_in_its_line() {
        let w = WatchdogReport {
            safe_after: 5,
            resume_after: 3,
            safe_entries: 2,
            safe_exits: 1,
            safe_cycles: 40,
            first_safe_seq: Some(120),
        };
        let l = safe_state(&w, "damping");
        for part in [
            "damping torque",
            "entered 2 times",
            "after 5 misses",
            "seq 120",
            "40 cycles",
            "left 1 times",
            "3 valid",
        ] {
            assert!(l.contains(part), "{part}: {l}");
        }
        assert!(safe_state(&WatchdogReport::default(), "zero").contains("never entered"));
        let t = TorqueRejections {
            nan: 1,
            infinite: 2,
            late: 3,
            foreign_seq: 4,
            saturated: 5,
        };
        assert_eq!(
            torque_rejections(&t),
            "torque answers refused: 1 NaN, 2 infinite; discarded: 3 late, 4 foreign-seq; saturated to u_max: 5"
        );
        let s = SensorRejections {
            non_finite_y: 7,
            non_finite_time: 8,
            stale: 9,
        };
        let l = sensor_rejections(&s);
        assert!(
            l.contains("7 non-finite angles")
                && l.contains("8 non-finite times")
                && l.contains("9 stale"),
            "{l}"
        );
    }

    #[test]
    fn a_receiver_that_set_nothing_aside_says_nothing_and_one_that_did_names_each_count() {
        assert_eq!(foreign("torques", &Foreign::default()), None);
        let f = Foreign {
            samples: 17,
            publishers: 2,
            drains_cut: 3,
        };
        let l = foreign("torques", &f).unwrap();
        for part in ["17 torques", "2 publisher(s)", "3 polls cut"] {
            assert!(l.contains(part), "{part} not in {l}");
        }
    }
}
