//! The integration tests, one crate (it links the library, polars and faer once), one module per
//! feature. Run one feature with `cargo test --release --test suite MODULE::`.

mod agreement;
mod cell_problem;
mod channel_flows;
mod charts;
mod cli_errors;
mod common;
mod convection;
mod diffusion;
mod dispersion;
mod docs;
mod golden;
mod hardening;
mod image_media;
mod interop;
mod invariants;
mod lattices;
mod layers;
mod recording;
mod scene_keys;
mod steady;
mod studies;
mod sweep;
mod three_d;
mod verification;
mod verify;
