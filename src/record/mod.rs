//! Recordings: MCAP files with zstd-compressed, indexed chunks. The schemas are declared once,
//! in `schemas/`, embedded in the binary and stored in every file; the reader never needs the
//! solver, and the analyses never need the reader's file format.

mod reader;
mod recover;
pub mod stream;
mod writer;

pub use reader::{for_each_snapshot, ChannelInfo, Recording, Snapshot};
pub use recover::{recover, Recovered};
pub use writer::Recorder;

use thiserror::Error;

/// Version of the recording layout; a reader refuses an unknown major version.
pub const SCHEMA_VERSION: &str = "1.1";

pub const TOPIC_DIAGNOSTICS: &str = "/diagnostics";
pub const TOPIC_PARTICLES: &str = "/particles";
pub const TOPIC_TRACERS: &str = "/tracers";
pub const TOPIC_VIZ: &str = "/viz/particles";
pub const TOPIC_EVENTS: &str = "/events";
pub const TOPIC_TRANSPORT: &str = "/transport";
pub const TOPIC_CONCENTRATION: &str = "/concentration";
pub const TOPIC_CELL_PROBLEM: &str = "/cell_problem";
/// Name of the metadata record that carries a pixel medium's picture.
pub const MEDIA_METADATA: &str = "poresph-media";

pub(crate) const SCHEMA_DIAGNOSTICS: &str = include_str!("../../schemas/diagnostics.schema.json");
pub(crate) const SCHEMA_PARTICLES: &str = include_str!("../../schemas/particles.schema.json");
pub(crate) const SCHEMA_TRACERS: &str = include_str!("../../schemas/tracers.schema.json");
pub(crate) const SCHEMA_EVENTS: &str = include_str!("../../schemas/events.schema.json");
pub(crate) const SCHEMA_TRANSPORT: &str = include_str!("../../schemas/transport.schema.json");
pub(crate) const SCHEMA_CONCENTRATION: &str =
    include_str!("../../schemas/concentration.schema.json");
pub(crate) const SCHEMA_CELL_PROBLEM: &str = include_str!("../../schemas/cell_problem.schema.json");
pub(crate) const SCHEMA_POINTCLOUD: &str = include_str!("../../schemas/foxglove.PointCloud.json");

#[derive(Debug, Error)]
pub enum RecordError {
    #[error(transparent)]
    Io(#[from] crate::error::IoError),
    #[error("MCAP error in {path}: {message}")]
    Mcap { path: String, message: String },
    #[error("{path} is not a poresph recording: {message}")]
    NotARecording { path: String, message: String },
    #[error("{path} has recording schema version {found}; this poresph reads major version {supported} (upgrade poresph to read it)")]
    UnsupportedVersion {
        path: String,
        found: String,
        supported: String,
    },
    #[error("cannot decode a {topic} message in {path}: {message}")]
    Decode {
        path: String,
        topic: String,
        message: String,
    },
    /// A visitor ended the stream early on purpose (never returned by a public function).
    #[error("the stream was stopped by its reader")]
    #[doc(hidden)]
    Stopped,
}

/// Simulated seconds to MCAP log time (nanoseconds).
pub(crate) fn log_time(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}
