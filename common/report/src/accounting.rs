//! Where every sensor sample of a run went, each count taken on its own by
//! the process that handled the sample: what the plant published, what
//! the controller received and did with each, what the logger received
//! and which of its gaps its buffer explains.
//!
//! Why three counts: the controller's seq gaps alone ("periods never seen")
//! make `answered + gaps = END's seq` hold by construction, so a sample
//! lost anywhere would read as overwritten. Here a sample the controller
//! took and dropped leaves `received` above its fates, and one the plant
//! counted but never sent is missing from the logger where its buffer had
//! room: both are unaccounted, not overwritten.
//!
//! ```
//! use flexjoint_report::accounting::SensorBooks;
//! use flexjoint_report::{ControllerReport, PlantReport};
//!
//! let plant = PlantReport { cycles: 10, sensor_published: 10, ..Default::default() };
//! // Ten samples and the END received, nine answered: one is nowhere. It
//! // is missing from the controller's fates, and its seqs skip a sample
//! // that did reach it.
//! let controller = ControllerReport {
//!     received: 11, end_samples: 1, answered: 9, gaps: 1, ..Default::default()
//! };
//! let books = SensorBooks::of(&plant, &controller, None);
//! assert_eq!(books.unaccounted, 2);
//! assert!(books.findings[0].contains("neither answered"), "{:?}", books.findings);
//! ```

use serde::{Deserialize, Serialize};

use crate::{ControllerReport, EndReason, LoggerReport, PlantReport};

/// The sensor stream as a logger that watched the whole run received it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoggerSensor {
    pub received: u64,
    /// Gaps in drains that came back full: overwritten in its buffer.
    pub lost_to_full_buffer: u64,
    /// Gaps in drains with room: never published.
    pub never_published: u64,
}

/// Every sensor sample of one run of plant and controller.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensorBooks {
    /// The plant's count of samples sent (END excluded).
    pub published: u64,
    /// The controller's count of samples received (END excluded), and
    /// what became of them.
    pub received: u64,
    pub answered: u64,
    /// Refused as stale, or the one at another rate.
    pub refused: u64,
    /// Published and never received: overwritten (latest wins) before the
    /// controller looked. `published − received`, of two counts.
    pub overwritten: i64,
    /// The periods the controller's seqs skip: must equal `overwritten`.
    pub controller_gaps: u64,
    /// The logger's own count, when one ran from the first cycle to END.
    #[serde(deserialize_with = "crate::document::required")]
    pub logger: Option<LoggerSensor>,
    /// Samples that no count explains (0: every one accounted).
    pub unaccounted: u64,
    /// What does not add up, in words.
    pub findings: Vec<String>,
}

