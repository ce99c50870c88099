//! The SPH terms of chapter 3: equation of state, continuity, momentum with the Morris
//! viscosity and the extrapolated no-slip boundary, and density summation.
//!
//! The continuity (eq 3.23) and momentum (eq 3.35) terms share one pair loop: both read
//! the same pair geometry, and fusing them halves the passes over the neighbour lists.

pub mod concentration;
mod eos;
mod health;
pub mod pair;
mod rates;
mod shifting;

pub use concentration::{concentration_rates, CellValues};
pub use eos::Eos;
pub use health::{health, health_3d, Health};
pub use rates::{compute_rates, density_summation, RateInputs, Rates};
pub use shifting::{relaxation_shifts, Shift, ShiftSums, RELAX_TOLERANCE};
