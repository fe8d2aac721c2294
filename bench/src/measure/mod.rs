//! What times things: the code that runs while a measurement is taken.

pub mod pingpong;