impl SensorBooks {
    /// The books of a run whose controller served it to END (a controller
    /// that ended otherwise left samples no count of its covers); `logger`
    /// is used only if it received the sensor stream from seq 0 to the last.
    pub fn of(
        plant: &PlantReport,
        controller: &ControllerReport,
        logger: Option<&LoggerReport>,
    ) -> Self {
        let received = controller.received.saturating_sub(controller.end_samples);
        let mismatch = u64::from(controller.end_reason == EndReason::RateMismatch);
        let mut b = Self {
            published: plant.sensor_published,
            received,
            answered: controller.answered,
            refused: controller.sensor_rejections.stale + mismatch,
            overwritten: plant.sensor_published as i64 - received as i64,
            controller_gaps: controller.gaps,
            ..Self::default()
        };
        let dropped = controller.unaccounted_samples();
        if dropped != 0 {
            b.unaccounted += dropped.unsigned_abs();
            b.findings.push(format!(
                "{dropped} sensor samples the controller received were neither answered, refused nor an END"
            ));
        }
        let off = b.overwritten - controller.gaps as i64;
        if off != 0 {
            b.unaccounted += off.unsigned_abs();
            b.findings.push(format!(
                "the plant published {} samples and the controller received {received}: {} never reached it, but its seqs skip {}",
                b.published, b.overwritten, controller.gaps
            ));
        }
        let last = plant.cycles.checked_sub(1);
        if let Some(s) = logger
            .map(|l| l.sensor)
            .filter(|s| s.first_seq == Some(0) && s.last_seq == last)
        {
            let l = LoggerSensor {
                received: s.received,
                lost_to_full_buffer: s.missed_while_full,
                never_published: s.never_published(),
            };
            let unsent = plant.cycles - plant.sensor_published;
            let off = l.never_published as i64 - unsent as i64;
            if off != 0 {
                b.unaccounted += off.unsigned_abs();
                b.findings.push(format!(
                    "the logger found {} samples never published where its buffer had room, the plant says it did not send {unsent}",
                    l.never_published
                ));
            }
            b.logger = Some(l);
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::StreamCount;

    fn logger(cycles: u64, drop: Option<u64>) -> LoggerReport {
        let mut sensor = StreamCount::default();
        for seq in (0..cycles).filter(|&s| Some(s) != drop) {
            sensor.saw(seq);
            sensor.drained(1, 64);
        }
        LoggerReport {
            schema_version: 2,
            prefix: String::new(),
            csv: String::new(),
            sensor,
            torque: StreamCount::default(),
            plant_state: StreamCount::default(),
            telemetry: StreamCount::default(),
            rows_written: cycles,
            rows_without_telemetry: 0,
            telemetry_unmatched: 0,
            end_reason: crate::LoggerEnd::End,
            write_error: None,
        }
    }

    fn run(cycles: u64, overwritten: u64) -> (PlantReport, ControllerReport) {
        let plant = PlantReport {
            cycles,
            sensor_published: cycles,
            ..Default::default()
        };
        let controller = ControllerReport {
            received: cycles - overwritten + 1,
            end_samples: 1,
            answered: cycles - overwritten,
            gaps: overwritten,
            ..Default::default()
        };
        (plant, controller)
    }

    #[test]
    fn overwritten_samples_seen_by_all_three_counts_balance() {
        let (p, c) = run(100, 3);
        let b = SensorBooks::of(&p, &c, Some(&logger(100, None)));
        assert_eq!((b.unaccounted, b.overwritten), (0, 3), "{:?}", b.findings);
        assert_eq!(b.logger.unwrap().never_published, 0);
    }

    #[test]
    fn a_sample_counted_as_published_but_never_sent_is_unaccounted() {
        // The controller's seqs skip it as if overwritten; the logger,
        // whose buffer had room, never got it.
        let (p, c) = run(100, 1);
        let b = SensorBooks::of(&p, &c, Some(&logger(100, Some(40))));
        assert_eq!(b.unaccounted, 1, "{:?}", b.findings);
        assert!(
            b.findings[0].contains("never published"),
            "{:?}",
            b.findings
        );
        // Without the logger the controller's counts cannot tell.
        assert_eq!(SensorBooks::of(&p, &c, None).unaccounted, 0);
    }

    #[test]
    fn a_sample_received_and_dropped_is_unaccounted() {
        let (p, mut c) = run(100, 1);
        c.received += 1;
        let b = SensorBooks::of(&p, &c, Some(&logger(100, None)));
        assert_eq!(b.unaccounted, 2, "{:?}", b.findings);
        assert!(
            b.findings[0].contains("neither answered"),
            "{:?}",
            b.findings
        );
    }

    #[test]
    fn a_gap_in_a_full_drain_is_overwritten_not_unpublished() {
        let mut s = StreamCount::default();
        s.saw(0);
        s.drained(1, 64);
        s.saw(5);
        s.drained(64, 64);
        s.saw(9);
        s.drained(2, 64);
        s.saw(0); // a restarted plant's episode, its seq 0
        s.drained(1, 64);
        assert_eq!(
            (s.missed, s.missed_while_full, s.never_published()),
            (4 + 3, 4, 3)
        );
        s.saw(3);
        s.drained(1, 64);
        assert_eq!((s.missed_at_start, s.never_published()), (0, 5));
        s.saw(1);
        assert_eq!(s.missed_at_start, 1);
        // A restarted publisher's first sample begins an episode whatever
        // its seq: the seqs it sent before this logger was connected.
        s.saw_from(50, true);
        s.drained(1, 64);
        assert_eq!((s.missed_at_start, s.never_published()), (51, 5));
    }
}
