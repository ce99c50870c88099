//! Running a scene to its end (end time, step cap or steady state) and summarising it.

pub mod bench;
pub mod diffusion;
mod engine;
mod flow;
pub mod prerun;
pub mod recorder;
pub mod session;
mod snapshots;

use crate::data::{Diagnostics, RunSummary};
use crate::solver::Simulation;

pub use diffusion::run_diffusion;
pub use engine::{drive, request_stop, stop_flag, Observer, Quiet, Schedule, Solver};
pub use flow::{run, run_from, Resumed, RunOutcome};

/// Fewer particles across the narrowest throat than a few-percent permeability needs.
pub fn resolution_warning(s: &crate::Resolved) -> Option<String> {
    let across = s.throat / s.dx;
    (!s.is_channel() && across < 8.0).then(|| {
        format!("under-resolved pore throat: {across:.1} particles across the narrowest gap ({:.3e} m); below ~8 the permeability errs by several percent and more (the report recommends 15-20): raise resolution.across", s.throat)
    })
}

/// Particles across a pixel medium's critical throat below which `run` warns (as the report
/// recommends for the arrays; fewer than 5 are refused when the scene resolves).
pub const THROAT_ACROSS_WARN: f64 = 15.0;

/// What a run says of its pixel medium: the cell mirrored, closed pores filled, islands dropped,
/// a critical throat spanned by fewer than 15 particles.
pub fn medium_notes(s: &crate::Resolved) -> Vec<String> {
    let Some(m) = s.medium.as_ref() else {
        return vec![];
    };
    let r = &m.report;
    let mut notes = vec![];
    if r.mirrored {
        notes.push(format!("the cell is the picture mirrored in x and y ({} x {} pixels): results are the mirrored medium's, whose axes are its principal ones by symmetry", r.width_px, r.height_px));
    }
    if r.isolated_pores > 0 {
        notes.push(format!(
            "{} closed pores ({:.3e} m^2, {:.2}% of the cell) reach no other cell: filled with solid, they count in the nominal porosity {:.4} but not in the connected {:.4}",
            r.isolated_pores,
            r.isolated_pore_area,
            100.0 * r.isolated_pore_area / s.cell_area(),
            r.nominal_porosity,
            r.effective_porosity
        ));
    }
    if r.islands_dropped > 0 {
        notes.push(format!(
            "{} solid islands smaller than a particle ({:.3e} m^2 in all) were dropped (made pore)",
            r.islands_dropped, r.islands_area
        ));
    }
    let across = s.throat / s.dx;
    if across < THROAT_ACROSS_WARN {
        notes.push(format!("the critical throat ({:.3e} m) is spanned by {across:.1} particles, fewer than the {THROAT_ACROSS_WARN} a 1-2% permeability needs: raise resolution.across (with resolution.length = \"throat\")", s.throat));
    }
    notes
}

/// A cell-problem run that ended before its flow was steady.
pub const NO_CELL_PROBLEM: &str = "no cell problem was solved: the flow did not pass the steady-state test (time.steady_tol over time.steady_window) before the run ended; raise time.end or time.max_steps, or loosen time.steady_tol";

/// Grid Peclet number max |u| dx / d0 above which a cell problem's coefficients are
/// resolution-limited (the section 5.7 cell at 30 and 54 across agree within 1% up to 24 and
/// 5% at 56, docs/numerics.md) and above which the central scheme is not to be trusted (at 130
/// they differ by 50%; at 300 D_L comes out negative).
pub const GRID_PECLET_LIMITED: f64 = 20.0;
pub const GRID_PECLET_UNRELIABLE: f64 = 100.0;

/// A cell problem whose concentration boundary layers are thinner than the particle spacing.
pub fn grid_peclet_warning(grid_peclet: f64) -> Option<String> {
    if grid_peclet > GRID_PECLET_UNRELIABLE {
        Some(format!("UNRELIABLE: grid Peclet number max |u| dx / d0 = {grid_peclet:.1} > {GRID_PECLET_UNRELIABLE}: the concentration boundary layers are far thinner than the particle spacing and the dispersion coefficients can be wrong by tens of percent or of the wrong sign; raise resolution.across (or d0), or use numerics.cell_advection = \"positive\" for a bounded but over-diffusive value"))
    } else if grid_peclet > GRID_PECLET_LIMITED {
        Some(format!("grid Peclet number max |u| dx / d0 = {grid_peclet:.1} > {GRID_PECLET_LIMITED}: the concentration boundary layers are a few particle spacings thin and the dispersion coefficients are resolution-limited (several percent); check with a second resolution.across"))
    } else {
        None
    }
}

