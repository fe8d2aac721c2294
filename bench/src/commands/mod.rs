//! One module per subcommand: its arguments and the order of its work.

pub mod chaos;
pub mod chaos_flood;
pub mod chaos_load;
pub mod clean;
pub mod design;
pub mod export;
pub mod foxglove;
pub mod hostile;
pub mod jitter;
pub mod laws;
pub mod link;
pub mod pair;
pub mod reindex;
pub mod replay;
pub mod robust;
pub mod rtcheck;
pub mod sim;
pub mod soak;
pub mod sweep;
pub mod top;
pub mod transports;
pub mod tune;
