//! The steady Stokes solve (`numerics.flow_solver = "steady"`) against converged finite
//! elements, the exact channel profiles, the explicit run, and its own symmetry.

use crate::common;
use common::{json, run_scene};
use poresph::geometry::raster::circle_array;
use poresph::load_scene;
use poresph::scene::media::encode_png;

fn rel(a: f64, b: f64) -> f64 {
    (a - b) / b
}

/// The square array (n = 0.5) as a 1024-pixel picture, in the square-lattice scene's cell.
fn square_picture() -> String {
    let p = std::env::temp_dir().join(format!("poresph-steady-{}-sq05.png", std::process::id()));
    if !p.exists() {
        std::fs::write(&p, encode_png(&circle_array(1024, 0.5, false))).unwrap();
    }
    p.display().to_string()
}

fn picture_sets(path: &str, across: u32, solver: &str) -> Vec<String> {
    vec![
        format!("geometry.image=\"{path}\""),
        format!("geometry.pixel_size={}", 1.2e-3 / 1024.0),
        format!("resolution.across={across}"),
        "drive.force=0.049".into(),
        "fluid.sound_speed=0.045".into(),
        format!("numerics.flow_solver=\"{solver}\""),
    ]
}

fn fem_square(n: f64) -> f64 {
    poresph::exact::fem_cylinder_array_permeability("square", n).unwrap() * 1.2e-3 * 1.2e-3
}