/// What makes a finished flow run noisy rather than clean, from its last record: density
/// variation above the lambda of eq 3.21 (pressure errors, section 3.2.1) and particle
/// velocity noise (section 3.2.6). `study stability` classifies with the same tests.
pub fn quality_warnings(s: &crate::Resolved, d: &Diagnostics) -> Vec<String> {
    let mut w = vec![];
    if d.max_density_deviation > s.lambda {
        w.push(format!(
            "density varies by {:.2}%, more than the lambda = {:.1}% the sound speed was chosen for (eq 3.21): pressures carry errors of that order; likely cause: sound speed c = {:.3e} m/s below eq 3.20, or numerics.eos = {:?} (eq 3.18 keeps density and pressure errors proportional)",
            100.0 * d.max_density_deviation,
            100.0 * s.lambda,
            s.c,
            s.numerics.eos
        ));
    }
    if d.min_separation < 0.1 {
        w.push(format!(
            "particles pairing: two fluid particles are {:.3} dx apart; likely cause: kernel {} (pairing instability of low-order splines, section 3.2.6) or negative pressure (section 3.2.1)",
            d.min_separation,
            s.kernel.name()
        ));
    }
    // (noise is judged once the start-up sound waves have had a viscous time of the pore
    // to decay)
    if d.velocity_noise > s.numerics.max_velocity_noise && d.time >= s.throat * s.throat / s.nu {
        w.push(format!(
            "particle velocity noise {:.1}% of u_max exceeds numerics.max_velocity_noise = {:.1}%; likely cause: kernel {} (low-order splines are noisy at low Re, section 3.2.6: use the quintic)",
            100.0 * d.velocity_noise,
            100.0 * s.numerics.max_velocity_noise,
            s.kernel.name()
        ));
    }
    w
}

pub fn summarise(sim: &Simulation, outcome: &RunOutcome) -> RunSummary {
    let d = crate::analysis::flow_record(&outcome.history, outcome.steady_time)
        .cloned()
        .unwrap_or_else(|| sim.diagnostics());
    let mut s = crate::analysis::flow_summary(
        &sim.scene.flow_setup(),
        (sim.particles.n_fluid, sim.particles.n_boundary()),
        &d,
        outcome.steady_time,
        sim.profile_error(),
    );
    // the flow results are the steady state's; the run's extent is its last record's
    if let Some(last) = outcome.history.last() {
        (s.steps, s.time) = (last.step, last.time);
    }
    crate::analysis::add_plume_results(&mut s, &outcome.history, &sim.scene.flow_setup());
    s.notes.extend(medium_notes(&sim.scene));
    if sim
        .scene
        .transport
        .as_ref()
        .is_some_and(|t| t.problem == crate::data::TransportProblem::Cell)
        && sim.cell.is_none()
    {
        s.notes.push(NO_CELL_PROBLEM.into());
    }
    if let Some(c) = cell_dispersion(sim) {
        let only = sim
            .scene
            .transport
            .as_ref()
            .is_some_and(|t| t.problem == crate::data::TransportProblem::Cell);
        if only {
            s.d_l = Some(c.d_l);
            s.d_t = Some(c.d_t);
            s.dispersion_tensor = Some(c.dispersion_tensor);
            if sim.scene.is_channel() {
                s.notes.push("a channel: D_T is the coefficient along the plates normal to the flow, d0 (Taylor-Aris; nothing varies along it); across the gap the plates bound the spread, and the tensor's yy, 0, says so".into());
            }
        } else if let Some(d_l) = s.d_l {
            s.notes.push(format!(
                "the plume's D_L over its last half is {:+.2}% from the cell problem's long-time value {:.4e} m^2/s ({:.4} d0); `analyze dispersion` shows the running coefficient's approach",
                100.0 * (d_l / c.d_l - 1.0),
                c.d_l,
                c.d_l_over_d0
            ));
        }
        if let Some(w) = grid_peclet_warning(c.grid_peclet) {
            s.notes.push(w);
        }
        if c.d_l <= 0.0 || c.d_t <= 0.0 {
            s.notes.push(format!("not physical: the cell problem gives D_L = {:.4e}, D_T = {:.4e} m^2/s (a long-time coefficient is positive); the discretisation failed at this grid Peclet number ({:.1})", c.d_l, c.d_t, c.grid_peclet));
        }
        s.cell_problem = Some(c);
    }
    s.wall_seconds = outcome.wall_seconds;
    s
}

/// The long-time dispersion of a run that solved its cell problem.
pub fn cell_dispersion(sim: &Simulation) -> Option<crate::data::CellDispersion> {
    let out = sim.cell.as_deref()?;
    let setup = sim.scene.flow_setup();
    let l = setup.plume.map_or(sim.scene.lx, |p| p.peclet_length);
    Some(cell_dispersion_of(
        &out.solution,
        out.problem.mean_velocity,
        l,
        sim.scene.lx,
        sim.scene.is_channel(),
    ))
}

/// D_L, D_T, their ratios and the Peclet numbers of one cell solution.
pub fn cell_dispersion_of(
    s: &crate::solver::cell::CellSolution,
    mean_velocity: [f64; 2],
    peclet_length: f64,
    lx: f64,
    channel: bool,
) -> crate::data::CellDispersion {
    let e = crate::data::drive_direction(mean_velocity);
    let (d_l, mut d_t) = s.tensor.along_and_across(e);
    if channel {
        d_t = s.d0;
    }
    let v = mean_velocity[0].hypot(mean_velocity[1]);
    crate::data::CellDispersion {
        d0: s.d0,
        dispersion_tensor: s.tensor,
        d_l,
        d_t,
        d_l_over_d0: d_l / s.d0,
        d_t_over_d0: d_t / s.d0,
        mean_velocity,
        peclet: v * peclet_length / s.d0,
        peclet_length,
        peclet_cell: v * if channel { peclet_length } else { lx } / s.d0,
        grid_peclet: s.grid_peclet,
        advection: s.scheme,
        solvability: s.solvability,
        solve_seconds: s.seconds,
    }
}
