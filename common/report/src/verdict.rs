//! The answer a run gives, in words, before any table: was the budget
//! met, why the misses happened, how the loop tracked against the offline
//! loop, and when the budget was missed, the one thing most worth trying
//! next. Every word is computed from the [`PairSummary`]; nothing here is
//! fixed text about a machine.

use flexjoint_control::compare::{nan_max, Difference};
use flexjoint_wire::msg::MissCause;

use crate::files::Leg;
use crate::process::EndReason;
use crate::summary::PairSummary;

/// `bench pair`'s first lines (see [`Verdict::of`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// Met or missed, by how much (or lockstep: no budget).
    pub budget: String,
    /// The misses by cause, largest first, each in words.
    pub causes: Option<String>,
    /// The loop's tracking against the offline loop of the same scenario.
    pub tracking: String,
    /// With misses: what to try next, from the leading cause and the
    /// machine the run saw.
    pub next: Option<String>,
}

/// Hypervisor steal (ms per s) under which a run counts as not robbed.
const STEAL_NOTICED_MS_PER_S: f64 = 1.0;

fn us(ns: u64) -> String {
    let us = ns as f64 / 1e3;
    if us >= 100.0 {
        format!("{us:.0} µs")
    } else {
        format!("{us:.1} µs")
    }
}

/// What a cause means, for someone who has not read the wire contract.
fn in_words(c: MissCause) -> &'static str {
    match c {
        MissCause::PlantWokeLate => "the plant's own late wake-ups",
        MissCause::SensorLate => "samples that reached the controller late",
        MissCause::ComputeLong => "the controller's step running past the budget",
        MissCause::TorqueLate => "torques sent in time that arrived late",
        MissCause::NoAnswer => "cycles never answered",
        MissCause::BadAnswer => "answers refused as NaN or infinite",
    }
}

impl Verdict {
    pub fn of(s: &PairSummary) -> Self {
        let causes = ranked_causes(s);
        Self {
            budget: budget_line(s),
            causes: (!causes.is_empty()).then(|| causes_line(s, &causes)),
            tracking: tracking_line(s),
            next: causes
                .first()
                .map(|(c, n)| advice(s, *c, &share(*n, &causes))),
        }
    }

    /// The lines to print, in order.
    pub fn lines(&self) -> impl Iterator<Item = &str> {
        [
            Some(&self.budget),
            self.causes.as_ref(),
            Some(&self.tracking),
            self.next.as_ref(),
        ]
        .into_iter()
        .flatten()
        .map(String::as_str)
    }
}

/// The causes with misses, largest first (ties in the wire's order).
fn ranked_causes(s: &PairSummary) -> Vec<(MissCause, u64)> {
    let mut v: Vec<(MissCause, u64)> = s
        .plant
        .misses_by_cause
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| (*c, *n))
        .collect();
    v.sort_by_key(|(c, n)| (std::cmp::Reverse(*n), *c));
    v
}

/// "16 of the 32 misses are": the leading cause's share, in words.
fn share(lead: u64, causes: &[(MissCause, u64)]) -> String {
    let total: u64 = causes.iter().map(|(_, n)| n).sum();
    if lead == total {
        format!("all {total} misses are")
    } else {
        format!("{lead} of the {total} misses are")
    }
}

fn budget_line(s: &PairSummary) -> String {
    let word = if s.plant.deadline_misses == 0 {
        "MET"
    } else {
        "MISSED"
    };
    if s.plant.lockstep {
        // No schedule: a cycle is met once its answer came at all.
        return format!(
            "verdict: lockstep (no schedule, no budget) {word}: {} of {} samples answered before the next went out",
            s.plant.cycles - s.plant.deadline_misses.min(s.plant.cycles),
            s.plant.cycles
        );
    }
    let measured = s.measured_cycles().max(1);
    let rt = s.round_trip().map_or(String::new(), |r| {
        format!("; round trip p50 {}, p99 {}", us(r.p50), us(r.p99))
    });
    format!(
        "verdict: budget {} at {} Hz {word}: {} of {measured} measured cycles late ({:.3} %){rt}",
        us(s.plant.budget_ns),
        s.plant.rate_hz,
        s.plant.deadline_misses,
        100.0 * s.plant.deadline_misses as f64 / measured as f64,
    )
}

