//! Studies over many runs: speed against accuracy, stability where methods fail, and the
//! dispersion coefficients of a cell against the Peclet number.

pub mod converge;
pub mod dispersion_pe;
pub mod speed_accuracy;
pub mod stability;
