//! Three dimensions through the one run engine: periodic arrays of spheres stepped by the
//! explicit run of chapter 3, against Zick & Homsy (1982).

use poresph::geometry::{place_sphere_array, Sphere, SphereArraySpec};
use poresph::neighbors::Domain;
use poresph::Simulation;
use std::f64::consts::PI;

/// What one explicit run of a simple cubic array gave.
struct SphereRun {
    /// Zick & Homsy's K = F / (6 pi mu a U), F the drag per sphere, U the Darcy velocity.
    k_drag: f64,
    /// The Darcy velocity across the drive over its component along it.
    cross: f64,
    /// Relative change of U over the last tenth of the run.
    drift: f64,
}

/// A simple cubic array of solid fraction `c`, `n` particles across the cell, h = `h_over_dx`
/// dx, driven along x by the body force g and stepped to `t_end`. The drive stands for the
/// mean pressure gradient rho g over the whole cell, so the drag per sphere is rho g L^3 and
/// K = g L^3 / (6 pi nu a U).
fn simple_cubic(c: f64, n: u32, h_over_dx: f64, t_end: f64) -> SphereRun {
    let l = 1.2e-3;
    let g = 0.005;
    let scene = poresph::load_scene(
        "square-lattice",
        &[
            // (the plane scene carries the fluid and the numerics; its own cylinder is not used,
            // thin enough that the plane's throat rule passes)
            "geometry.porosity=0.97".into(),
            format!("resolution.dx={}", l / n as f64),
            format!("resolution.h_over_dx={h_over_dx}"),
            format!("drive.force={g}"),
            // Ma about 0.05 in the throats; the time step then meets the viscous limit
            "fluid.sound_speed=0.02".into(),
            "numerics.flow_solver=\"explicit\"".into(),
        ],
    )
    .unwrap();
    let (dx, nu) = (scene.dx, scene.nu);
    let a = (3.0 * c / (4.0 * PI)).cbrt() * l;
    let spheres = [Sphere {
        centre: [0.5 * l; 3],
        r: a,
    }];
    let placement = place_sphere_array(&SphereArraySpec {
        rho0: scene.rho0,
        dx,
        length: [l; 3],
        spheres: &spheres,
        boundary_depth: 2.0 * scene.support(),
    });
    let domain = Domain {
        length: [l; 3],
        periodic: [true; 3],
    };
    let mut sim = Simulation::<3>::from_placement(scene, placement, domain);
    let volume = l * l * l;
    sim.advance_to(0.9 * t_end).unwrap();
    let u_before = sim.darcy_velocity_over(volume)[0];
    sim.advance_to(t_end).unwrap();
    let u = sim.darcy_velocity_over(volume);
    SphereRun {
        k_drag: g * volume / (6.0 * PI * nu * a * u[0]),
        cross: u[1].abs().max(u[2].abs()) / u[0],
        drift: (u[0] - u_before).abs() / u[0],
    }
}

/// The dilute simple cubic array (c = 0.064, Zick & Homsy's K = 2.810) at 16 particles across
/// the cell (8 across the throat), quintic at h = 1.3 dx, runs stable to steady state and
/// lands near the exact drag (measured 2026-12-18: K = 2.902, +3.3%, U still rising by 1.5e-3
/// over the last tenth of the run; 43 s on two threads).
#[test]
fn a_dilute_simple_cubic_array_has_the_drag_of_zick_and_homsy() {
    let run = simple_cubic(0.064, 16, 1.3, 1.0);
    eprintln!(
        "sc c = 0.064, 16 across: K = {:.4} (Zick & Homsy 2.810, {:+.2}%), cross {:.1e}, drift {:.1e}",
        run.k_drag,
        100.0 * (run.k_drag / 2.810 - 1.0),
        run.cross,
        run.drift
    );
    assert!(run.drift < 2e-3, "not steady: U moved {:.2e}", run.drift);
    assert!(run.cross < 5e-3, "flow across the drive {:.2e}", run.cross);
    assert!(
        (run.k_drag / 2.810 - 1.0).abs() < 0.05,
        "K = {}",
        run.k_drag
    );
}
