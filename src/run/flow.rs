//! The schedule of a flow run (chapter 3): to the end time, the step cap or steady state; with
//! tracers (section 5.1), steady state (or `tracers.at`) tags them and the run goes on for
//! `tracers.duration`; a dispersion run (section 5.2) releases its source at steady state (or
//! `transport.start_at`) and follows the plume for `transport.duration`.

use super::engine::{drive, Observer, Schedule, Solver};
use crate::data::TransportProblem;
use crate::data::{Diagnostics, EventKind};
use crate::error::RunError;
use crate::scene::{CarrierFlow, Physics, Solute, TagWhen, TracerSpec};
use crate::solver::Simulation;

impl Solver for Simulation {
    type Record = Diagnostics;
    fn scene(&self) -> &crate::Resolved {
        &self.scene
    }
    fn time(&self) -> f64 {
        self.time
    }
    fn steps(&self) -> u64 {
        self.step
    }
    fn advance(&mut self, max_tau: f64, record: bool) -> Result<(), RunError> {
        // the step that records computes the drag for its record
        self.step(max_tau, record)
    }
}

/// What a finished run hands back.
pub struct RunOutcome {
    pub history: Vec<Diagnostics>,
    pub steady_time: Option<f64>,
    pub wall_seconds: f64,
}

/// Where a resumed run picks up: the diagnostics recorded up to its snapshot (for the
/// steady-state test) and when steady state was found.
pub struct Resumed {
    pub history: Vec<Diagnostics>,
    pub steady_time: Option<f64>,
}

/// Runs until the end time, the step cap, or steady state (when the scene asks for it). With
/// tracers, steady state (or `tracers.at`) tags them and the run goes on for `tracers.duration`.
pub fn run(
    sim: &mut Simulation,
    max_steps: Option<u64>,
    observer: &mut dyn Observer<Simulation>,
) -> Result<RunOutcome, RunError> {
    run_from(sim, max_steps, observer, None)
}

