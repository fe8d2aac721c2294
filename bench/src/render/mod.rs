//! What a user sees: pictures, tables, progress bars, JSON and CSV files.

pub mod canvas;
pub mod laws;
pub mod output;
pub mod pictures;
pub mod plot;
pub mod progress;
pub mod robustness;
pub mod table;
