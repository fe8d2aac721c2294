//! The promises a run's audit checks, each one a value: a violation names
//! the one it broke, and chaos.json writes it as its sentence.

use std::fmt;

/// A promise of the loop under disruption (and of a quiet soak: the same
/// audit with an empty schedule).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Invariant {
    /// No life that finished counted a system allocation in its cycle.
    NoAllocationInTheCycle,
    /// Every report there says its process was stopped by the signal.
    NoProcessGivesUp,
    /// Every plant cycle is in its record, or its loss counted.
    EveryPlantCycleAccounted,
    /// The plant goes safe and leaves it after the watchdog's counts.
    SafeStateOnTime,
    /// A new plant life starts from the configured state and estimate.
    NewPlantStartsFresh,
    /// Every torque applied is one our controller sent.
    NoTorqueFromARefusedPeer,
    /// Every logged row is the plant's, every row not logged counted.
    EveryLoggedRowThePlants,
    /// Every sensor sample received answered, every gap with room unsent.
    EverySensorSampleAccounted,
    /// No publisher failed or blocked.
    NoPublisherFailed,
    /// A second controller or plant on the prefix is refused.
    RogueRefused,
    /// Each life's private memory within the slack, descriptors and
    /// threads not one more.
    ResourcesFlat { slack_kb: u64 },
    /// Nothing of iceoryx2 is left after the run.
    NothingOfIceoryx2Left,
}

impl Invariant {
    /// Every invariant, the resources' with `slack_kb`.
    pub fn all(slack_kb: u64) -> impl Iterator<Item = Invariant> {
        Self::FIXED
            .into_iter()
            .chain([Invariant::ResourcesFlat { slack_kb }])
    }

    /// The invariants with no figure in their sentence, for reading one back.
    const FIXED: [Invariant; 11] = [
        Invariant::NoAllocationInTheCycle,
        Invariant::NoProcessGivesUp,
        Invariant::EveryPlantCycleAccounted,
        Invariant::SafeStateOnTime,
        Invariant::NewPlantStartsFresh,
        Invariant::NoTorqueFromARefusedPeer,
        Invariant::EveryLoggedRowThePlants,
        Invariant::EverySensorSampleAccounted,
        Invariant::NoPublisherFailed,
        Invariant::RogueRefused,
        Invariant::NothingOfIceoryx2Left,
    ];
}

impl fmt::Display for Invariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use Invariant::*;
        let s = match self {
            NoAllocationInTheCycle => "no system allocation in the cycle",
            NoProcessGivesUp => "no process gives up while the loop runs",
            EveryPlantCycleAccounted => "every plant cycle accounted",
            SafeStateOnTime => "safe state on time",
            NewPlantStartsFresh => {
                "a new plant episode starts from the configured state and estimate"
            }
            NoTorqueFromARefusedPeer => "no torque from a refused peer",
            EveryLoggedRowThePlants => "every logged row is the plant's, every other one counted",
            EverySensorSampleAccounted => {
                "every sensor sample received answered, every one missed with room unsent"
            }
            NoPublisherFailed => "no publisher failed",
            RogueRefused => "a second controller or plant is refused",
            ResourcesFlat { slack_kb } => {
                return write!(f, "resources flat over a life (private resident ≤ +{slack_kb} kB, descriptors and threads +0)");
            }
            NothingOfIceoryx2Left => "no iceoryx2 node or service left",
        };
        f.write_str(s)
    }
}

/// A sentence that is no invariant's.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' names no invariant")]
pub struct UnknownInvariant(pub String);

impl std::str::FromStr for Invariant {
    type Err = UnknownInvariant;
    fn from_str(s: &str) -> Result<Self, UnknownInvariant> {
        if let Some(i) = Self::FIXED.into_iter().find(|i| i.to_string() == s) {
            return Ok(i);
        }
        s.strip_prefix("resources flat over a life (private resident ≤ +")
            .and_then(|rest| rest.split_once(" kB"))
            .and_then(|(kb, _)| kb.parse().ok())
            .map(|slack_kb| Invariant::ResourcesFlat { slack_kb })
            .filter(|i| i.to_string() == s)
            .ok_or_else(|| UnknownInvariant(s.into()))
    }
}

impl serde::Serialize for Invariant {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Invariant {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_invariant_reads_back_from_its_sentence() {
        for i in Invariant::all(64) {
            let json = serde_json::to_string(&i).unwrap();
            assert_eq!(serde_json::from_str::<Invariant>(&json).unwrap(), i);
        }
        assert_eq!(
            "resources flat over a life (private resident ≤ +64 kB, descriptors and threads +0)"
                .parse::<Invariant>(),
            Ok(Invariant::ResourcesFlat { slack_kb: 64 })
        );
        assert!("memory flat".parse::<Invariant>().is_err());
    }
}
