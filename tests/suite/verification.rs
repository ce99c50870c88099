//! Full-resolution verification runs (minutes each). Run with
//! `cargo test --release --test verification -- --ignored --nocapture --test-threads 1`.

use crate::common;
use common::{
    csv_rows, flow_table, json, num, perrins_hexagonal_d_star, rayleigh_square_d_star,
    run_diffusion, run_scene, sangani_acrivos_drag, transport_table,
};
use poresph::analysis::richardson_at_order;

/// Runs a three-resolution convergence study of one table row; returns the finest k over the
/// table's.
fn study(scene: &str, table_file: &str, row: usize, extra: &[&str], across: [u32; 3]) -> f64 {
    let table = flow_table(table_file);
    let t = &table[row];
    let mut ks = [0.0; 3];
    for (i, a) in across.iter().enumerate() {
        let mut o: Vec<String> = vec![
            "resolution.length=\"cell\"".to_string(),
            format!("resolution.across={a}"),
            format!("geometry.porosity={}", t.n),
            format!("fluid.sound_speed={}", t.c),
        ];
        o.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = o.iter().map(|s| s.as_str()).collect();
        let s = run_scene(scene, &refs);
        ks[i] = s.permeability.unwrap();
        eprintln!(
            "{scene} n={} across={a}: particles {}+{}, steps {}, k = {:.4e} ({:+.2}% vs table {:.3e}), Fbar_d = {:.1} (table {}), darcy check {:+.3}%, wall {:.1}s",
            t.n,
            s.particles.fluid,
            s.particles.boundary,
            s.steps,
            ks[i],
            100.0 * (ks[i] / t.k - 1.0),
            t.k,
            s.drag_dimensionless.unwrap(),
            t.fbar_d,
            100.0 * s.darcy_check_error.unwrap(),
            s.wall_seconds
        );
        assert!(s.darcy_check_error.unwrap().abs() < 0.02);
    }
    let e = poresph::analysis::richardson(across.map(|a| a as f64), ks, 2.0);
    let (lim, order) = (e.limit, e.order);
    let how = if e.observed { "observed" } else { "assumed" };
    eprintln!("{scene} n={}: Richardson limit k = {lim:.4e} (order {order:.2}, {how}), {:+.2}% vs table {:.3e}", t.n, 100.0 * (lim / t.k - 1.0), t.k);
    assert!(e.observed, "k does not converge monotonically: {ks:?}");
    // The converged estimate lands within 6% of the table (the report's values lie 1-5% below
    // the converged solutions, so an accurate solver lands above them).
    assert!(
        (lim / t.k - 1.0).abs() < 0.06,
        "Richardson limit outside 6% of the table"
    );
    let exact = match scene {
        "square-lattice" => Some((
            "Sangani-Acrivos",
            1.2e-3f64.powi(2) / sangani_acrivos_drag(1.0 - t.n),
        )),
        "hexagonal-lattice" => poresph::exact::fem_cylinder_array_permeability("hexagonal", t.n)
            .map(|k| ("FEM", 1.2e-3f64.powi(2) * k)),
        _ => None,
    };
    // So does the finest run, except where the table itself lies more than 5% below the exact
    // solution (square n = 0.3: 5.2%): 6% then leaves under 1% above the exact value, and the
    // finest run is held to 1% of the exact value instead (below).
    if exact.is_none_or(|(_, e)| t.k / e > 0.95) {
        assert!(
            (ks[2] / t.k - 1.0).abs() < 0.06,
            "finest run outside 6% of the table"
        );
    }
    if let Some((source, exact)) = exact {
        eprintln!(
            "{scene} n={}: {source} k = {exact:.4e}; finest run {:+.2}%, Richardson {:+.2}%, report {:+.2}%",
            t.n,
            100.0 * (ks[2] / exact - 1.0),
            100.0 * (lim / exact - 1.0),
            100.0 * (t.k / exact - 1.0)
        );
        assert!(
            (ks[2] / exact - 1.0).abs() < 0.01,
            "finest run outside 1% of {source}"
        );
    }
    ks[2] / t.k
}

