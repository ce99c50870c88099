//! One task of a sweep: what `poresph sweep task DIR ID` does here or on a cluster node. A
//! done task is skipped; a flow run cut short resumes from its recording (`run --resume`); any
//! other cut run starts again. The outcome file says how it ended.

use super::{
    read_manifest, read_outcome, write_atomic, Manifest, Outcome, Status, SweepError, Task,
};
use crate::data::EventKind;
use crate::record::Recording;
use crate::run::session::{execute, other_load_paths, resume_point, Progress, SessionError, Start};
use crate::run::Observer;
use crate::scene::Physics;
use crate::solver::{DiffusionSim, Simulation};
use std::path::{Path, PathBuf};

/// Lines of a task's run, to stderr (the task's log).
struct LogLines;
impl<const D: usize> Observer<Simulation<D>> for LogLines
where
    Simulation<D>: crate::run::Solver,
{
    fn event(&mut self, _sim: &Simulation<D>, kind: EventKind, message: &str) {
        eprintln!("[{}] {message}", kind.label());
    }
    fn status(&self) -> crate::solver::Status {
        log_status()
    }
}
impl<const D: usize> Observer<DiffusionSim<D>> for LogLines {
    fn event(&mut self, _sim: &DiffusionSim<D>, kind: EventKind, message: &str) {
        eprintln!("[{}] {message}", kind.label());
    }
    fn status(&self) -> crate::solver::Status {
        log_status()
    }
}

/// A long solve's progress in the task's log: every phase as it starts, an iteration's
/// residual at most every 30 s.
fn log_status() -> crate::solver::Status {
    let last = std::sync::Mutex::new(None::<std::time::Instant>);
    crate::solver::Status::new(move |line| {
        let Ok(mut last) = last.lock() else { return };
        let iterating = line.contains(", residual ");
        if !iterating || last.is_none_or(|t| t.elapsed().as_secs_f64() >= 30.0) {
            eprintln!("[progress] {line}");
            *last = Some(std::time::Instant::now());
        }
    })
}
impl Progress for LogLines {
    fn line(&mut self, text: &str) {
        eprintln!("{text}");
    }
}

/// A task is done when its outcome says ok and its recording was closed (its footer is
/// there: read from the file's end, not the whole file).
pub fn is_done(dir: &Path, t: &Task) -> bool {
    read_outcome(dir, t).is_some_and(|o| o.status == Status::Ok)
        && crate::record::stream::ends_closed(&dir.join(&t.recording))
}

/// What a task run did.
pub enum Ran {
    /// It was done already.
    Skipped,
    /// Another process is running it now (it holds the task's lock).
    Busy,
    /// It ran (or resumed) to this outcome.
    Ran(Outcome),
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_default()
}

/// Writes a task's outcome.
pub fn write_outcome(
    dir: &Path,
    t: &Task,
    status: Status,
    message: String,
    wall_seconds: f64,
) -> Result<Outcome, SweepError> {
    let o = Outcome {
        status,
        message,
        wall_seconds,
        host: host(),
        at: chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true),
    };
    write_atomic(
        &dir.join(&t.outcome),
        &serde_json::to_string_pretty(&o).unwrap_or_default(),
    )?;
    Ok(o)
}

/// The recording a cut-short flow run resumes from, if it can: the task's recording (moved
/// aside as run.partial.mcap), else a partial one left by a resume that was cut in turn.
fn resumable(dir: &Path, t: &Task, physics: Physics, tensor: bool) -> Option<PathBuf> {
    let rec = dir.join(&t.recording);
    let partial = rec.with_extension("partial.mcap");
    if physics != Physics::Flow || tensor {
        return None;
    }
    let has_snapshot = |p: &Path| Recording::open(p).is_ok_and(|r| r.particle_snapshots() > 0);
    if has_snapshot(&rec) {
        std::fs::rename(&rec, &partial).ok()?;
        return Some(partial);
    }
    has_snapshot(&partial).then_some(partial)
}

