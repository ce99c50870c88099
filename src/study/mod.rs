//! Studies over many runs: speed against accuracy, and stability where methods fail.

pub mod speed_accuracy;
pub mod stability;
