//! Tracer convection through the five arrays of Table 5.2 (section 5.6), shortened: a coarse
//! resolution and 8 s of tracer travel through the frozen steady flow. The full 200 s runs in
//! the live flow are the verify cases `table-5.3/...`.

use crate::common;
use common::{json, sangani_acrivos_drag, transport_table};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("poresph-conv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn five_arrays_seepage_and_effective_porosity_near_table_5_3() {
    for c in transport_table() {
        let rec = tmp(&format!("{}.mcap", c.scene));
        let r = rec.to_str().unwrap();
        json(&[
            "run",
            c.scene,
            "--set",
            "resolution.length=throat",
            "--set",
            "resolution.across=15",
            "--set",
            "tracers.duration=8",
            "--set",
            "numerics.transport_flow=frozen",
            "--out",
            r,
            "--json",
        ]);
        let s = json(&["analyze", "seepage", r, "--json"]);
        let v = s["darcy_velocity"]["L"].as_f64().unwrap();
        let v_s = s["seepage_velocity"]["L"].as_f64().unwrap();
        let n_eff = s["effective_porosity"].as_f64().unwrap();
        let t = json(&["analyze", "tortuosity", r, "--json"])["tortuosity"]
            .as_f64()
            .unwrap();
        eprintln!(
            "{}: v = {v:.4e} ({:+.1}%), v_s = {v_s:.4e} ({:+.1}%), n_eff = {n_eff:.4} ({:+.1}%), T(8 s) = {t:.4} (table {})",
            c.scene,
            100.0 * (v / c.v - 1.0),
            100.0 * (v_s / c.v_s - 1.0),
            100.0 * (n_eff / c.n_eff - 1.0),
            c.tortuosity
        );
        // coarse (15 particles across the throat): the report's velocities run low, ours land
        // above them, by 5-9% at this resolution (particle shifting adds 1-2 points of that;
        // the full-resolution check is table_5_3_tracer_convection in tests/verification.rs)
        assert!((v / c.v - 1.0).abs() < 0.10, "{}: Darcy velocity", c.scene);
        assert!(
            (v_s / c.v_s - 1.0).abs() < 0.10,
            "{}: seepage velocity",
            c.scene
        );
        assert!(
            (n_eff / c.n_eff - 1.0).abs() < 0.03,
            "{}: effective porosity",
            c.scene
        );
        // after 8 s the tracers have turned a few corners, not yet the report's 350-575 s
        assert!(t > 1.005 && t < c.tortuosity, "{}: tortuosity {t}", c.scene);
        // the exact Darcy velocity: square and staggered arrays are isotropic, with the
        // permeability of Sangani and Acrivos at solid fraction 0.2 (k = L^2 / drag for the
        // square cell of one cylinder, L = R sqrt(pi / 0.2)); measured +1.5 / +0.4 / +1.4%
        if c.scene.starts_with("convection-square") || c.scene.starts_with("convection-staggered") {
            let l = 0.5e-3 * (std::f64::consts::PI / 0.2).sqrt();
            let v_exact = l * l / sangani_acrivos_drag(0.2) * 1e-3 / 1e-6;
            eprintln!(
                "{}: v {:+.2}% vs Sangani-Acrivos {v_exact:.4e}",
                c.scene,
                100.0 * (v / v_exact - 1.0)
            );
            assert!(
                (v / v_exact - 1.0).abs() < 0.03,
                "{}: Darcy velocity {v} vs Sangani-Acrivos {v_exact}",
                c.scene
            );
        }
    }
}

#[test]
fn section_5_6_3_spread_is_ballistic_along_a_symmetry_line_and_not_at_30_degrees() {
    // reduced (12 across the throat, 60 s of tracer travel through the frozen steady flow, the
    // field the slope is a property of; tests/verification.rs runs 15 across for 200 s in the
    // live flow): the log-log slope of the growth of M2_L (eq 5.18) is near 2 for a force along
    // a line of symmetry and falls towards 1 at 30 degrees
    let slope = |scene: &str| {
        let rec = tmp(&format!("slope-{scene}.mcap"));
        let r = rec.to_str().unwrap();
        json(&[
            "run",
            scene,
            "--set",
            "resolution.length=throat",
            "--set",
            "resolution.across=12",
            "--set",
            "tracers.duration=60",
            "--set",
            "numerics.transport_flow=frozen",
            "--set",
            "record.tracers_every=5",
            "--set",
            "record.viz_every=0",
            "--out",
            r,
            "--json",
        ]);
        let d = json(&["analyze", "dispersion", r, "--json"]);
        let _ = std::fs::remove_file(&rec);
        (d["slope"].as_f64().unwrap(), d["r"].as_f64().unwrap())
    };
    let (along, r_along) = slope("convection-square");
    let (oblique, r_oblique) = slope("convection-staggered-30");
    eprintln!("slope of log M2_L over 60 s: square {along:.3} (r {r_along:.4}), staggered at 30 deg {oblique:.3} (r {r_oblique:.4})");
    assert!(along > 1.8, "square: {along}");
    assert!(
        oblique > 0.6 && oblique < 1.5,
        "staggered at 30 deg: {oblique}"
    );
}

/// The flow results of a tracer run are those of the steady state it announced, not of the end
/// of the tracer phase: k with tracers equals k of the same scene without them, to the digit.
#[test]
fn permeability_with_tracers_equals_permeability_without() {
    let o: Vec<String> = [
        "resolution.length=throat",
        "resolution.across=12",
        "tracers.duration=3",
        // (both through the explicit run: without tracers an array's flow is solved steady)
        "numerics.flow_solver=\"explicit\"",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let with = poresph::load_scene("convection-square", &o).unwrap();
    let mut file = with.to_file();
    file.tracers = None;
    let without = poresph::Resolved::from_file(file).unwrap();
    let summary = |scene: poresph::Resolved| {
        let mut sim = poresph::Simulation::new(scene);
        let out = poresph::run::run(&mut sim, None, &mut poresph::run::Quiet).unwrap();
        poresph::run::summarise(&sim, &out)
    };
    let (a, b) = (summary(with), summary(without));
    eprintln!("k with tracers {:?} (run to t = {:.2} s), without {:?} (t = {:.2} s), steady at {:?} / {:?}", a.permeability, a.time, b.permeability, b.time, a.steady_time, b.steady_time);
    assert!(
        a.time > b.time + 2.9,
        "the tracer phase ran: {} vs {}",
        a.time,
        b.time
    );
    assert_eq!(a.steady_time, b.steady_time);
    assert_eq!(a.permeability, b.permeability);
    assert_eq!(a.darcy_check_error, b.darcy_check_error);
}
