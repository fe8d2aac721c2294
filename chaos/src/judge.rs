//! The judgements that need more than the records: the rogues' ends, each
//! life's resources, and what iceoryx2 holds after the run.

use crate::audit::{Blame, Findings, Violation};
use crate::lives::Life;
use crate::schedule::Disruption;
use crate::storm::{Done, RogueEnd};
use crate::Invariant;

/// A rogue controller or plant must have been refused by name within its
/// hold: an exit of its own that is not 0, the refusal on its stderr
/// ([`RogueEnd::Refused`], judged where it ended).
pub fn check_rogues(done: &[Done], f: &mut Findings) {
    for d in done {
        if !matches!(d.kind, Disruption::RogueController | Disruption::RoguePlant) || !d.began() {
            continue;
        }
        if d.rogue_end != Some(RogueEnd::Refused) {
            let exit = d.rogue_exit.as_deref().unwrap_or("not seen");
            let said = d.rogue_said.as_deref().unwrap_or("");
            f.violations.push(Violation {
                invariant: Invariant::RogueRefused,
                episode: d.kind.to_string(),
                seq: None,
                fault: Some(Blame::of(d)),
                what: format!("{exit}; it said: {said}"),
            });
        }
    }
}

/// Each life's memory, descriptors and threads stayed flat.
pub fn check_lives(lives: &[Life], slack_kb: u64, f: &mut Findings) {
    for l in lives {
        if l.flat(slack_kb) == Some(false) {
            let (kb, fds, th) = l.growth().unwrap_or_default();
            f.violations.push(Violation {
                invariant: Invariant::ResourcesFlat { slack_kb },
                episode: format!("{} life {}", l.process, l.episode),
                seq: None,
                fault: None,
                what: format!(
                    "pid {}: {kb:+} kB resident, {fds:+} descriptors, {th:+} threads",
                    l.pid
                ),
            });
        }
    }
}

/// After the run no service under the prefix is left and no dead node of
/// a process this run started: iceoryx2 is as clean as before it
/// (no `bench clean` ran).
pub fn check_iceoryx2(prefix: &str, pids: &[u32], f: &mut Findings) {
    let mut left = |what: String| {
        f.violations.push(Violation {
            invariant: Invariant::NothingOfIceoryx2Left,
            episode: prefix.into(),
            seq: None,
            fault: None,
            what,
        })
    };
    match common::census::services_under(prefix) {
        Ok(services) => {
            for s in services {
                left(format!(
                    "service '{}' ({}) with {} node(s)",
                    s.name,
                    s.pattern,
                    s.nodes.len()
                ));
            }
        }
        Err(e) => left(format!("cannot list services: {e}")),
    }
    match common::census::dead_nodes() {
        Ok(dead) => {
            for d in dead
                .iter()
                .filter(|d| d.pid().is_some_and(|p| pids.contains(&p)))
            {
                left(format!("dead node {}", d.who()));
            }
        }
        Err(e) => left(format!("cannot list nodes: {e}")),
    }
}
