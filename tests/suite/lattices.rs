//! Flow through periodic lattices of cylinders (section 3.4.2) at reduced resolution;
//! the full-resolution study sits behind `--ignored` (see docs/measurements.md).

use crate::common;
use common::{flow_table, run_scene, sangani_acrivos_drag};

fn rel(a: f64, b: f64) -> f64 {
    (a - b) / b
}

#[test]
fn square_lattice_permeability_within_6_percent_of_table_3_1() {
    let table = flow_table("flow_square_lattice.csv");
    let row = &table[1]; // simulation 2: n = 0.5, F = 0.049
    let s = run_scene(
        "square-lattice",
        &["resolution.length=\"cell\"", "resolution.across=84"],
    );
    let k = s.permeability.unwrap();
    eprintln!(
        "square n=0.5: k = {k:.4e} (table {:.3e}, {:+.2}%), Fbar_d = {:?} (table {})",
        row.k,
        100.0 * rel(k, row.k),
        s.drag_dimensionless,
        row.fbar_d
    );
    assert!(s.steady);
    assert!(rel(k, row.k).abs() < 0.06);
    assert!(rel(s.drag_dimensionless.unwrap(), row.fbar_d).abs() < 0.06);
    // against the converged multipole solution of Sangani and Acrivos (1982): k = L^2 / (F / mu U)
    let exact = 1.2e-3f64.powi(2) / sangani_acrivos_drag(0.5);
    eprintln!(
        "square n=0.5: k vs Sangani-Acrivos {exact:.4e}: {:+.2}%",
        100.0 * rel(k, exact)
    );
    assert!(rel(k, exact).abs() < 0.015);
    // Darcy check, eq 3.70
    assert!(
        s.darcy_check_error.unwrap().abs() < 0.02,
        "darcy check {:?}",
        s.darcy_check_error
    );
    // the flow follows the force: no transverse Darcy velocity to speak of
    assert!(s.darcy_velocity[1].abs() < 1e-3 * s.darcy_velocity[0]);
}

#[test]
fn darcy_velocity_is_linear_in_the_force() {
    // The five forces of Table 3.1 (simulations 2-6) with the report's sound speeds.
    let table = flow_table("flow_square_lattice.csv");
    let runs: Vec<(f64, f64)> = table[1..6]
        .iter()
        .map(|row| {
            let f = format!("drive.force={}", row.force);
            let c = format!("fluid.sound_speed={}", row.c);
            let s = run_scene(
                "square-lattice",
                &["resolution.length=\"cell\"", "resolution.across=40", &f, &c],
            );
            (row.force, s.darcy_velocity[0])
        })
        .collect();
    // least-squares line through the origin
    let slope =
        runs.iter().map(|(f, v)| f * v).sum::<f64>() / runs.iter().map(|(f, _)| f * f).sum::<f64>();
    for (f, v) in &runs {
        let dev = rel(*v, slope * f);
        eprintln!(
            "F = {f}: v = {v:.4e}, deviation from the line {:+.3}%",
            100.0 * dev
        );
        assert!(dev.abs() < 0.01, "F = {f}: deviation {dev}");
    }
}

fn k_over_r2(s: &poresph::data::RunSummary, r: f64) -> f64 {
    s.permeability.unwrap() / (r * r)
}

#[test]
fn staggered_array_matches_the_square_array_turned_by_45_degrees() {
    // Equal porosity, equal R / dx (the staggered cell holds two cylinders of R = L sqrt(1/(4 pi))).
    let n = 0.5f64;
    let l = 1.2e-3;
    let r_sq = l * ((1.0 - n) / std::f64::consts::PI).sqrt();
    let r_st = l * ((1.0 - n) / (2.0 * std::f64::consts::PI)).sqrt();
    let across_sq = 40.0;
    let across_st = (across_sq * r_sq / r_st).round();
    let sq = run_scene(
        "square-lattice",
        &["resolution.length=\"cell\"", "resolution.across=40"],
    );
    for angle in [0.0, 45.0] {
        let a = format!("drive.angle_deg={angle}");
        let st = run_scene(
            "staggered-lattice",
            &[
                "resolution.length=\"cell\"",
                &format!("resolution.across={across_st}"),
                &a,
            ],
        );
        let d = rel(k_over_r2(&st, r_st), k_over_r2(&sq, r_sq));
        eprintln!(
            "staggered at {angle} deg: k/R^2 = {:.5}, square: {:.5}, difference {:+.2}%",
            k_over_r2(&st, r_st),
            k_over_r2(&sq, r_sq),
            100.0 * d
        );
        // docs/measurements.md: -0.13 / -0.10%
        assert!(d.abs() < 0.003);
        // isotropy: the Darcy velocity points along the force
        let v = st.darcy_velocity;
        let dir = v[1].atan2(v[0]).to_degrees();
        assert!(
            (dir - angle).abs() < 1.0,
            "flow direction {dir} for force at {angle}"
        );
    }
}