fn causes_line(s: &PairSummary, causes: &[(MissCause, u64)]) -> String {
    let parts: Vec<String> = causes
        .iter()
        .map(|(c, n)| format!("{n} {c} ({})", in_words(*c)))
        .collect();
    let steal = if s.plant.misses_with_steal > 0 {
        format!(
            "; {} of them in a second with hypervisor steal",
            s.plant.misses_with_steal
        )
    } else {
        String::new()
    };
    format!("misses by cause: {}{steal}", parts.join(", "))
}

fn tracking_line(s: &PairSummary) -> String {
    let (Some(t), Some(diff)) = (&s.tracking, &s.offline_difference) else {
        return format!(
            "tracking: not known ({} was not written)",
            crate::files::PLANT_TRAJECTORY
        );
    };
    let offline = s.offline_tracking.as_ref().map_or(String::new(), |o| {
        format!(
            " against the offline loop's {:.3e} rad ({:.2}×)",
            o.rms,
            t.rms / o.rms
        )
    });
    format!(
        "tracking: rms |y - yr| after {} s {:.3e} rad{offline}; {}",
        t.settle,
        t.rms,
        against_offline(diff)
    )
}

/// The loop's y against the offline loop's, in words. "Bit for bit" only
/// when every cycle of both is there and equal; otherwise each way they
/// part: cycles missing on either side, the first NaN on either side, how
/// far y left the offline trajectory on the cycles both ran.
fn against_offline(d: &Difference) -> String {
    if d.is_same() {
        return "the same trajectory as the offline loop, bit for bit".to_string();
    }
    let mut parts = Vec::new();
    if d.rows < d.against_rows {
        parts.push(format!(
            "stopped after {} of {} cycles",
            d.rows, d.against_rows
        ));
    } else if d.rows > d.against_rows {
        parts.push(format!(
            "ran {} cycles, the offline loop {}",
            d.rows, d.against_rows
        ));
    }
    if let Some(k) = d.first_nan {
        parts.push(format!("y is first NaN at cycle {k}"));
    }
    if let Some(k) = d.against_first_nan {
        parts.push(format!("the offline loop's y is first NaN at cycle {k}"));
    }
    let both = d.rows.min(d.against_rows);
    if d.max_abs_diff == 0.0 && both > 0 {
        parts.push(format!(
            "y equals the offline loop's on the {both} cycles both ran"
        ));
    } else if d.max_abs_diff > 0.0 {
        parts.push(format!(
            "y left the offline trajectory by at most {:.2e} rad",
            d.max_abs_diff
        ));
    }
    parts.join("; ")
}

/// The one thing most worth trying next, for the leading cause.
fn advice(s: &PairSummary, lead: MissCause, share: &str) -> String {
    let leg = |l: Leg| s.leg(l);
    match lead {
        MissCause::PlantWokeLate | MissCause::SensorLate => wake_up_advice(s, lead, share),
        MissCause::ComputeLong => {
            let figures = leg(Leg::Compute).map_or(String::new(), |c| {
                format!(
                    "the step took p50 {}, max {} against the {} budget: ",
                    us(c.p50),
                    us(c.max),
                    us(s.plant.budget_ns)
                )
            });
            format!(
                "next: {figures}compute_long is the controller's own time, not the machine's wake-ups; profile its step (`bench sim` runs the same step offline), lower --rate or observer.substeps (--config), or keep other work off its core"
            )
        }
        MissCause::TorqueLate => {
            let figures = leg(Leg::ControllerToPlant)
                .map_or(String::new(), |c| format!(" (its leg p99 {}, max {})", us(c.p99), us(c.max)));
            format!(
                "next: the answers were sent in time and reached the plant late{figures}: the plant's --wait {} is the leg to change; --wait spin reads the torque soonest",
                s.plant.wait
            )
        }
        // A controller that served to the plant's END did not stop: its
        // unanswered cycles are stalls of its core, as late wake-ups are.
        MissCause::NoAnswer
            if s.controller.as_ref().is_some_and(|c| c.end_reason == EndReason::End) =>
        {
            wake_up_advice(s, lead, share)
        }
        MissCause::NoAnswer => format!(
            "next: the controller stopped answering ({}); its log ({}) in the results folder says why",
            s.controller.as_ref().map(|c| c.end_reason)
                .map_or("it wrote no report".to_string(), |e| format!("it ended: {e}")),
            crate::files::CONTROLLER_LOG
        ),
        MissCause::BadAnswer => "next: the controller's torques were refused as not finite: run the same configuration offline with `bench sim` to see where the estimate diverges".to_string(),
    }
}

