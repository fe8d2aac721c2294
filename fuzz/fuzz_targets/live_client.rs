//! What a Foxglove client sends the live server: its text messages
//! (subscribe, unsubscribe, ...) and the subprotocols it offers.
#![no_main]
use flexjoint_export::live::protocol::{choose, parse};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let _ = parse(&text);
    let _ = choose(&text);
});