#[test]
#[ignore]
fn square_lattice_convergence_n_0_5() {
    study(
        "square-lattice",
        "flow_square_lattice.csv",
        1,
        &[],
        [60, 84, 120],
    );
}

#[test]
#[ignore]
fn hexagonal_lattice_convergence_n_0_5() {
    study(
        "hexagonal-lattice",
        "flow_hexagonal_lattice.csv",
        1,
        &[],
        [60, 84, 120],
    );
}

#[test]
#[ignore]
fn square_lattice_other_porosities() {
    // resolution by particles across the narrowest throat
    study(
        "square-lattice",
        "flow_square_lattice.csv",
        0,
        &["resolution.length=\"throat\""],
        [14, 20, 28],
    );
    study(
        "square-lattice",
        "flow_square_lattice.csv",
        6,
        &["resolution.length=\"throat\""],
        [14, 20, 28],
    );
    study(
        "square-lattice",
        "flow_square_lattice.csv",
        7,
        &["resolution.length=\"throat\""],
        [10, 14, 20],
    );
}

#[test]
#[ignore]
fn square_lattice_n_0_3_at_h_1_5_dx() {
    // The 68 um throat of n = 0.3 at h = 1.5 dx: the wall model's error is about a third of
    // that at h = 2 dx for the same particles, so the finest run meets the table's 6% as well.
    let ratio = study(
        "square-lattice",
        "flow_square_lattice.csv",
        7,
        &["resolution.length=\"throat\"", "resolution.h_over_dx=1.5"],
        [10, 14, 20],
    );
    assert!(
        (ratio - 1.0).abs() < 0.06,
        "finest run {:+.2}% vs the table",
        100.0 * (ratio - 1.0)
    );
}

#[test]
#[ignore]
fn hexagonal_lattice_other_porosities() {
    study(
        "hexagonal-lattice",
        "flow_hexagonal_lattice.csv",
        0,
        &["resolution.length=\"throat\""],
        [14, 20, 28],
    );
    study(
        "hexagonal-lattice",
        "flow_hexagonal_lattice.csv",
        6,
        &["resolution.length=\"throat\""],
        [14, 20, 28],
    );
    study(
        "hexagonal-lattice",
        "flow_hexagonal_lattice.csv",
        7,
        &["resolution.length=\"throat\""],
        [14, 20, 28],
    );
}

#[test]
#[ignore]
fn ellipse_lattice_against_fem() {
    // 100 across (dx = 21.6 um, 11k particles, about 5,000 steps); the scene's own 200 across
    // (the report's dx) takes four times the steps on four times the particles.
    let s = run_scene(
        "ellipse-lattice",
        &["resolution.length=\"cell\"", "resolution.across=100"],
    );
    let fem = 8.29e-5;
    eprintln!(
        "ellipse-lattice: v = ({:.4e}, {:.4e}) m/s, {:+.2}% vs FEM 8.29e-5 (report SPH 8.10e-5), steps {}, wall {:.1}s",
        s.darcy_velocity[0],
        s.darcy_velocity[1],
        100.0 * (s.darcy_velocity[0] / fem - 1.0),
        s.steps,
        s.wall_seconds
    );
    assert!((s.darcy_velocity[0] / fem - 1.0).abs() < 0.03);
}