/// Late wake-ups are the machine's: name what this run's machine lacks,
/// in the order that pays most, from the environment and the real-time
/// steps the processes reported.
fn wake_up_advice(s: &PairSummary, lead: MissCause, share: &str) -> String {
    let e = &s.environment;
    let who = match lead {
        MissCause::PlantWokeLate => "the plant's own late wake-ups",
        MissCause::SensorLate => "the controller's late wake-ups",
        _ => "cycles the controller never answered though it served to the end (its core stalled for longer than a period)",
    };
    let mut facts = Vec::new();
    if e.preemption != "PREEMPT_RT" {
        // The probe says "PREEMPT_DYNAMIC (not RT)": one "not" is enough.
        let kind = e.preemption.trim_end_matches(" (not RT)");
        facts.push(format!("the kernel is {kind}, not PREEMPT_RT"));
    }
    // NaN when a core's steal is not known: then no figure is named, rather
    // than the largest of the other cores'.
    let steal = s.steal_ms_per_s.values().copied().fold(0.0, nan_max);
    if steal >= STEAL_NOTICED_MS_PER_S {
        facts.push(format!(
            "the hypervisor took up to {steal:.1} ms/s of a core"
        ));
    }
    let fifo = |steps: Option<&Vec<flexjoint_rt::sched::RtStep>>| {
        steps.is_some_and(|v| v.iter().any(|st| st.step == "SCHED_FIFO" && st.ok))
    };
    let mut steps = Vec::new();
    if !(fifo(Some(&s.plant.rt)) && fifo(s.controller.as_ref().map(|c| &c.rt))) {
        steps.push("`--rt` (SCHED_FIFO)".to_string());
    } else if e.sched_rt_runtime_us.as_deref() != Some("-1") {
        // A SCHED_FIFO loop is stopped for the rest of each second past it.
        steps
            .push("RT throttling off (echo -1 > /proc/sys/kernel/sched_rt_runtime_us)".to_string());
    }
    if e.isolated_cores.as_deref().unwrap_or("").is_empty() {
        steps.push("an isolated core for each process (isolcpus=)".to_string());
    }
    if e.preemption != "PREEMPT_RT" {
        steps.push("a PREEMPT_RT kernel".to_string());
    }
    if steps.is_empty() {
        steps.push("a machine with less hypervisor steal, or a higher --budget-us".to_string());
    }
    let why = if facts.is_empty() {
        String::new()
    } else {
        format!(": {}", facts.join(" and "))
    };
    format!(
        "next: {share} {who}{why}; {} {} the next step (`bench rt-check` lists what this machine lacks)",
        join_and(&steps),
        if steps.len() == 1 { "is" } else { "are" }
    )
}

