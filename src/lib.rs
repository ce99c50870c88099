//! poresph: Smoothed Particle Hydrodynamics for pore-scale flow through spatially
//! periodic porous media, after Fox, Zhu and Morris (Purdue, 1999).
//!
//! Layers: [`scene`] parses and validates input; [`geometry`] places particles;
//! [`neighbors`] finds pairs; [`kernels`] and [`physics`] hold the SPH terms;
//! [`simulation`] steps the flow in time and [`diffusion`] the concentration of fixed
//! particles; [`run`] drives a scene to its end and summarises it.

pub mod analysis;
pub mod data;
pub mod error;
pub mod exact;
pub mod export;
pub mod geometry;
pub mod kernels;
pub mod neighbors;
pub mod particles;
pub mod physics;
pub mod record;
pub mod run;
pub mod scene;
pub mod solver;
pub mod study;
pub mod sweep;
pub mod vector;
pub mod verify;

pub use error::{RunError, SceneError};
pub use scene::{load_scene, Resolved};
pub use solver::Simulation;
