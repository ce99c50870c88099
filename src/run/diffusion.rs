//! The schedule of a diffusion run (chapter 4): the steady state of a diffusivity problem
//! (by time stepping or the direct solve), or the comparison times of a slab or disk source.

use super::engine::{drive, Observer, Schedule, Solver};
use crate::data::{
    DiffusionDiagnostics, DiffusionSummary, EventKind, SolveMethod, TransportProblem,
};
use crate::error::RunError;
use crate::solver::DiffusionSim;

impl<const D: usize> Solver for DiffusionSim<D> {
    type Record = DiffusionDiagnostics;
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
        self.step(max_tau);
        // stability is checked where the run records
        if record {
            self.check()?;
        }
        Ok(())
    }
}

/// Runs the scene's problem to its end: the steady state (by time stepping or the direct
/// solve) for a diffusivity problem, the comparison times for a slab or disk.
pub fn run_diffusion<const D: usize>(
    sim: &mut DiffusionSim<D>,
    max_steps: Option<u64>,
    obs: &mut dyn Observer<DiffusionSim<D>>,
) -> Result<DiffusionSummary, RunError> {
    let start = std::time::Instant::now();
    let tr = sim.transport.clone();
    let mut schedule = DiffusionSchedule {
        every: sim.scene.diagnostics_every as u64,
        problem: tr.problem,
        method: tr.method,
        compare_times: tr.compare_times.clone(),
        next_compare: 0,
        history: vec![],
        converged: false,
        iterations: None,
    };
    drive(sim, &mut schedule, max_steps, obs)?;
    let d_star = (tr.problem == TransportProblem::Diffusivity).then(|| sim.d_star());
    let frame = d_star.map(|d| d.principal_frame());
    let records = crate::analysis::diffusion_records(&schedule.history, tr.d0);
    let p = &sim.particles;
    let represented: f64 = sim.volume[..p.n_fluid].iter().sum::<f64>() / sim.scene.cell_area();
    Ok(DiffusionSummary {
        scene: sim.scene.name.clone(),
        physics: "diffusion",
        problem: tr.problem,
        method: tr.method,
        particles: crate::data::ParticleCounts {
            fluid: p.n_fluid,
            boundary: p.n_boundary(),
        },
        carriers: sim.n_active,
        steps: sim.step,
        time: sim.time,
        wall_seconds: start.elapsed().as_secs_f64(),
        d0: tr.d0,
        beta: tr.beta,
        principal: frame.as_ref().map(|f| f.values.clone()),
        axes: frame.as_ref().and_then(|f| f.axes.clone()),
        theta_deg: frame.as_ref().and_then(|f| f.theta_deg),
        formation_factor: d_star
            .filter(|_| !tr.composite())
            .map(|d| crate::data::formation_factor(&d, sim.scene.nominal_porosity)),
        diffusive_tortuosity: d_star
            .filter(|_| !tr.composite())
            .map(|d| crate::data::diffusive_tortuosity(&d)),
        d_star,
        d_star_estimator: d_star.map(|_| {
            if sim.d_star_is_flux() {
                "flux"
            } else {
                "gradient"
            }
        }),
        d_star_gradient: (tr.problem == TransportProblem::Diffusivity)
            .then(|| sim.d_star_gradient()),
        d_star_flux: (tr.problem == TransportProblem::Diffusivity).then(|| sim.d_star_flux()),
        converged: schedule.converged,
        iterations: schedule.iterations,
        m0_change: records.m0_change,
        moments: records.moments,
        max_profile_error: records.max_profile_error,
        profile_checks: records.profile_checks,
        porosity: crate::data::Porosity {
            nominal: sim.scene.nominal_porosity,
            represented,
        },
        dx: sim.scene.dx,
        h: sim.scene.h,
        kernel: sim.scene.kernel.name().to_string(),
        medium: sim.scene.medium.as_ref().map(|m| m.report.clone()),
        recording: None,
    })
}

struct DiffusionSchedule {
    every: u64,
    problem: TransportProblem,
    method: SolveMethod,
    compare_times: Vec<f64>,
    /// Index of the next comparison time (slab, disk).
    next_compare: usize,
    history: Vec<DiffusionDiagnostics>,
    converged: bool,
    iterations: Option<Vec<usize>>,
}

impl DiffusionSchedule {
    fn compare_time(&self) -> Option<f64> {
        self.compare_times.get(self.next_compare).copied()
    }
}

