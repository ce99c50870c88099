//! The one run loop. Every kind of scene (flow, tracers, dispersion, diffusion) runs through
//! [`drive`]: a [`Solver`] advances in steps, a [`Schedule`] says how far the next step may go,
//! whether it records, and what happens after it (steady state, tagging, release, stops), and
//! [`Observer`]s (progress display, recorder) watch. The schedules of the physics are in
//! `run::flow` and `run::diffusion`.

use crate::data::EventKind;
use crate::error::RunError;
use crate::scene::Resolved;

/// What the run loop needs of a solver.
pub trait Solver {
    /// What the solver records at one instant (`/diagnostics`, `/transport`).
    type Record;
    fn scene(&self) -> &Resolved;
    /// Simulated time, s.
    fn time(&self) -> f64;
    /// Steps taken.
    fn steps(&self) -> u64;
    /// One step no longer than `max_tau`; `record`: the step ends with a record (the flow
    /// computes the drag for it, diffusion checks its stability there).
    fn advance(&mut self, max_tau: f64, record: bool) -> Result<(), RunError>;
}

/// What watches a run: a progress display, a recorder. Every method has a do-nothing default.
pub trait Observer<S: Solver + ?Sized> {
    /// After every step (and for records made without a step); `record` is set on the steps
    /// that made one.
    fn step(&mut self, _sim: &S, _record: Option<&S::Record>) {}
    fn event(&mut self, _sim: &S, _kind: EventKind, _message: &str) {}
    /// Why the run must stop now (a recording that can no longer be written), or None.
    fn failure(&self) -> Option<String> {
        None
    }
    /// Where a long solve inside a step says how far it has got (none: nowhere).
    fn status(&self) -> crate::solver::Status {
        crate::solver::Status::default()
    }
}

/// The signal a stop was asked for with (0: none). Set from a signal handler (the CLI's, for
/// SIGTERM and SIGINT), read by [`drive`] before every step.
static STOP_REQUEST: std::sync::OnceLock<std::sync::Arc<std::sync::atomic::AtomicUsize>> =
    std::sync::OnceLock::new();

/// The flag a signal handler stores its signal number in to stop the run at the next step.
pub fn stop_flag() -> std::sync::Arc<std::sync::atomic::AtomicUsize> {
    STOP_REQUEST.get_or_init(Default::default).clone()
}

/// Asks the run (every run of this process) to stop before its next step, as signal `signal`.
pub fn request_stop(signal: usize) {
    stop_flag().store(signal, std::sync::atomic::Ordering::SeqCst);
}

fn stop_requested() -> Option<usize> {
    STOP_REQUEST
        .get()
        .map(|f| f.load(std::sync::atomic::Ordering::SeqCst))
        .filter(|&s| s != 0)
}

/// An observer that ignores everything.
pub struct Quiet;
impl<S: Solver> Observer<S> for Quiet {}

/// How one kind of run proceeds.
pub trait Schedule<S: Solver> {
    /// Before the first step: the first record, the start events, what happens at t = 0.
    fn begin(&mut self, sim: &mut S, obs: &mut dyn Observer<S>) -> Result<(), RunError>;
    /// The longest the next step may be, or None when the run is over (`cap`: the step cap).
    fn next(
        &mut self,
        sim: &mut S,
        cap: Option<u64>,
        obs: &mut dyn Observer<S>,
    ) -> Result<Option<f64>, RunError>;
    /// Does the step about to be taken (no longer than `max_tau`) end with a record?
    fn records(&self, sim: &S, max_tau: f64, cap: Option<u64>) -> bool;
    /// The record after a step that [`Schedule::records`] asked for (None: not after all).
    fn record(&mut self, sim: &mut S) -> Option<S::Record>;
    /// After a step and the observers: phase changes and the schedule's own stops, which
    /// report themselves as an `Unstable` event.
    fn after(
        &mut self,
        sim: &mut S,
        record: Option<S::Record>,
        obs: &mut dyn Observer<S>,
    ) -> Result<(), RunError>;
    /// After the last step, before the `Finished` event: closing records and warnings.
    fn end(&mut self, _sim: &mut S, _obs: &mut dyn Observer<S>) {}
}

/// Runs `sim` under `schedule` to its end or to `max_steps` (else the scene's
/// `time.max_steps`). A step that fails stops the run with an `Unstable` event.
pub fn drive<S: Solver>(
    sim: &mut S,
    schedule: &mut dyn Schedule<S>,
    max_steps: Option<u64>,
    obs: &mut dyn Observer<S>,
) -> Result<(), RunError> {
    let cap = max_steps.or(sim.scene().max_steps);
    schedule.begin(sim, obs)?;
    while let Some(max_tau) = schedule.next(sim, cap, obs)? {
        if let Some(signal) = stop_requested() {
            let e = RunError::Interrupted {
                signal: signal_name(signal),
                code: 128 + signal as i32,
                step: sim.steps(),
                time: sim.time(),
            };
            obs.event(sim, EventKind::Interrupted, &e.to_string());
            return Err(e);
        }
        if let Some(message) = obs.failure() {
            let e = RunError::RecordingFailed {
                step: sim.steps(),
                time: sim.time(),
                message,
            };
            obs.event(sim, EventKind::Unstable, &e.to_string());
            return Err(e);
        }
        let records = schedule.records(sim, max_tau, cap);
        if let Err(e) = sim.advance(max_tau, records) {
            obs.event(sim, EventKind::Unstable, &e.to_string());
            return Err(e);
        }
        let record = if records { schedule.record(sim) } else { None };
        obs.step(sim, record.as_ref());
        schedule.after(sim, record, obs)?;
    }
    schedule.end(sim, obs);
    obs.event(sim, EventKind::Finished, &format!("{} steps", sim.steps()));
    Ok(())
}

/// SIGTERM, SIGINT, ... by number (Linux numbering).
fn signal_name(signal: usize) -> String {
    match signal {
        1 => "SIGHUP".into(),
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}
