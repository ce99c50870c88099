//! Typed errors of the library. The CLI maps `SceneError` to exit code 2 and
//! `RunError` (a run that went unstable) to exit code 3.

use thiserror::Error;

/// A file that cannot be read or written: what was being done, to which path, and why. The
/// one I/O error of the recording, export and sweep errors.
#[derive(Debug, Error)]
#[error("cannot {action} {path}: {source}")]
pub struct IoError {
    pub action: &'static str,
    pub path: String,
    #[source]
    pub source: std::io::Error,
}

/// Bad input: a scene that cannot be parsed or that asks for something out of range.
#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("malformed scene TOML: {0}")]
    Parse(String),
    #[error("unknown scene '{0}': run `poresph scenes` for the built-in names, or give a path to a .toml file")]
    UnknownScene(String),
    #[error("bad --set '{0}': expected key=value with a dotted key such as resolution.across=20")]
    BadOverride(String),
    #[error("invalid scene: {field}: {message}")]
    Invalid { field: String, message: String },
}

impl SceneError {
    pub fn invalid(field: &str, message: impl Into<String>) -> Self {
        SceneError::Invalid {
            field: field.to_string(),
            message: message.into(),
        }
    }
}

/// A run that had to stop because the numerics failed.
#[derive(Debug, Error)]
pub enum RunError {
    #[error("run unstable at step {step} (t = {time:.6e} s): {diagnostic}; likely cause: {cause}")]
    Unstable {
        step: u64,
        time: f64,
        diagnostic: String,
        cause: String,
    },
    #[error("run stopped at step {step} (t = {time:.6e} s): the plume reached the edge of the concentration domain ({share:.3}% of the solute in its outermost cells of {cells:?}); enlarge transport.cells or shorten the run")]
    PlumeAtEdge {
        step: u64,
        time: f64,
        share: f64,
        cells: [usize; 2],
    },
    #[error("the cell problem could not be solved at step {step} (t = {time:.6e} s): {message}")]
    CellProblem {
        step: u64,
        time: f64,
        message: String,
    },
    #[error("the steady solve (numerics.flow_solver = \"steady\") failed: {message}")]
    SteadySolve { message: String },
    /// Stopped by a signal (SIGTERM from a scheduler's time limit, SIGINT from Ctrl-C).
    #[error("run stopped by {signal} at step {step} (t = {time:.6e} s); the recording is closed with its summary and continues with `poresph run --resume`")]
    Interrupted {
        signal: String,
        code: i32,
        step: u64,
        time: f64,
    },
    /// The recording could not be written (a full disk, a lost mount).
    #[error("run stopped at step {step} (t = {time:.6e} s): the recording can no longer be written: {message}; what was written before reads (and `poresph recover` makes it a complete file)")]
    RecordingFailed {
        step: u64,
        time: f64,
        message: String,
    },
}

impl RunError {
    /// The exit code of a run that stopped this way, when it is not the usual 3: 128 + the
    /// signal for a stop by signal (as shells report it), 4 for a recording that failed.
    pub fn exit_code(&self) -> Option<i32> {
        match self {
            RunError::Interrupted { code, .. } => Some(*code),
            RunError::RecordingFailed { .. } => Some(4),
            _ => None,
        }
    }
}
