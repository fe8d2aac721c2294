//! The wire contract over iceoryx2: the `#[repr(C)]` payloads ([`msg`]),
//! the services, their QoS and ports ([`channel`]), and how a process waits
//! for the next sample ([`wait`]). `docs/wire-contract.md` is its reference
//! for peers in other languages.

pub mod channel;
pub mod msg;
pub mod wait;

use flexjoint_rt::{rt, say};