#[test]
fn cylinder_re1_reaches_steady_state_near_the_dilute_stokes_drag() {
    // Section 3.4.2.2: steady after about 1500 steps, Re = R v / nu about 1.
    let s = run_scene("cylinder-re1", &[]);
    let r = 0.02;
    let re_r = r * s.darcy_velocity[0] / 1e-6;
    // Sangani and Acrivos (1982) for a dilute square array, phi = pi R^2 / L^2:
    // F/(mu U) = 4 pi / (-ln(phi)/2 - 0.738 + phi - 0.887 phi^2 + 2.038 phi^3)
    let phi = std::f64::consts::PI * r * r / (0.1 * 0.1);
    let sa = 4.0 * std::f64::consts::PI
        / (-0.5 * phi.ln() - 0.738 + phi - 0.887 * phi * phi + 2.038 * phi.powi(3));
    let fd = s.drag_dimensionless.unwrap();
    eprintln!("cylinder-re1: steady {} after {} steps, R v/nu = {re_r:.3}, Fbar_d = {fd:.2} vs Stokes (Sangani-Acrivos) {sa:.2} ({:+.2}%)", s.steady, s.steps, 100.0 * rel(fd, sa));
    assert!(s.steady && s.steps < 3000);
    assert!((re_r - 1.0).abs() < 0.1);
    // docs/measurements.md: +1.1% (the dilute Stokes value; inertia at Re = 1 adds a little)
    assert!(rel(fd, sa).abs() < 0.02);
}

