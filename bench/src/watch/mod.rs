//! Watching a running loop from the wire, as a logger does (the loop never
//! waits for it): the subscribers ([`ports`]), the pure statistics they are
//! drained into ([`stats`]), their one-line texts ([`text`]), the live
//! plots' points ([`trace`]), a snapshot's collection ([`collect`]) and the
//! terminal screen `bench top` draws of them ([`screen`]); `bench pair`
//! shows a line of them while it waits.

pub mod collect;
pub mod ports;
pub mod screen;
pub mod stats;
pub mod text;
pub mod trace;

use std::time::Duration;

/// Shortest time between two drains (and two frames): 10 a second.
pub const DRAIN_EVERY: Duration = Duration::from_millis(100);

/// Nice 19 for the calling thread (Linux applies `setpriority` to one
/// thread): whatever it does yields to everything else on its core.
pub fn be_gentle() {
    if let Err(e) = common::rt::set_nice(19) {
        eprintln!("bench: warning: cannot set nice 19: {e}");
    }
}
