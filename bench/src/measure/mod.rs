//! What times things: the code that runs while a measurement is taken.

pub mod cyclictest;
pub mod jitter;
pub mod pingpong;
pub mod transports;