impl<const D: usize> Schedule<DiffusionSim<D>> for DiffusionSchedule {
    fn begin(
        &mut self,
        sim: &mut DiffusionSim<D>,
        obs: &mut dyn Observer<DiffusionSim<D>>,
    ) -> Result<(), RunError> {
        let first = sim.diagnostics(false);
        obs.event(
            sim,
            EventKind::Started,
            &format!("{} carriers of concentration", sim.n_active),
        );
        obs.step(sim, Some(&first));
        self.history.push(first);
        Ok(())
    }

    fn next(
        &mut self,
        sim: &mut DiffusionSim<D>,
        cap: Option<u64>,
        obs: &mut dyn Observer<DiffusionSim<D>>,
    ) -> Result<Option<f64>, RunError> {
        let capped = cap.is_some_and(|c| sim.step >= c);
        match (self.problem, self.method) {
            // (a cell problem is a dispersion scene's; the scene layer refuses it here)
            (TransportProblem::Diffusivity | TransportProblem::Cell, SolveMethod::Direct) => {
                if self.iterations.is_none() {
                    // the steady state in one solve, recorded as one step of the run
                    let status = obs.status();
                    self.iterations =
                        Some(sim.solve_steady(1e-12, 20 * sim.n_active + 1000, &status));
                    self.converged = true;
                    let d = sim.diagnostics(false);
                    obs.step(sim, Some(&d));
                    self.history.push(d);
                }
                Ok(None)
            }
            (TransportProblem::Diffusivity | TransportProblem::Cell, SolveMethod::Time) => {
                let end = sim.scene.end_time;
                if self.converged || end.is_some_and(|e| sim.time >= e * (1.0 - 1e-12)) || capped {
                    return Ok(None);
                }
                Ok(Some(end.map_or(f64::INFINITY, |e| e - sim.time)))
            }
            (TransportProblem::Slab | TransportProblem::Disk, _) => loop {
                let Some(t) = self.compare_time() else {
                    self.converged = true;
                    return Ok(None);
                };
                if sim.time < t * (1.0 - 1e-12) && cap.is_none_or(|c| sim.step < c) {
                    return Ok(Some(t - sim.time));
                }
                // at a comparison time (or stopped short of it): compare with the exact solution
                let d = sim.diagnostics(true);
                obs.step(sim, Some(&d));
                self.history.push(d);
                self.next_compare += 1;
            },
        }
    }

    fn records(&self, sim: &DiffusionSim<D>, _max_tau: f64, _cap: Option<u64>) -> bool {
        (sim.step + 1).is_multiple_of(self.every)
    }

    fn record(&mut self, sim: &mut DiffusionSim<D>) -> Option<DiffusionDiagnostics> {
        // a slab or disk records between its comparison times, not at one (that record compares)
        match self
            .compare_time()
            .filter(|_| self.problem != TransportProblem::Diffusivity)
        {
            Some(t) if sim.time >= t * (1.0 - 1e-12) => None,
            _ => Some(sim.diagnostics(false)),
        }
    }

    fn after(
        &mut self,
        sim: &mut DiffusionSim<D>,
        d: Option<DiffusionDiagnostics>,
        obs: &mut dyn Observer<DiffusionSim<D>>,
    ) -> Result<(), RunError> {
        let Some(d) = d else { return Ok(()) };
        if self.problem == TransportProblem::Diffusivity {
            let window = sim.scene.steady_window;
            let now = d.d_star.unwrap();
            let old = self
                .history
                .iter()
                .rev()
                .find(|o| o.time <= d.time - window)
                .and_then(|o| o.d_star);
            self.history.push(d);
            if let (Some(tol), Some(old)) = (sim.scene.steady_tol, old) {
                if DiffusionSim::<D>::converged(&old, &now, tol) {
                    self.converged = true;
                    obs.event(
                        sim,
                        EventKind::Steady,
                        &format!(
                            "d* changed by less than {tol} over the last {} s",
                            crate::data::short_number(window)
                        ),
                    );
                }
            }
            return Ok(());
        }
        self.history.push(d);
        // the domain is periodic: stop before the plume meets its own image
        let share = sim.edge_share();
        if share > crate::solver::PLUME_EDGE_SHARE {
            let e = RunError::PlumeAtEdge {
                step: sim.step,
                time: sim.time,
                share: 100.0 * share,
                cells: sim.cells,
            };
            obs.event(sim, EventKind::Unstable, &e.to_string());
            return Err(e);
        }
        Ok(())
    }

    fn end(&mut self, sim: &mut DiffusionSim<D>, obs: &mut dyn Observer<DiffusionSim<D>>) {
        if self.history.len() < 2 || self.history.last().is_some_and(|d| d.step != sim.step) {
            let d = sim.diagnostics(false);
            obs.step(sim, Some(&d));
            // the records kept are the records written: the summary is their function
            self.history.push(d);
        }
    }
}
