//! The sound speed refined by a low-resolution pre-run (eq 3.22).
//!
//! Eq 3.20 sizes c^2 by the largest of U^2 / lambda, nu U / (L lambda) and F L / lambda with
//! guessed scales. The report then runs the problem once at low resolution, measures the
//! distance Delta L along the body force between the fluid's densest and lightest particles,
//! and replaces the third term by rho0 F Delta L / Delta rho = F Delta L / lambda (eq 3.22).
//! We also take U from the pre-run (its largest fluid speed) instead of the Poiseuille guess
//! of eq 3.20, since the pre-run measures it anyway.

use crate::data::SoundSpeedSource;
use crate::run::{run, Quiet};
use crate::{Resolved, RunError, Simulation};

/// The scene with its sound speed refined by eq 3.22 when it asks for a pre-run
/// (`fluid.prerun_across`), else unchanged.
pub fn refine_sound_speed(mut scene: Resolved) -> Result<Resolved, RunError> {
    let (Some(across), Some(low)) = (scene.prerun_across, scene.prerun()) else {
        return Ok(scene);
    };
    // (validated when the scene was resolved, so this does not fail in practice)
    let low = low.map_err(|e| RunError::Unstable {
        step: 0,
        time: 0.0,
        diagnostic: format!("pre-run at {across} across: {e}"),
        cause: "fluid.prerun_across".into(),
    })?;
    let c_eq_3_20 = low.c;
    let mut sim = Simulation::new(low);
    let outcome = run(&mut sim, None, &mut Quiet)?;
    let e = sim.drive_direction();
    let p = &sim.particles;
    let (mut lo, mut hi) = (0, 0);
    for i in 0..p.n_fluid {
        if p.rho[i] < p.rho[lo] {
            lo = i;
        }
        if p.rho[i] > p.rho[hi] {
            hi = i;
        }
    }
    let (dx, dy) = sim
        .domain
        .delta(p.pos[0][hi] - p.pos[0][lo], p.pos[1][hi] - p.pos[1][lo]);
    let delta_l = (dx * e[0] + dy * e[1]).abs();
    let u_max = outcome.history.last().map_or(0.0, |d| d.u_max);
    let s = &scene;
    let force = s.force[0].hypot(s.force[1]);
    scene.c =
        crate::scene::sound_speed_eq_3_20(u_max, s.nu, s.length_scale, force * delta_l, s.lambda);
    scene.sound_speed_source = SoundSpeedSource::Eq3_22 {
        across,
        u_max,
        delta_l,
        c_eq_3_20,
    };
    Ok(scene)
}