/// The whole tensor through `poresph run` (both loads from one factorisation): within 0.5% of
/// the converged finite-element k at 20 and 28 particles across the throat (measured +0.21 /
/// +0.27% and +0.00 / +0.02%), symmetric, diagonal as the square's symmetry requires.
#[test]
fn steady_tensor_of_the_pictured_square_array_is_within_half_a_percent_of_fem() {
    let path = square_picture();
    let exact = fem_square(0.5);
    for across in [20, 28] {
        let mut args = vec![
            "run".to_string(),
            "image".into(),
            "--no-record".into(),
            "--json".into(),
        ];
        for s in picture_sets(&path, across, "steady") {
            args.push("--set".into());
            args.push(s);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let v = json(&args);
        let t = &v["permeability_tensor"];
        let (xx, yy, xy, yx) = (
            t["xx"].as_f64().unwrap(),
            t["yy"].as_f64().unwrap(),
            t["xy"].as_f64().unwrap(),
            t["yx"].as_f64().unwrap(),
        );
        eprintln!("pictured square, {across} across the throat, steady: k_xx {:+.3}%, k_yy {:+.3}%, k_xy/k_xx {:.1e}, asymmetry {:.1e}", 100.0 * rel(xx, exact), 100.0 * rel(yy, exact), xy / xx, t["asymmetry"].as_f64().unwrap());
        assert!(
            rel(xx, exact).abs() < 0.005 && rel(yy, exact).abs() < 0.005,
            "{across}: {xx:e} {yy:e} vs {exact:e}"
        );
        assert!(
            rel(xx, yy).abs() < 0.002,
            "{across}: the square's k_xx and k_yy differ: {xx:e} {yy:e}"
        );
        assert!(
            xy.abs() < 1e-3 * xx && yx.abs() < 1e-3 * xx,
            "{across}: off-diagonal {xy:e} {yx:e}"
        );
        assert_eq!(v["steps"].as_u64(), Some(1));
    }
}

/// The steady solve and the explicit run on the same particles agree: the explicit run's
/// steady state (particles moved by the flow) and the fixed-particle solve, 20 across the
/// throat of the pictured square array, within 0.5% of each other (measured: steady +0.212%,
/// explicit -0.204% from FEM). Ignored: the explicit run takes about 90 s.
#[test]
#[ignore]
fn steady_solve_agrees_with_the_explicit_run() {
    let path = square_picture();
    let k = |solver: &str| {
        let mut sets = picture_sets(&path, 20, solver);
        sets.push("drive.tensor=false".into());
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let s = run_scene("image", &sets);
        assert!(s.steady, "{solver}: not steady");
        s.permeability.unwrap()
    };
    let (steady, explicit) = (k("steady"), k("explicit"));
    let exact = fem_square(0.5);
    eprintln!("pictured square, 20 across: steady {steady:.5e} ({:+.3}%), explicit {explicit:.5e} ({:+.3}%) vs FEM", 100.0 * rel(steady, exact), 100.0 * rel(explicit, exact));
    assert!(
        rel(steady, explicit).abs() < 0.005,
        "steady {steady:e}, explicit {explicit:e}"
    );
}

/// Plane Poiseuille flow by the steady solve: the t -> infinity profile of eq 3.66 within 0.5%
/// of its peak, and the error falls with resolution.
#[test]
fn steady_poiseuille_profile_is_exact_and_converges() {
    let err = |across: u32| {
        let s = run_scene(
            "poiseuille",
            &[
                &format!("resolution.across={across}"),
                "numerics.flow_solver=\"steady\"",
            ],
        );
        assert!(s.steady);
        s.profile_error.unwrap()
    };
    let (coarse, fine) = (err(20), err(40));
    eprintln!(
        "steady Poiseuille: profile error {:.3}% at 20 across, {:.3}% at 40",
        100.0 * coarse,
        100.0 * fine
    );
    assert!(fine < 0.005, "{fine}");
    assert!(fine < coarse, "{coarse} -> {fine}");
}

/// A steady scene that asks for what only time stepping gives is refused, naming the key.
#[test]
fn steady_solver_refuses_tracers_in_the_live_flow() {
    let e = load_scene(
        "convection-square",
        &["numerics.flow_solver=\"steady\"".into()],
    )
    .expect_err("refused");
    assert!(
        e.to_string().contains("numerics.flow_solver") && e.to_string().contains("frozen"),
        "{e}"
    );
}

/// `numerics.flow_solver = "auto"` (the default) resolves to the steady solve for a picture
/// and for the cell problem, to the explicit run for an analytic array's flow, a channel and
/// tracers in the live flow, and says why.
#[test]
fn the_default_solver_is_chosen_by_what_the_scene_needs() {
    use poresph::scene::FlowSolver;
    for (scene, sets, want) in [
        ("image", vec![], FlowSolver::Steady),
        ("dispersion-tensor-square", vec![], FlowSolver::Steady),
        ("square-lattice", vec![], FlowSolver::Steady),
        ("hexagonal-lattice", vec![], FlowSolver::Steady),
        // inertia: cylinder-re1 runs at Re = 1
        ("cylinder-re1", vec![], FlowSolver::Explicit),
        ("poiseuille", vec![], FlowSolver::Explicit),
        ("convection-square", vec![], FlowSolver::Explicit),
        (
            "convection-square",
            vec!["numerics.transport_flow=\"frozen\"".to_string()],
            FlowSolver::Explicit,
        ),
        (
            "image",
            vec!["numerics.flow_solver=\"explicit\"".to_string()],
            FlowSolver::Explicit,
        ),
    ] {
        let s = load_scene(scene, &sets).unwrap();
        assert_eq!(s.numerics.flow_solver, want, "{scene} {sets:?}");
        assert!(!s.flow_solver_why.is_empty(), "{scene}");
    }
}

/// Tracers in the frozen flow ride the steady solve's field as they ride the explicit run's
/// (convection-square at its 54 across): measured v_s +0.31%, n_eff +0.004%, T -0.06%.
#[test]
fn frozen_tracers_ride_the_steady_field_as_they_ride_the_explicit_one() {
    let run = |solver: &str| {
        // (the tracers' results come from their recording)
        let rec = std::env::temp_dir().join(format!(
            "poresph-steady-{}-tracers-{solver}.mcap",
            std::process::id()
        ));
        let out = json(&[
            "run",
            "convection-square",
            "--set",
            "numerics.transport_flow=\"frozen\"",
            "--set",
            "tracers.duration=20",
            "--set",
            &format!("numerics.flow_solver=\"{solver}\""),
            "--out",
            rec.to_str().unwrap(),
            "--json",
        ]);
        let _ = std::fs::remove_file(&rec);
        out
    };
    let (e, s) = (run("explicit"), run("steady"));
    let f = |j: &serde_json::Value, k: &str| j[k].as_f64().unwrap_or(f64::NAN);
    let v = |j: &serde_json::Value| j["seepage_velocity"]["L"].as_f64().unwrap_or(f64::NAN);
    eprintln!(
        "frozen tracers, steady against explicit: v_s {:+.3}%, n_eff {:+.3}%, T {:+.3}%",
        100.0 * rel(v(&s), v(&e)),
        100.0 * rel(f(&s, "effective_porosity"), f(&e, "effective_porosity")),
        100.0 * rel(f(&s, "tortuosity"), f(&e, "tortuosity"))
    );
    assert!(rel(v(&s), v(&e)).abs() < 0.006);
    assert!(rel(f(&s, "effective_porosity"), f(&e, "effective_porosity")).abs() < 0.001);
    assert!(rel(f(&s, "tortuosity"), f(&e, "tortuosity")).abs() < 0.003);
    assert_eq!(s["steady_time"].as_f64(), Some(0.0));
}
