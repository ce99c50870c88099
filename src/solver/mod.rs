//! The solvers: they advance particle state in time and produce the data of [`crate::data`];
//! they write no files and know no command line. [`flow`] is chapter 3 (weakly compressible
//! SPH, with tracers and a carried concentration), [`frozen`] the steady velocity field a
//! frozen-flow transport moves through, [`diffusion`] chapter 4 on fixed particles.

pub mod cell;
pub mod diffusion;
pub mod flow;
pub mod frozen;
pub mod remap;
pub mod stokes;

pub use diffusion::DiffusionSim;
pub use flow::Simulation;

/// A plume run stops once this share of its solute is in the outermost cells of its periodic
/// domain (before the plume meets its own image).
pub const PLUME_EDGE_SHARE: f64 = 1e-3;