/// Largest |v(t) / v_steady - 1| of the Darcy velocity over t >= `from`, for a run of
/// `steps` steps of square-lattice at 42 across.
fn drift_after_lattice_breaks(extra: &[&str], steps: u64, from: f64) -> (f64, f64) {
    let mut o: Vec<String> = [
        "resolution.length=\"cell\"",
        "resolution.across=42",
        "time.steady_tol=1e-12",
        "time.end=100",
        "record.diagnostics_every=50",
        "numerics.flow_solver=\"explicit\"",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    o.extend(extra.iter().map(|s| s.to_string()));
    let mut first: Vec<&str> = vec![
        "resolution.length=\"cell\"",
        "resolution.across=42",
        "numerics.flow_solver=\"explicit\"",
    ];
    first.extend_from_slice(extra);
    let steady = run_scene("square-lattice", &first).darcy_velocity[0];
    let mut sim = poresph::Simulation::new(poresph::load_scene("square-lattice", &o).unwrap());
    let out = poresph::run::run(&mut sim, Some(steps), &mut poresph::run::Quiet).unwrap();
    let worst = out
        .history
        .iter()
        .filter(|d| d.time >= from)
        .map(|d| (d.darcy_velocity[0] / steady - 1.0).abs())
        .fold(0.0, f64::max);
    (worst, sim.health().min_separation)
}

#[test]
#[ignore = "slow (about 2-3 min): cargo test --release --test suite -- --ignored lattices::"]
fn shifting_holds_the_darcy_velocity_as_the_particles_disorder() {
    // Section 3.4.2.4 at 42 across: the lattice breaks up at t = 0.3-0.8 s (5,000 steps reach
    // t = 2 s). With the report's scheme the Darcy velocity then falls 1.5-4.5% below its
    // steady value and particles pair up; particle shifting with chi = 0.02 (the built-in
    // numerics) keeps it within 1% and the particles apart.
    let (shifted, sep) = drift_after_lattice_breaks(&[], 5000, 0.3);
    let (report, sep_report) = drift_after_lattice_breaks(
        &["numerics.shifting=0", "numerics.background_pressure=1"],
        5000,
        0.3,
    );
    eprintln!("largest drift after t = 0.3 s: {:.2}% shifted (min separation {sep:.3} dx), {:.2}% with the report's scheme ({sep_report:.3} dx)", 100.0 * shifted, 100.0 * report);
    assert!(shifted < 0.01, "{shifted}");
    assert!(
        report > 0.015,
        "the report's scheme drifted only {report}: the test no longer shows what shifting fixes"
    );
    assert!(sep > 0.15, "{sep}");
}

#[test]
fn sound_speed_from_a_prerun_holds_the_density_variation_near_lambda() {
    // Eq 3.22: a pre-run at 30 across measures Delta L between the densest and lightest
    // particles; c^2 = F Delta L / lambda then gives a density variation of about lambda = 1%.
    let text = poresph::scene::builtin_text("square-lattice")
        .unwrap()
        .replace("sound_speed = 0.045", "prerun_across = 30")
        .replace("lambda = 0.0125", "lambda = 0.01");
    let scene = poresph::scene::parse_scene(
        &text,
        &[
            "resolution.length=\"cell\"".to_string(),
            "resolution.across=42".to_string(),
            "numerics.flow_solver=\"explicit\"".to_string(),
        ],
    )
    .unwrap();
    let c_eq_3_20 = scene.c;
    let scene = poresph::run::prerun::refine_sound_speed(scene).unwrap();
    assert!(matches!(
        scene.sound_speed_source,
        poresph::data::SoundSpeedSource::Eq3_22 { across: 30, .. }
    ));
    let c = scene.c;
    let mut sim = poresph::Simulation::new(scene);
    let out = poresph::run::run(&mut sim, None, &mut poresph::run::Quiet).unwrap();
    let s = poresph::run::summarise(&sim, &out);
    eprintln!("eq 3.20: c = {c_eq_3_20:.4e} m/s; eq 3.22: c = {c:.4e} m/s (the report chose 0.045); max density deviation {:.3}%", 100.0 * s.max_density_deviation);
    assert!(
        c < c_eq_3_20,
        "eq 3.22 should lower the guess of eq 3.20 here ({c} vs {c_eq_3_20})"
    );
    assert!(
        s.max_density_deviation > 0.004 && s.max_density_deviation <= 0.01,
        "{}",
        s.max_density_deviation
    );
}

#[test]
fn ellipse_lattice_near_the_finite_element_velocity_at_reduced_resolution() {
    // section 3.4.2.3 at 50 across (the scene: 200; tests/verification.rs runs 100): the
    // report's FEM v_x = 8.29e-5 m/s; measured -1.3% here (-1.9% at 100 across)
    let s = run_scene(
        "ellipse-lattice",
        &["resolution.length=\"cell\"", "resolution.across=50"],
    );
    let fem = 8.29e-5;
    let (vx, vy) = (s.darcy_velocity[0], s.darcy_velocity[1]);
    eprintln!(
        "ellipse-lattice at 50 across: v = ({vx:.4e}, {vy:.4e}) m/s, {:+.2}% vs FEM",
        100.0 * (vx / fem - 1.0)
    );
    assert!(s.steady);
    assert!((vx / fem - 1.0).abs() < 0.03, "{vx}");
    // the major axis at 45 degrees turns the flow towards it: v_y / v_x = 0.21 at 50 and 100 across
    assert!(vy > 0.15 * vx && vy < 0.3 * vx, "{vy} vs {vx}");
}

/// The drag measured from the stress field, independent of the boundary particles' forces:
/// pressure and velocity gradient fitted from fluid particles on circles around the cylinder,
/// plus the annulus's momentum balance (`analysis::drag_from_stress`), averaged over snapshots
/// of the steady state and over three contour radii.
#[test]
fn square_lattice_drag_from_the_stress_field_matches_sangani_acrivos() {
    use poresph::geometry::Shape;
    let mut errors = Vec::new();
    for across in [40u32, 60] {
        let o = vec![
            "resolution.length=\"cell\"".to_string(),
            format!("resolution.across={across}"),
            "numerics.flow_solver=\"explicit\"".to_string(),
        ];
        let mut sim = poresph::Simulation::new(poresph::load_scene("square-lattice", &o).unwrap());
        let out = poresph::run::run(&mut sim, None, &mut poresph::run::Quiet).unwrap();
        let s = poresph::run::summarise(&sim, &out);
        assert!(s.steady);
        let sc = sim.scene.clone();
        let inc = sc.inclusions[0];
        let Shape::Circle { r: a } = inc.shape else {
            panic!("circle")
        };
        let l = sc.lx;
        let balance = sc.rho0 * sc.force[0] * (l * l - std::f64::consts::PI * a * a);
        let period = 0.002;
        let mut drags = Vec::new();
        for k in 0..10 {
            sim.advance_to(sim.time + period).unwrap();
            let snap = poresph::data::ParticlesMsg::from_sim(&sim);
            for frac in [0.3, 0.5, 0.7] {
                let reach = 1.5 * sc.h;
                let gap = l - 2.0 * a - 2.0 * reach;
                let contour = a + reach + frac * gap;
                let d = poresph::analysis::drag_from_stress(
                    &snap, inc.centre, a, contour, reach, 256, sc.rho0, sc.nu, sc.force,
                )
                .unwrap();
                if k == 9 {
                    eprintln!("  across {across}: contour {:.3} a: F/balance = {:.4}, Fy/balance = {:+.4}", contour / a, d[0] / balance, d[1] / balance);
                }
                drags.push(d[0]);
            }
        }
        let mean = drags.iter().sum::<f64>() / drags.len() as f64;
        let mu_u = sc.rho0 * sc.nu * s.darcy_velocity[0];
        let fbar_sa = (mean + sc.rho0 * sc.force[0] * std::f64::consts::PI * a * a) / mu_u;
        let exact = sangani_acrivos_drag(0.5);
        eprintln!("square n=0.5 across {across}: stress drag / balance = {:.4}, F/(mu U) = {fbar_sa:.1} vs Sangani-Acrivos {exact:.2} ({:+.2}%)", mean / balance, 100.0 * rel(fbar_sa, exact));
        // the computed pressure and velocity fields carry the drag the fluid's momentum
        // balance says they must (measured 0.7% / 0.02% at 40 / 60 across)
        assert!(
            rel(mean, balance).abs() < 0.01,
            "stress drag {mean} vs balance {balance}"
        );
        errors.push(rel(fbar_sa, exact));
    }
    // and against the multipole solution, converging (measured -3.9% / -2.0%)
    assert!(
        errors[1].abs() < 0.025 && errors[1].abs() < errors[0].abs(),
        "{errors:?}"
    );
}

/// `converge` on a flow (issue 15 item 6): square n = 0.6, four rungs from 10 to 28 across the
/// throat. The converged FEM permeability and a run at 40 across both lie within the ladder's
/// error estimate of its extrapolated k (about 3 minutes:
/// `cargo test --release --test lattices -- --ignored converge_on_a_flow`).
#[test]
#[ignore]
fn converge_on_a_flow_meets_its_own_error_estimate() {
    let v = common::json(&[
        "converge",
        "square-lattice",
        "--set",
        "geometry.porosity=0.6",
        "--target-error",
        "0.5%",
        "--max-rungs",
        "4",
        "--no-record",
        "--json",
    ]);
    let e = &v["estimates"]["permeability"];
    let (limit, err) = (e["limit"].as_f64().unwrap(), e["error"].as_f64().unwrap());
    let fem =
        poresph::exact::fem_cylinder_array_permeability("square", 0.6).unwrap() * 1.2e-3f64.powi(2);
    let finer = run_scene(
        "square-lattice",
        &["geometry.porosity=0.6", "resolution.across=40"],
    )
    .permeability
    .unwrap();
    eprintln!(
        "ladder 10-28 across: k = {limit:.5e} +- {err:.2e} ({:.2}%, met: {}); FEM {fem:.5e} ({:+.2}%), run at 40 across {finer:.5e} ({:+.2}%)",
        100.0 * err / limit,
        v["met"],
        100.0 * (limit / fem - 1.0),
        100.0 * (finer / limit - 1.0)
    );
    assert!(
        (fem - limit).abs() <= err,
        "FEM {fem} outside {limit} +- {err}"
    );
    assert!(
        (finer - limit).abs() <= err,
        "40 across: {finer} outside {limit} +- {err}"
    );
}

/// Issue 26 item 6: the README's first command (`poresph run`, the default scene) ends at
/// steady state without a warning, its density within the lambda its sound speed is held to
/// (eq 3.21), and k within 1% of converged finite elements (measured +0.76%).
#[test]
fn the_default_job_runs_clean() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(["run", "--no-record", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.contains("warning")).collect();
    assert!(warnings.is_empty(), "{warnings:?}");
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["scene"], "square-lattice");
    assert_eq!(s["steady"], true);
    let scene = poresph::load_scene("square-lattice", &[]).unwrap();
    assert!(s["max_density_deviation"].as_f64().unwrap() < scene.lambda);
    // FEM k / L^2 of the square array at n = 0.5 (tests/data/fem_permeability.csv)
    let k_fem = 1.8777654e-3 * scene.lx * scene.lx;
    let k = s["permeability"].as_f64().unwrap();
    assert!((k / k_fem - 1.0).abs() < 0.01, "k {k} vs FEM {k_fem}");
    assert!(notes_are_empty(&s), "{}", s["notes"]);
}

fn notes_are_empty(s: &serde_json::Value) -> bool {
    s.get("notes")
        .and_then(|n| n.as_array())
        .is_none_or(|n| n.is_empty())
}
