//! The wire contract over iceoryx2: the `#[repr(C)]` payloads ([`msg`]),
//! the services, their QoS and ports ([`channel`]), how a process waits
//! for the next sample ([`wait`]), and the cycle's two ends as traits
//! ([`port`]). `docs/wire-contract.md` is its reference
//! for peers in other languages.

pub mod census;
pub mod channel;
pub mod link;
pub mod msg;
pub mod observe;
pub mod port;
pub mod wait;

use flexjoint_rt::say;