fn join_and(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::summary::tests::sample;
    use crate::summary::TrackingSummary;
    use flexjoint_rt::sched::RtStep;
    use flexjoint_rt::stats::Summary;

    fn with_misses(causes: &[(MissCause, u64)]) -> PairSummary {
        let mut s = sample();
        s.plant.cycles = s.plant.warmup_cycles + 10_000;
        for c in MissCause::ALL {
            s.plant.misses_by_cause.insert(c, 0);
        }
        for (c, n) in causes {
            s.plant.misses_by_cause.insert(*c, *n);
        }
        s.plant.deadline_misses = causes.iter().map(|(_, n)| n).sum();
        s.environment.preemption = "PREEMPT_DYNAMIC (not RT)".into();
        s.environment.isolated_cores = None;
        s
    }

    #[test]
    fn a_run_without_misses_is_met_in_two_lines() {
        let mut s = with_misses(&[]);
        s.offline_tracking = Some(TrackingSummary {
            rms: 0.25,
            max: 0.5,
            settle: 5.0,
        });
        let v = Verdict::of(&s);
        assert!(
            v.budget
                .contains(" MET: 0 of 10000 measured cycles late (0.000 %)"),
            "{v:?}"
        );
        assert_eq!(v.causes, None);
        assert_eq!(v.next, None);
        assert!(
            v.tracking
                .contains("5.000e-1 rad against the offline loop's 2.500e-1 rad (2.00×)"),
            "{v:?}"
        );
        assert!(v.tracking.ends_with("bit for bit"), "{v:?}");
        assert_eq!(v.lines().count(), 2);
    }

    #[test]
    fn bit_for_bit_is_said_only_of_every_cycle_of_both_there_and_equal() {
        let mut s = with_misses(&[]);
        let offline: Vec<f64> = (0..5000).map(|k| f64::from(k) * 1e-3).collect();
        let mut said = |y: &[f64]| {
            s.offline_difference = Some(Difference::of(y.iter().copied(), offline.iter().copied()));
            let t = Verdict::of(&s).tracking;
            assert!(t.starts_with("tracking: rms |y - yr| after 5 s "), "{t}");
            t.split_once("; ")
                .map(|(_, path)| path.to_string())
                .unwrap()
        };
        assert_eq!(
            said(&offline),
            "the same trajectory as the offline loop, bit for bit"
        );
        // A run that stopped early, every cycle it ran the offline one's.
        assert_eq!(
            said(&offline[..4880]),
            "stopped after 4880 of 5000 cycles; y equals the offline loop's on the 4880 cycles both ran"
        );
        let mut nan = offline.clone();
        nan[1200..].fill(f64::NAN);
        assert_eq!(said(&nan), "y is first NaN at cycle 1200");
        assert_eq!(
            said(&nan[..3000]),
            "stopped after 3000 of 5000 cycles; y is first NaN at cycle 1200"
        );
        let mut off = offline.clone();
        off[10] += 0.25;
        assert_eq!(
            said(&off),
            "y left the offline trajectory by at most 2.50e-1 rad"
        );
        let longer = [&offline[..], &[5.0]].concat();
        assert_eq!(
            said(&longer),
            "ran 5001 cycles, the offline loop 5000; y equals the offline loop's on the 5000 cycles both ran"
        );
        assert_eq!(said(&[]), "stopped after 0 of 5000 cycles");
        s.offline_difference = Some(Difference::of(offline.clone(), nan));
        let t = Verdict::of(&s).tracking;
        assert!(
            t.ends_with("; the offline loop's y is first NaN at cycle 1200"),
            "{t}"
        );
    }

    #[test]
    fn late_wake_ups_on_a_kernel_without_rt_name_rt_and_an_isolated_core() {
        let s = with_misses(&[(MissCause::PlantWokeLate, 30), (MissCause::NoAnswer, 5)]);
        let v = Verdict::of(&s);
        assert!(v.budget.contains("MISSED: 35 of 10000"), "{v:?}");
        let causes = v.causes.as_deref().unwrap();
        assert!(
            causes.starts_with(
                "misses by cause: 30 plant_woke_late (the plant's own late wake-ups), 5 no_answer"
            ),
            "{causes}"
        );
        let next = v.next.as_deref().unwrap();
        assert!(next.starts_with("next: 30 of the 35 misses are the plant's own late wake-ups: the kernel is PREEMPT_DYNAMIC, not PREEMPT_RT and the hypervisor took up to 1.5 ms/s of a core;"), "{next}");
        assert!(next.contains("`--rt` (SCHED_FIFO), an isolated core for each process (isolcpus=) and a PREEMPT_RT kernel are the next step"), "{next}");
    }

    #[test]
    fn what_the_machine_already_has_is_not_advised() {
        let mut s = with_misses(&[(MissCause::SensorLate, 4), (MissCause::PlantWokeLate, 4)]);
        let fifo = RtStep {
            step: "SCHED_FIFO".into(),
            ok: true,
            detail: "priority 80".into(),
        };
        s.plant.rt = vec![fifo.clone()];
        s.controller.as_mut().unwrap().rt = vec![fifo];
        s.environment.preemption = "PREEMPT_RT".into();
        s.environment.isolated_cores = Some("0-1".into());
        s.environment.sched_rt_runtime_us = Some("950000".into());
        let next = Verdict::of(&s).next.unwrap();
        assert!(next.contains("; RT throttling off (echo -1 > /proc/sys/kernel/sched_rt_runtime_us) is the next step"), "{next}");
        s.environment.sched_rt_runtime_us = Some("-1".into());
        s.steal_ms_per_s.clear();
        let v = Verdict::of(&s);
        // A tie goes to the wire's order: plant_woke_late first.
        let next = v.next.as_deref().unwrap();
        assert!(
            next.starts_with("next: 4 of the 8 misses are the plant's own late wake-ups;"),
            "{next}"
        );
        assert!(
            next.contains(
                "a machine with less hypervisor steal, or a higher --budget-us is the next step"
            ),
            "{next}"
        );
        assert!(!next.contains("--rt"), "{next}");
    }

    #[test]
    fn compute_long_names_the_step_s_time_against_the_budget() {
        let mut s = with_misses(&[(MissCause::ComputeLong, 40), (MissCause::PlantWokeLate, 2)]);
        s.controller.as_mut().unwrap().latency_ns.insert(
            Leg::Compute,
            Summary {
                p50: 1_200,
                max: 901_000,
                ..Default::default()
            },
        );
        let next = Verdict::of(&s).next.unwrap();
        assert!(next.starts_with("next: the step took p50 1.2 µs, max 901 µs against the 500 µs budget: compute_long is the controller's own time"), "{next}");
    }

    #[test]
    fn no_answer_points_at_the_controller_s_end_and_log() {
        let s = with_misses(&[(MissCause::NoAnswer, 3)]);
        let next = Verdict::of(&s).next.unwrap();
        assert!(next.contains("it ended: plant-gone"), "{next}");
        assert!(next.contains(crate::files::CONTROLLER_LOG), "{next}");
    }

    #[test]
    fn no_answer_from_a_controller_that_served_to_the_end_is_a_stall_not_a_stop() {
        let mut s = with_misses(&[(MissCause::NoAnswer, 9), (MissCause::PlantWokeLate, 5)]);
        s.controller.as_mut().unwrap().end_reason = EndReason::End;
        let next = Verdict::of(&s).next.unwrap();
        assert!(
            next.starts_with("next: 9 of the 14 misses are cycles the controller never answered though it served to the end"),
            "{next}"
        );
        assert!(!next.contains("stopped answering"), "{next}");
        assert!(next.contains("a PREEMPT_RT kernel"), "{next}");
    }

    #[test]
    fn a_lockstep_run_counts_its_answers() {
        let mut s = with_misses(&[]);
        s.plant.lockstep = true;
        s.plant.cycles = 10;
        assert!(Verdict::of(&s)
            .budget
            .contains("MET: 10 of 10 samples answered"));
        s.plant.deadline_misses = 1;
        assert!(Verdict::of(&s)
            .budget
            .contains("MISSED: 9 of 10 samples answered"));
    }
}