/// [`run`], or its continuation from a restored snapshot (`resumed`).
pub fn run_from(
    sim: &mut Simulation,
    max_steps: Option<u64>,
    observer: &mut dyn Observer<Simulation>,
    resumed: Option<Resumed>,
) -> Result<RunOutcome, RunError> {
    let start = std::time::Instant::now();
    let mut schedule = FlowSchedule {
        tracers: sim.scene.file.tracers.clone(),
        dispersion: sim
            .scene
            .transport
            .clone()
            .filter(|_| sim.scene.physics == Physics::Dispersion),
        every: sim.scene.diagnostics_every as u64,
        history: vec![],
        steady_time: None,
        resumed,
    };
    drive(sim, &mut schedule, max_steps, observer)?;
    Ok(RunOutcome {
        history: schedule.history,
        steady_time: schedule.steady_time,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

struct FlowSchedule {
    tracers: Option<TracerSpec>,
    /// The concentration of a dispersion run.
    dispersion: Option<Solute>,
    /// Steps between records.
    every: u64,
    history: Vec<Diagnostics>,
    steady_time: Option<f64>,
    resumed: Option<Resumed>,
}

impl FlowSchedule {
    /// Freezes the flow when the scene carries tracers or concentration through it frozen.
    fn freeze(sim: &mut Simulation, obs: &mut dyn Observer<Simulation>) {
        if sim.scene.numerics.transport_flow == CarrierFlow::Frozen && sim.frozen.is_none() {
            sim.freeze();
            let (u, g) = sim
                .frozen
                .as_ref()
                .map_or((0.0, 0.0), |f| (f.u_max, f.grad_max));
            obs.event(sim, EventKind::FlowFrozen, &format!("the velocity field is held as it is (u_max = {u:.4e} m/s, max |grad u| = {g:.4e} 1/s); carriers move through it with tau <= {} / max |grad u|", sim.scene.numerics.advection_coeff));
        }
    }

    fn tag(sim: &mut Simulation, obs: &mut dyn Observer<Simulation>, spec: &TracerSpec) {
        Self::freeze(sim, obs);
        let n = sim.tag_tracers(spec);
        obs.event(
            sim,
            EventKind::TracersTagged,
            &format!(
                "{n} tracers, followed for {} s",
                crate::data::short_number(spec.duration)
            ),
        );
    }

    fn release(sim: &mut Simulation, obs: &mut dyn Observer<Simulation>) -> Result<(), RunError> {
        if sim
            .scene
            .transport
            .as_ref()
            .is_some_and(|t| t.problem == TransportProblem::Cell)
        {
            return Self::solve_cell(sim, obs, true);
        }
        // the plume's asymptote, in the flow it is released into
        if sim.scene.transport.as_ref().is_some_and(|t| t.cell_problem) {
            Self::solve_cell(sim, obs, false)?;
        }
        Self::freeze(sim, obs);
        let m0 = sim.release_source();
        let t = sim.scene.transport.as_ref().unwrap();
        obs.event(
            sim,
            EventKind::SourceReleased,
            &format!(
                "solute {m0:.4e}, followed for {} s over {} x {} cells",
                crate::data::short_number(t.duration),
                t.cells[0],
                t.cells[1]
            ),
        );
        Ok(())
    }

    /// The cell problem in the steady flow: the whole job (`fatal`: a failure ends the run) or
    /// a plume's asymptote (a failure is a warning).
    fn solve_cell(
        sim: &mut Simulation,
        obs: &mut dyn Observer<Simulation>,
        fatal: bool,
    ) -> Result<(), RunError> {
        let out = match sim.solve_cell_problem() {
            Ok(out) => out,
            Err(e) if fatal => {
                obs.event(sim, EventKind::Unstable, &e.to_string());
                return Err(e);
            }
            Err(e) => {
                obs.event(
                    sim,
                    EventKind::Warning,
                    &format!("{e}; the plume goes on without its asymptote"),
                );
                return Ok(());
            }
        };
        let (carriers, scheme) = (out.problem.len(), out.solution.scheme);
        // the numbers the run's summary prints (a channel's D_T included)
        let Some(c) = super::cell_dispersion(sim) else {
            return Ok(());
        };
        let message = format!(
            "D_L = {:.4e}, D_T = {:.4e} m^2/s ({:.4} and {:.4} d0) on {carriers} carriers, {} advection, {:.2} s",
            c.d_l,
            c.d_t,
            c.d_l_over_d0,
            c.d_t_over_d0,
            scheme.name(),
            c.solve_seconds
        );
        obs.event(sim, EventKind::CellSolved, &message);
        if let Some(w) = super::grid_peclet_warning(c.grid_peclet) {
            obs.event(sim, EventKind::Warning, &w);
        }
        Ok(())
    }

    /// The steady Stokes solve in place of time stepping (`numerics.flow_solver = "steady"`).
    fn solve_steady(
        sim: &mut Simulation,
        obs: &mut dyn Observer<Simulation>,
    ) -> Result<(), RunError> {
        let both = sim.scene.tensor && sim.steady_preset.is_none();
        let preset = sim.steady_preset.is_some();
        match sim.solve_steady(both) {
            Ok(st) => {
                let message = if preset {
                    "steady Stokes field installed: solved with the first load (one factorisation for both)".to_string()
                } else {
                    format!(
                        "steady Stokes solve of {} fluid particles{}: assembly {:.2} s, Cholesky factor {:.2} s, {} pressure iterations to relative residual {:.1e} in {:.2} s",
                        st.fluid_particles,
                        if both { ", both loads" } else { "" },
                        st.assemble_seconds,
                        st.factor_seconds,
                        st.iterations,
                        st.residual,
                        st.solve_seconds
                    )
                };
                obs.event(sim, EventKind::Steady, &message);
                Ok(())
            }
            Err(e) => {
                obs.event(sim, EventKind::Unstable, &e.to_string());
                Err(e)
            }
        }
    }

    /// Tracers still to be tagged at a given time.
    fn tag_at(&self, sim: &Simulation) -> Option<&TracerSpec> {
        self.tracers
            .as_ref()
            .filter(|t| t.when == TagWhen::Time && sim.tag_time.is_none())
    }

    /// A source still to be released at a given time.
    fn release_at(&self, sim: &Simulation) -> Option<f64> {
        self.dispersion
            .as_ref()
            .and_then(|t| t.start_at)
            .filter(|_| sim.dispersal.is_none())
    }

    /// The time left before the next event of the schedule (end, tagging, release).
    fn remaining(&self, sim: &Simulation) -> Option<f64> {
        // the end: the scene's end time, or the end of the tracer or plume phase
        let end = match (
            &self.tracers,
            sim.tag_time,
            &self.dispersion,
            sim.dispersal.as_ref(),
        ) {
            (Some(t), Some(t0), _, _) => Some(
                sim.scene
                    .end_time
                    .map_or(t0 + t.duration, |e| e.min(t0 + t.duration)),
            ),
            (_, _, Some(t), Some(d)) => {
                Some(sim.scene.end_time.map_or(d.released_at + t.duration, |e| {
                    e.min(d.released_at + t.duration)
                }))
            }
            _ => sim.scene.end_time,
        };
        if end.is_some_and(|e| sim.time >= e * (1.0 - 1e-12)) {
            return None;
        }
        let mut remaining = end.map(|e| e - sim.time).unwrap_or(f64::INFINITY);
        if let Some(t) = self.tag_at(sim) {
            remaining = remaining.min(t.at.unwrap_or(0.0) - sim.time);
        }
        if let Some(at) = self.release_at(sim) {
            remaining = remaining.min(at - sim.time);
        }
        Some(remaining)
    }
}

impl Schedule<Simulation> for FlowSchedule {
    fn begin(
        &mut self,
        sim: &mut Simulation,
        obs: &mut dyn Observer<Simulation>,
    ) -> Result<(), RunError> {
        match self.resumed.take() {
            Some(r) => {
                obs.event(
                    sim,
                    EventKind::Resumed,
                    &format!("resumed at step {}", sim.step),
                );
                self.history = r.history;
                self.steady_time = r.steady_time;
            }
            None => {
                let first = sim.diagnostics();
                obs.event(
                    sim,
                    EventKind::Started,
                    &format!("{} particles", sim.particles.len()),
                );
                if let Some(w) = super::resolution_warning(&sim.scene) {
                    obs.event(sim, EventKind::Warning, &w);
                }
                for note in super::medium_notes(&sim.scene) {
                    obs.event(sim, EventKind::Warning, &note);
                }
                obs.step(sim, Some(&first));
                self.history = vec![first];
                if sim.scene.numerics.flow_solver == crate::scene::FlowSolver::Steady {
                    Self::solve_steady(sim, obs)?;
                    let d = sim.diagnostics();
                    obs.step(sim, Some(&d));
                    self.history.push(d);
                    self.steady_time = Some(sim.time);
                }
            }
        }
        if sim.tag_time.is_none() {
            if let Some(spec) = self
                .tracers
                .clone()
                .filter(|t| t.when == TagWhen::Time && t.at == Some(0.0))
            {
                Self::tag(sim, obs, &spec);
            }
            // a snapshot taken between the steady-state test and the tagging it triggers
            if let Some(spec) = self
                .tracers
                .clone()
                .filter(|t| t.when == TagWhen::Steady && self.steady_time.is_some())
            {
                Self::tag(sim, obs, &spec);
            }
        }
        if self
            .dispersion
            .as_ref()
            .is_some_and(|t| t.start_at == Some(0.0))
            && sim.dispersal.is_none()
        {
            Self::release(sim, obs)?;
        }
        Ok(())
    }

    fn next(
        &mut self,
        sim: &mut Simulation,
        cap: Option<u64>,
        _obs: &mut dyn Observer<Simulation>,
    ) -> Result<Option<f64>, RunError> {
        // a flow-only run ends at steady state (a resumed one may already be there)
        if self.steady_time.is_some() && self.tracers.is_none() && self.dispersion.is_none() {
            return Ok(None);
        }
        // a cell problem ends the run once solved
        if sim.cell.is_some()
            && sim.dispersal.is_none()
            && self
                .dispersion
                .as_ref()
                .is_some_and(|t| t.problem == TransportProblem::Cell)
        {
            return Ok(None);
        }
        if cap.is_some_and(|c| sim.step >= c) {
            return Ok(None);
        }
        Ok(self.remaining(sim))
    }

    fn records(&self, sim: &Simulation, max_tau: f64, cap: Option<u64>) -> bool {
        // the last step also records
        let last = cap == Some(sim.step + 1) || max_tau <= sim.stable_time_step();
        last || (sim.step + 1).is_multiple_of(self.every)
    }

    fn record(&mut self, sim: &mut Simulation) -> Option<Diagnostics> {
        Some(sim.diagnostics())
    }

    fn after(
        &mut self,
        sim: &mut Simulation,
        d: Option<Diagnostics>,
        obs: &mut dyn Observer<Simulation>,
    ) -> Result<(), RunError> {
        if let Some(t) = self.tag_at(sim).cloned() {
            if sim.time >= t.at.unwrap_or(0.0) * (1.0 - 1e-12) {
                Self::tag(sim, obs, &t);
            }
        }
        if let Some(at) = self.release_at(sim) {
            if sim.time >= at * (1.0 - 1e-12) {
                Self::release(sim, obs)?;
            }
        }
        if let Some(plume) = d.as_ref().and_then(|d| d.plume) {
            // the domain is periodic: stop before the plume meets its own image
            if plume.edge_share > crate::solver::PLUME_EDGE_SHARE {
                let t = self.dispersion.as_ref().unwrap();
                let e = RunError::PlumeAtEdge {
                    step: sim.step,
                    time: sim.time,
                    share: 100.0 * plume.edge_share,
                    cells: [t.cells[0] as usize, t.cells[1] as usize],
                };
                obs.event(sim, EventKind::Unstable, &e.to_string());
                return Err(e);
            }
        }
        if let Some(d) = d {
            self.history.push(d);
            if self.steady_time.is_none() {
                if let Some(tol) = sim.scene.steady_tol {
                    if crate::analysis::is_steady(
                        &self.history,
                        sim.drive_direction(),
                        sim.scene.steady_window,
                        tol,
                    ) {
                        self.steady_time = Some(sim.time);
                        obs.event(
                            sim,
                            EventKind::Steady,
                            &format!(
                                "the Darcy velocity changed by less than {tol} over the last {} s",
                                crate::data::short_number(sim.scene.steady_window)
                            ),
                        );
                        if let Some(t) = self.tracers.clone().filter(|t| t.when == TagWhen::Steady)
                        {
                            Self::tag(sim, obs, &t);
                        }
                        if self
                            .dispersion
                            .as_ref()
                            .is_some_and(|t| t.start_at.is_none())
                            && sim.dispersal.is_none()
                        {
                            Self::release(sim, obs)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn end(&mut self, sim: &mut Simulation, obs: &mut dyn Observer<Simulation>) {
        if self
            .dispersion
            .as_ref()
            .is_some_and(|t| t.problem == TransportProblem::Cell)
            && sim.cell.is_none()
        {
            obs.event(sim, EventKind::Warning, super::NO_CELL_PROBLEM);
        }
        if let Some(last) = self.history.last() {
            for w in super::quality_warnings(&sim.scene, last) {
                obs.event(sim, EventKind::Warning, &w);
            }
        }
    }
}