#[test]
#[ignore]
fn square_lattice_long_run_stays_near_its_steady_darcy_velocity() {
    // Section 3.4.2.4: 40,000 steps; the Darcy velocity should stay within 1% of its steady
    // value at every diagnostic after steady state, not only at the end.
    let steady = run_scene(
        "square-lattice",
        &["resolution.length=\"cell\"", "resolution.across=84"],
    );
    let o: Vec<String> = [
        "resolution.length=\"cell\"",
        "resolution.across=84",
        "time.steady_tol=1e-12",
        "time.end=100",
        "time.max_steps=40000",
        "record.diagnostics_every=100",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut sim = poresph::Simulation::new(poresph::load_scene("square-lattice", &o).unwrap());
    let out = poresph::run::run(&mut sim, None, &mut poresph::run::Quiet).unwrap();
    let v0 = steady.darcy_velocity[0];
    let drift = |d: &poresph::data::Diagnostics| d.darcy_velocity[0] / v0 - 1.0;
    let after: Vec<&poresph::data::Diagnostics> = out
        .history
        .iter()
        .filter(|d| d.step >= steady.steps)
        .collect();
    let worst = after
        .iter()
        .copied()
        .max_by(|a, b| drift(a).abs().total_cmp(&drift(b).abs()))
        .unwrap();
    let last = out.history.last().unwrap();
    eprintln!(
        "long run: steady v = {v0:.4e} at step {}, v after {} steps = {:.4e} ({:+.2}%), largest deviation {:+.2}% at step {}",
        steady.steps,
        last.step,
        last.darcy_velocity[0],
        100.0 * drift(last),
        100.0 * drift(worst),
        worst.step
    );
    assert_eq!(last.step, 40000);
    assert!(drift(worst).abs() < 0.01);
}

/// Table 5.3 with the built-in scenes and 200 s of tracer travel (about 10-20 minutes each);
/// also section 5.6.3: M2_L grows about quadratically (slope near 2) for a force along a line of
/// symmetry and about linearly (slope near 1) at 30 and 45 degrees.
#[test]
#[ignore]
fn table_5_3_tracer_convection() {
    for c in transport_table() {
        let rec = std::env::temp_dir().join(format!("poresph-verify-{}.mcap", c.scene));
        let r = rec.to_str().unwrap();
        let run = json(&["run", c.scene, "--out", r, "--json"]);
        let s = json(&["analyze", "seepage", r, "--json"]);
        let t = json(&["analyze", "tortuosity", r, "--json"])["tortuosity"]
            .as_f64()
            .unwrap();
        // the slope of the spread's growth over the whole tracer phase
        let d = json(&["analyze", "dispersion", r, "--json"]);
        let (v, v_s, n_eff) = (
            s["darcy_velocity"]["L"].as_f64().unwrap(),
            s["seepage_velocity"]["L"].as_f64().unwrap(),
            s["effective_porosity"].as_f64().unwrap(),
        );
        let slope = d["slope"].as_f64().unwrap();
        eprintln!(
            "{}: T = {t:.4} ({:+.2}% vs {}), v_s = {v_s:.4e} ({:+.2}%), v = {v:.4e} ({:+.2}%), n_eff = {n_eff:.4} ({:+.2}%), slope {slope:.3} (r {:.4}), wall {:.0}s",
            c.scene,
            100.0 * (t / c.tortuosity - 1.0),
            c.tortuosity,
            100.0 * (v_s / c.v_s - 1.0),
            100.0 * (v / c.v - 1.0),
            100.0 * (n_eff / c.n_eff - 1.0),
            d["r"].as_f64().unwrap(),
            run["wall_seconds"].as_f64().unwrap()
        );
        assert!((t / c.tortuosity - 1.0).abs() < 0.03);
        assert!((n_eff / c.n_eff - 1.0).abs() < 0.02);
        assert!((v_s / c.v_s - 1.0).abs() < 0.06 && (v / c.v - 1.0).abs() < 0.06);
        let along_symmetry = !c.scene.ends_with("-30") && !c.scene.ends_with("-45");
        if along_symmetry {
            assert!(slope > 1.5, "{}: slope {slope}", c.scene);
        } else {
            assert!(slope > 0.6 && slope < 1.4, "{}: slope {slope}", c.scene);
        }
    }
}

/// Section 5.6.3 at coarse resolution (15 particles across the throat, 200 s of tracer travel,
/// about 3 minutes a case on one core): the log-log slope of the growth of M2_L over the tracer
/// phase is near 2 for a force along a line of symmetry and near 1 at 30 and 45 degrees. (Over
/// shorter windows M2_L oscillates with the period of the lattice, see docs/measurements.md.)
#[test]
#[ignore]
fn section_5_6_3_slopes_at_coarse_resolution() {
    for c in transport_table() {
        let rec = std::env::temp_dir().join(format!("poresph-slope-{}.mcap", c.scene));
        let r = rec.to_str().unwrap();
        json(&[
            "run",
            c.scene,
            "--set",
            "resolution.length=throat",
            "--set",
            "resolution.across=15",
            "--set",
            "record.tracers_every=200",
            "--set",
            "record.viz_every=0",
            "--out",
            r,
            "--json",
        ]);
        let d = json(&["analyze", "dispersion", r, "--json"]);
        let slope = d["slope"].as_f64().unwrap();
        eprintln!(
            "{}: slope of log M2_L {slope:.3} (r {:.5}), D_L {:.3e} m^2/s",
            c.scene,
            d["r"].as_f64().unwrap(),
            d["D_L"].as_f64().unwrap()
        );
        let along_symmetry = !c.scene.ends_with("-30") && !c.scene.ends_with("-45");
        if along_symmetry {
            assert!(slope > 1.5, "{}: slope {slope}", c.scene);
        } else {
            assert!(slope > 0.6 && slope < 1.4, "{}: slope {slope}", c.scene);
        }
        let _ = std::fs::remove_file(&rec);
    }
}

/// Table 4.2 (S0 = 4000 1/m rows; d* does not depend on S0, section 4.5.1): each array at two
/// resolutions (and their first-order Richardson limit), against the exact effective
/// conductivity (Rayleigh's formula for square and staggered arrays, Perrins et al. 1979 for
/// hexagonal) and the table. Asserted: the finer within 1% of the exact value for n >= 0.5,
/// staggered = square within 0.5%.
#[test]
#[ignore]
fn table_4_2_circular_arrays() {
    let mut square = std::collections::BTreeMap::new();
    for row in csv_rows("diffusion_circular.csv")
        .iter()
        .filter(|r| r["S0_1_m"] == "4000")
    {
        let (array, n) = (row["array"].as_str(), num(row, "n"));
        if n < 0.3 {
            continue; // he14 (n = 0.2): throats of 12 um need 100k+ particles
        }
        let across = if n >= 0.5 { [20, 40] } else { [10, 20] };
        let scene = format!("diffusivity-{array}");
        let p = format!("geometry.porosity={n}");
        let runs: Vec<_> = across
            .iter()
            .map(|a| run_diffusion(&scene, &[&p, &format!("resolution.across={a}")]))
            .collect();
        let d: Vec<f64> = runs.iter().map(|r| r.d_star.unwrap().xx).collect();
        let lim = richardson_at_order(1.0, d[0], 2.0, d[1], 1.0);
        let exact = if array == "hexagonal" {
            perrins_hexagonal_d_star(n)
        } else {
            rayleigh_square_d_star(n)
        };
        let table = num(row, "d_star");
        eprintln!(
            "{} {array} n={n}: d* = {:.4} / {:.4} at {across:?} across the throat ({} particles at the finer), Richardson {lim:.4}; exact {exact:.4} ({:+.2}%), table {table:.4} (table {:+.2}% vs exact), wall {:.1}s",
            row["sim"],
            d[0],
            d[1],
            runs[1].particles.fluid + runs[1].particles.boundary,
            100.0 * (lim / exact - 1.0),
            100.0 * (table / exact - 1.0),
            runs.iter().map(|r| r.wall_seconds).sum::<f64>()
        );
        eprintln!(
            "  finer resolution {:+.2}% vs exact",
            100.0 * (d[1] / exact - 1.0)
        );
        if n >= 0.5 {
            assert!(
                (d[1] / exact - 1.0).abs() < 0.01,
                "{} {} vs {exact}",
                row["sim"],
                d[1]
            );
        }
        match array {
            "square" => {
                square.insert(row["n"].clone(), d[1]);
            }
            "staggered" => {
                let sq = square[&row["n"]];
                eprintln!(
                    "  staggered / square at {} across: {:+.3}%",
                    across[1],
                    100.0 * (d[1] / sq - 1.0)
                );
                assert!((d[1] / sq - 1.0).abs() < 0.005);
            }
            _ => {}
        }
    }
}

/// Table 4.1: composite media at 200 and 300 particles across the cell (46k particles, the
/// report's finer resolution, and 104k), within 1% of Perrins et al. at the finer.
#[test]
#[ignore]
fn table_4_1_composite_media() {
    for row in csv_rows("diffusion_composite.csv")
        .iter()
        .filter(|r| r["N_part"] == "46000")
    {
        let (n, beta, perrins) = (
            num(row, "n"),
            num(row, "beta"),
            num(row, "d_star_perrins_1979"),
        );
        let sets = [
            format!("geometry.porosity={n}"),
            format!("transport.beta={beta}"),
        ];
        let d: Vec<_> = [200, 300]
            .iter()
            .map(|a| {
                run_diffusion(
                    "diffusivity-composite",
                    &[&sets[0], &sets[1], &format!("resolution.across={a}")],
                )
            })
            .collect();
        let (a, b) = (d[0].d_star.unwrap().xx, d[1].d_star.unwrap().xx);
        eprintln!(
            "n={n} beta={beta}: d* = {a:.4} (200 across, {} particles), {b:.4} (300 across, {} particles); Perrins {perrins:.4}: {:+.2}% / {:+.2}% (report {} at 46000); eq 4.16 gradient estimate at 300: {:.4}",
            d[0].carriers,
            d[1].carriers,
            100.0 * (a / perrins - 1.0),
            100.0 * (b / perrins - 1.0),
            row["difference"],
            d[1].d_star_gradient.unwrap().xx
        );
        assert!(
            (b / perrins - 1.0).abs() < 0.01,
            "n={n} beta={beta}: {b} vs {perrins}"
        );
    }
}

/// Table 4.3 rows sq2-sq4 and sq6-sq8 at 40 particles across the throat: principal angle
/// within 1 degree, principal values within 6%; d_xy = d_yx within 1%; a resolution study of
/// row sq8 (20, 40, 80 across) with its Richardson limit.
#[test]
#[ignore]
fn table_4_3_elliptical_arrays() {
    for row in csv_rows("diffusion_elliptical.csv")
        .iter()
        .filter(|r| ["sq2", "sq3", "sq4", "sq6", "sq7", "sq8"].contains(&r["sim"].as_str()))
    {
        let sets = [
            format!("geometry.aspect={}", row["aspect"]),
            format!("geometry.angle_deg={}", row["alpha_deg"]),
            "resolution.across=40".to_string(),
            "resolution.length=\"throat\"".to_string(),
        ];
        let s = run_diffusion(
            "diffusivity-ellipse",
            &[&sets[0], &sets[1], &sets[2], &sets[3]],
        );
        let d = s.d_star.unwrap();
        let (p, th) = (s.principal.unwrap(), s.theta_deg.unwrap());
        let (d1, d2, t) = (num(row, "d1"), num(row, "d2"), num(row, "theta_deg"));
        eprintln!(
            "{}: d = [{:.4} {:.4}; {:.4} {:.4}], d1 {:.4} ({:+.2}% vs {d1}), d2 {:.4} ({:+.2}% vs {d2}), theta {th:.2} (table {t}), {} carriers",
            row["sim"], d.xx, d.xy, d.yx, d.yy, p[0], 100.0 * (p[0] / d1 - 1.0), p[1], 100.0 * (p[1] / d2 - 1.0), s.carriers
        );
        assert!((th - t).abs() < 1.0, "{}: theta {th} vs {t}", row["sim"]);
        assert!((p[0] / d1 - 1.0).abs() < 0.06 && (p[1] / d2 - 1.0).abs() < 0.06);
        assert!((d.xy / d.yx - 1.0).abs() < 0.01);
    }
    let runs: Vec<_> = [20, 40, 80]
        .iter()
        .map(|a| {
            run_diffusion(
                "diffusivity-ellipse",
                &[
                    &format!("resolution.across={a}"),
                    "resolution.length=\"throat\"",
                ],
            )
        })
        .collect();
    let p: Vec<Vec<f64>> = runs.iter().map(|r| r.principal.clone().unwrap()).collect();
    let r1 = richardson_at_order(1.0, p[1][0], 2.0, p[2][0], 1.0);
    let r2 = richardson_at_order(1.0, p[1][1], 2.0, p[2][1], 1.0);
    eprintln!("sq8 d1 = {:.4} / {:.4} / {:.4}, d2 = {:.4} / {:.4} / {:.4} at 20 / 40 / 80 across; Richardson d1 {r1:.4} (table 0.9093), d2 {r2:.4} (table 0.6677)", p[0][0], p[1][0], p[2][0], p[0][1], p[1][1], p[2][1]);
}

/// The cylindrical source of eq 4.24 at the scene's 25 particles across R: within 0.5% of C0.
#[test]
#[ignore]
fn cylindrical_source_at_full_resolution() {
    let s = run_diffusion("diffusion-cylinder-source", &[]);
    eprintln!(
        "disk source, 25 across R: {:?}, {:.1} s",
        s.profile_checks, s.wall_seconds
    );
    assert!(s.max_profile_error.unwrap() <= 0.005);
}

/// Table 5.1: Taylor dispersion between plates at 50 particles across L, the three forces:
/// v_s within 0.5% of eq 5.11 and D/d0 within 1.5% of eq 5.14; M0 conserved to 1e-6.
#[test]
#[ignore]
fn table_5_1_taylor_dispersion() {
    for row in csv_rows("taylor_dispersion.csv") {
        let f = num(&row, "F_m_s2");
        let run = json(&[
            "run",
            "taylor",
            "--set",
            &format!("drive.force={f}"),
            "--no-record",
            "--json",
        ]);
        let (vs, taylor) = (num(&row, "v_s_analytic"), num(&row, "D_over_d0_analytic"));
        let (v, d) = (
            run["seepage_velocity"]["L"].as_f64().unwrap(),
            run["D_L"].as_f64().unwrap() / 1e-6,
        );
        eprintln!(
            "F = {f}: v_s = {v:.5e} ({:+.2}% vs eq 5.11 {vs}; report {}), D/d0 = {d:.4} ({:+.2}% vs eq 5.14 {taylor}; report {}), M0 = {}, {} steps, {:.0} s",
            100.0 * (v / vs - 1.0),
            row["v_s_sph"],
            100.0 * (d / taylor - 1.0),
            row["D_over_d0_sph"],
            run["plume_m0"],
            run["steps"],
            run["wall_seconds"].as_f64().unwrap()
        );
        assert!((v / vs - 1.0).abs() < 0.005 && (d / taylor - 1.0).abs() < 0.015);
        assert!((run["plume_m0"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    }
}

/// Section 5.7: dispersion through the square array (n = 0.8, R = 0.5 mm, F = 0.001 m/s^2) at
/// d0 = 1e-8 m^2/s (Pe = 4.65), at 15 particles across the throat: D_L over 10 s windows grows
/// towards a plateau and stays on it after t_c = R^2 / d0 = 25 s; M0 stays 1.
#[test]
#[ignore]
fn section_5_7_dispersion_reaches_a_plateau() {
    let rec = std::env::temp_dir().join("poresph-verify-dispersion-square.mcap");
    let r = rec.to_str().unwrap();
    let run = json(&[
        "run",
        "dispersion-square",
        "--set",
        "resolution.length=throat",
        "--set",
        "resolution.across=15",
        "--out",
        r,
        "--json",
    ]);
    let released = common::release_event(r)["time"].as_f64().unwrap();
    let window = |a: f64, b: f64| {
        json(&[
            "analyze",
            "dispersion",
            r,
            "--from",
            &format!("{}", released + a),
            "--to",
            &format!("{}", released + b),
            "--json",
        ])["D_L"]
            .as_f64()
            .unwrap()
    };
    let early = window(5.0, 15.0);
    let late: Vec<f64> = (3..10)
        .map(|k| window(10.0 * k as f64 + 5.0, 10.0 * k as f64 + 15.0))
        .collect();
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    eprintln!(
        "dispersion-square, d0 = 1e-8: D_L = {early:.3e} (5-15 s after release), {late:?} (35-45 ... 95-105 s), plateau {mean:.3e} = {:.2} d0; run: D_L {:.3e}, v_s {:.4e}, M0 {}, {:.0} s",
        mean / 1e-8,
        run["D_L"].as_f64().unwrap(),
        run["seepage_velocity"]["L"].as_f64().unwrap(),
        run["plume_m0"],
        run["wall_seconds"].as_f64().unwrap()
    );
    assert!(
        late.iter().all(|d| (d / mean - 1.0).abs() < 0.03),
        "no plateau: {late:?}"
    );
    assert!(
        early < 0.8 * mean,
        "D_L should grow towards the plateau: {early} vs {mean}"
    );
    assert!((run["plume_m0"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    let _ = std::fs::remove_file(&rec);
}

/// Section 5.7 at d0 = 1e-9 m^2/s (Sc = 1000) past t_c = 250 s, which the report could not
/// reach (`dispersion-square-sc1000` as shipped: frozen flow remapped every five transits, a
/// 160-cell window that follows the plume, 2000 s of plume, about 10 minutes on one core): the
/// running D_L levels off and lies within 5% of the cell problem at the same resolution
/// (measured -3.5%, issue 14); M0 stays 1.
#[test]
#[ignore]
fn section_5_7_sc_1000_levels_off_at_the_cell_problem() {
    let rec = std::env::temp_dir().join("poresph-verify-sc1000.mcap");
    let r = rec.to_str().unwrap();
    let run = json(&["run", "dispersion-square-sc1000", "--out", r, "--json"]);
    let a = json(&["analyze", "dispersion", r, "--windows", "8", "--json"]);
    let running: Vec<f64> = a["running"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["D_L"].as_f64().unwrap())
        .collect();
    let cell = a["approach"]["D_L_cell"].as_f64().unwrap();
    eprintln!("Sc = 1000: running D_L over 250 s windows {running:?}, cell problem {cell:.4e}, last window {:+.2}%; run D_L {:.4e}, M0 {}, {:.0} s wall", 100.0 * (running.last().unwrap() / cell - 1.0), run["D_L"].as_f64().unwrap(), run["plume_m0"], run["wall_seconds"].as_f64().unwrap());
    assert_eq!(a["approach"]["levelled_off"], true, "{}", a["approach"]);
    assert!(
        (running.last().unwrap() / cell - 1.0).abs() < 0.05,
        "{running:?} vs {cell}"
    );
    assert!((run["plume_m0"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    let _ = std::fs::remove_file(&rec);
}

/// Section 5.7 at d0 = 1e-8 through the frozen flow (100 s of plume, about a minute): the
/// running D_L levels off within 2% of the cell problem at the same resolution (measured
/// -0.2%, issue 14).
#[test]
#[ignore]
fn section_5_7_frozen_plume_levels_off_at_the_cell_problem() {
    let rec = std::env::temp_dir().join("poresph-verify-dispersion-frozen.mcap");
    let r = rec.to_str().unwrap();
    json(&[
        "run",
        "dispersion-square",
        "--set",
        "numerics.transport_flow=\"frozen\"",
        "--out",
        r,
        "--json",
    ]);
    let a = json(&["analyze", "dispersion", r, "--json"]);
    let cell = a["approach"]["D_L_cell"].as_f64().unwrap();
    let d = a["D_L"].as_f64().unwrap();
    eprintln!("d0 = 1e-8, frozen: D_L over the second half {d:.4e}, cell problem {cell:.4e} ({:+.2}%), approach {}", 100.0 * (d / cell - 1.0), a["approach"]);
    assert_eq!(a["approach"]["levelled_off"], true);
    assert!((d / cell - 1.0).abs() < 0.02);
    let _ = std::fs::remove_file(&rec);
}