/// Runs task `id` of the sweep planned in `dir` (skipping it when done).
pub fn run_task(dir: &Path, id: usize) -> Result<Ran, SweepError> {
    let m: Manifest = read_manifest(dir)?;
    let t = m
        .tasks
        .get(id)
        .ok_or_else(|| SweepError::Invalid {
            field: "ID".into(),
            message: format!(
                "task {id} is not in {} (tasks 0 to {})",
                dir.display(),
                m.tasks.len().saturating_sub(1)
            ),
        })?
        .clone();
    if is_done(dir, &t) {
        return Ok(Ran::Skipped);
    }
    // one process per task: a Slurm array and a `sweep run` over the same folder never run a
    // task twice at once (the lock goes with the process, however it ends)
    let Some(_lock) = TaskLock::take(&dir.join(&t.outcome).with_extension("lock"))? else {
        return Ok(Ran::Busy);
    };
    let started = std::time::Instant::now();
    let rec = dir.join(&t.recording);
    if finished(&rec) {
        // the run ended and only its outcome was lost (a kill in between)
        return Ok(Ran::Ran(write_outcome(
            dir,
            &t,
            Status::Ok,
            String::new(),
            0.0,
        )?));
    }
    let scene_path = dir.join(&t.scene_file);
    let text = std::fs::read_to_string(&scene_path).map_err(|source| {
        SweepError::Io(crate::error::IoError {
            action: "read",
            path: scene_path.display().to_string(),
            source,
        })
    })?;
    let scene = match crate::scene::parse_scene(&text, &[]) {
        Ok(s) => s,
        Err(e) => {
            return Ok(Ran::Ran(write_outcome(
                dir,
                &t,
                Status::BadInput,
                e.to_string(),
                0.0,
            )?))
        }
    };
    write_outcome(
        dir,
        &t,
        Status::Running,
        format!("started (pid {})", std::process::id()),
        0.0,
    )?;
    let from = resumable(dir, &t, scene.physics, scene.tensor);
    let start = match from.as_deref().map(|p| {
        Recording::open(p)
            .map_err(SessionError::from)
            .and_then(|r| resume_point(&r))
    }) {
        Some(Ok(start)) => {
            eprintln!(
                "task {id}: resuming from {}",
                from.as_deref().unwrap_or(&rec).display()
            );
            start
        }
        other => {
            if let Some(Err(e)) = other {
                eprintln!("task {id}: cannot resume ({e}); starting again");
            }
            let _ = std::fs::remove_file(&rec);
            for load in other_load_paths(&rec, 3) {
                let _ = std::fs::remove_file(load);
            }
            Start::Fresh(scene)
        }
    };
    let result = execute(start, m.max_steps, Some(&rec), &mut LogLines);
    let wall = started.elapsed().as_secs_f64();
    let (status, message) = match result {
        Ok(_) => {
            if let Some(p) = from {
                let _ = std::fs::remove_file(p);
            }
            (Status::Ok, String::new())
        }
        Err(e) => (classify(&e), e.to_string()),
    };
    Ok(Ran::Ran(write_outcome(dir, &t, status, message, wall)?))
}

/// A recording (and its second load, for a tensor) that was closed after its run finished.
fn finished(rec: &Path) -> bool {
    let done = |r: &Recording| r.complete && r.events.iter().any(|e| e.kind == EventKind::Finished);
    let Ok(first) = Recording::open(rec) else {
        return false;
    };
    if !done(&first) {
        return false;
    }
    let Ok(scene) = first.scene() else {
        return true;
    };
    if !(scene.tensor && scene.other_loads().is_ok()) {
        return true;
    }
    other_load_paths(rec, scene.dimension())
        .iter()
        .all(|p| Recording::open(p).is_ok_and(|r| done(&r)))
}

/// An exclusive advisory lock on a file, released when dropped or when the process ends.
struct TaskLock(#[allow(dead_code)] std::fs::File);

impl TaskLock {
    /// The lock, or None when another process holds it.
    fn take(path: &Path) -> Result<Option<TaskLock>, SweepError> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(|source| {
                SweepError::Io(crate::error::IoError {
                    action: "open",
                    path: path.display().to_string(),
                    source,
                })
            })?;
        #[cfg(unix)]
        {
            use std::os::unix::io::AsRawFd;
            // SAFETY: flock on a descriptor this File owns
            if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
                return Ok(None);
            }
        }
        Ok(Some(TaskLock(f)))
    }
}

/// The outcome a failed run gets.
pub fn classify(e: &SessionError) -> Status {
    match e {
        SessionError::Scene(_) | SessionError::Record(_) | SessionError::Resume(_) => {
            Status::BadInput
        }
        SessionError::Run(crate::RunError::Interrupted { .. }) => Status::Killed,
        SessionError::Run(crate::RunError::RecordingFailed { .. }) => Status::Failed,
        SessionError::Run(_) => Status::Unstable,
    }
}
