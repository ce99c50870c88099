//! Hydrodynamic dispersion (section 5.2, issue 4) at small resolution: Taylor dispersion
//! between plates against eqs 5.11 and 5.14, solute conservation, the stop when the plume
//! reaches the edge of its domain, and replay of the plume's moments. Table 5.1 at the
//! report's resolution is in tests/verification.rs (ignored).

use crate::common;
use common::json;

const COARSE: [&str; 8] = [
    "--set",
    "resolution.across=20",
    "--set",
    "transport.cells=[24,1]",
    "--set",
    "transport.source_cell=[4,0]",
    "--set",
    "drive.force=0.05",
];

#[test]
fn taylor_dispersion_at_coarse_resolution() {
    let rec = std::env::temp_dir().join(format!("poresph-taylor-{}.mcap", std::process::id()));
    let r = rec.to_str().unwrap();
    let mut args = vec!["run", "taylor", "--out", r, "--json"];
    args.extend(COARSE);
    let run = json(&args);
    // eqs 5.11, 5.13, 5.14 with L = 1 mm, nu = d0 = 1e-6 m^2/s, F = 0.05 m/s^2
    let (l, nu, d0, f) = (1e-3, 1e-6, 1e-6, 0.05);
    let vs = poresph::exact::plates_mean_velocity(f, l, nu);
    let taylor = poresph::exact::taylor_dispersion(l * vs / d0);
    let (d, v, m0) = (
        run["D_L"].as_f64().unwrap() / d0,
        run["seepage_velocity"]["L"].as_f64().unwrap(),
        run["plume_m0"].as_f64().unwrap(),
    );
    eprintln!("taylor at 20 across: D/d0 = {d:.4} (eq 5.14: {taylor:.4}, {:+.2}%), v_s = {v:.5e} (eq 5.11: {vs:.5e}, {:+.2}%), M0 = {m0}", 100.0 * (d / taylor - 1.0), 100.0 * (v / vs - 1.0));
    assert!((d / taylor - 1.0).abs() < 0.015, "{d} vs {taylor}");
    // at 20 across the flow itself is 1-2% fast (Poiseuille, tests/channel_flows.rs); the plume
    // moves with it: v_s equals the Darcy velocity of the channel
    let darcy = run["darcy_velocity"][0].as_f64().unwrap();
    assert!(
        (v / darcy - 1.0).abs() < 0.005,
        "v_s {v} vs mean velocity {darcy}"
    );
    assert!((v / vs - 1.0).abs() < 0.03);
    assert!((m0 - 1.0).abs() < 1e-6, "{m0}");
    // a slab is uniform across the flow: D_T is withheld, and the run says why
    assert!(run.get("D_T").is_none(), "D_T of a slab: {}", run["D_T"]);
    assert!(
        run["notes"][0]
            .as_str()
            .is_some_and(|n| n.contains("D_T is not measured by a slab")),
        "{}",
        run["notes"]
    );
    // Pe = L v_s / d0 (eq 5.13) and D_L / d0 beside D_L
    let pe = run["plume_scales"]["peclet"].as_f64().unwrap();
    assert!((pe / (l * v / d0) - 1.0).abs() < 1e-12, "Pe {pe}");
    assert!((run["plume_scales"]["D_L_over_d0"].as_f64().unwrap() / d - 1.0).abs() < 1e-12);
    // the replay gives the same numbers from the recording
    let disp = json(&["analyze", "dispersion", r, "--json"]);
    assert_eq!(disp["D_L"], run["D_L"]);
    let seep = json(&["analyze", "seepage", r, "--json"]);
    assert_eq!(seep["seepage_velocity"]["L"], run["seepage_velocity"]["L"]);
    assert_eq!(json(&["analyze", "flow", r, "--json"])["D_L"], run["D_L"]);
    let _ = std::fs::remove_file(&rec);
}

#[test]
fn a_plume_reaching_the_edge_of_its_domain_stops_the_run() {
    let mut args = vec!["run", "taylor", "--no-record"];
    args.extend([
        "--set",
        "resolution.across=20",
        "--set",
        "transport.cells=[5,1]",
        "--set",
        "transport.source_cell=[2,0]",
        "--set",
        "transport.duration=4",
    ]);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(&args)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("plume reached the edge") && err.contains("transport.cells"),
        "{err}"
    );
}

#[test]
fn dispersion_scenes_refuse_what_they_cannot_do() {
    let err = |args: &[&str], needle: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
            .args(args)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {text}");
        assert!(text.contains(needle), "{args:?}: no '{needle}' in {text}");
    };
    err(
        &["run", "taylor", "--set", "transport.source_cell=[96,0]"],
        "transport.source_cell[0]",
    );
    err(
        &["run", "taylor", "--set", "transport.half_width=1e-3"],
        "transport.half_width",
    );
    err(
        &["run", "taylor", "--set", "transport.beta=1"],
        "transport.beta",
    );
    err(
        &["run", "taylor", "--set", "transport.problem=disk"],
        "slab",
    );
}

/// Frozen flow (issue 5): the plume carried through the frozen steady field gives the D of
/// full SPH and of eq 5.14, and at Sc = 1000 it needs a small share of the steps (the time
/// step is set by the transport, not by the sound speed and viscosity).
#[test]
#[ignore = "slow (about 3-5 min): cargo test --release --test suite -- --ignored dispersion::"]
fn frozen_flow_agrees_with_full_sph_and_takes_far_fewer_steps_at_sc_1000() {
    let run = |flow: &str, extra: &[&str]| {
        let mut args = vec!["run", "taylor", "--json", "--set"];
        let f = format!("numerics.transport_flow={flow}");
        args.push(&f);
        args.extend(COARSE);
        args.extend(extra);
        if !extra.contains(&"--out") {
            args.push("--no-record");
        }
        json(&args)
    };
    let (live, frozen) = (run("live", &[]), run("frozen", &[]));
    let (l, nu, d0, f) = (1e-3, 1e-6, 1e-6, 0.05);
    let taylor =
        poresph::exact::taylor_dispersion(l * poresph::exact::plates_mean_velocity(f, l, nu) / d0);
    let (dl, dfz) = (
        live["D_L"].as_f64().unwrap() / d0,
        frozen["D_L"].as_f64().unwrap() / d0,
    );
    eprintln!("taylor at 20 across: D/d0 live {dl:.4} ({:+.2}%), frozen {dfz:.4} ({:+.2}%) vs eq 5.14 {taylor:.4}", 100.0 * (dl / taylor - 1.0), 100.0 * (dfz / taylor - 1.0));
    assert!(
        (dfz / taylor - 1.0).abs() < 0.015 && (dfz / dl - 1.0).abs() < 0.01,
        "frozen {dfz}, live {dl}, eq 5.14 {taylor}"
    );
    assert!((frozen["plume_m0"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    // Sc = 1000: steps per second of plume, one second after the release (the flow before it
    // is the same live run in both)
    let per_second = |flow: &str| {
        let rec =
            std::env::temp_dir().join(format!("poresph-sc1000-{flow}-{}.mcap", std::process::id()));
        let r = rec.to_str().unwrap();
        let total = run(
            flow,
            &[
                "--set",
                "transport.d0=1e-9",
                "--set",
                "transport.duration=1",
                "--out",
                r,
            ],
        )["steps"]
            .as_u64()
            .unwrap();
        let released = common::release_event(r)["step"].as_u64().unwrap();
        let _ = std::fs::remove_file(&rec);
        total - released
    };
    let (sl, sf) = (per_second("live"), per_second("frozen"));
    eprintln!(
        "Sc = 1000 at 20 across: {sl} steps per second of plume live, {sf} frozen ({:.0}x)",
        sl as f64 / sf as f64
    );
    assert!(sl >= 40 * sf, "live {sl} vs frozen {sf} steps per second");
}

/// A frozen-flow tracer run: tracers keep the steady flow's seepage velocity (v_s = v / n, the
/// particles' mean velocity v / n_p times their share n_p / n of the pore) and the frozen field reproduces each particle's
/// own velocity where it starts.
#[test]
fn tracers_in_frozen_flow_move_at_the_seepage_velocity() {
    let args = [
        "run",
        "convection-square",
        "--no-record",
        "--json",
        "--set",
        "resolution.length=throat",
        "--set",
        "resolution.across=10",
        "--set",
        "tracers.duration=4",
        "--set",
        "numerics.transport_flow=frozen",
    ];
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let v = run["darcy_velocity"][0].as_f64().unwrap();
    // v_s = q / n: the particles' mean velocity times their share of the pore
    let n = run["porosity"]["nominal"].as_f64().unwrap();
    let rec = std::env::temp_dir().join(format!(
        "poresph-frozen-tracers-{}.mcap",
        std::process::id()
    ));
    let r = rec.to_str().unwrap();
    let mut with_rec: Vec<&str> = args
        .iter()
        .copied()
        .filter(|a| *a != "--no-record")
        .collect();
    with_rec.extend(["--out", r]);
    json(&with_rec);
    let seep = json(&["analyze", "seepage", r, "--json"]);
    let vs = seep["seepage_velocity"]["L"].as_f64().unwrap();
    eprintln!(
        "frozen tracers: v_s = {vs:.5e}, v / n = {:.5e} ({:+.2}%), {} steps",
        v / n,
        100.0 * (vs / (v / n) - 1.0),
        run["steps"]
    );
    assert!(
        (vs / (v / n) - 1.0).abs() < 0.01,
        "v_s {vs} vs v/n {}",
        v / n
    );
    let _ = std::fs::remove_file(&rec);
}

#[test]
fn eqs_5_11_and_5_14_reproduce_the_analytic_columns_of_table_5_1() {
    // L = 1 mm, nu = d0 = 1e-6 m^2/s (Sc = 1)
    let (l, nu, d0) = (1e-3, 1e-6, 1e-6);
    for row in common::csv_rows("taylor_dispersion.csv") {
        let f = common::num(&row, "F_m_s2");
        let vs = poresph::exact::plates_mean_velocity(f, l, nu);
        let d = poresph::exact::taylor_dispersion(l * vs / d0);
        let (vs_t, d_t) = (
            common::num(&row, "v_s_analytic"),
            common::num(&row, "D_over_d0_analytic"),
        );
        // the table prints 3-4 significant digits
        assert!(
            (vs / vs_t - 1.0).abs() < 2e-3 && (d / d_t - 1.0).abs() < 2e-3,
            "F = {f}: v_s {vs} vs {vs_t}, D/d0 {d} vs {d_t}"
        );
    }
}

#[test]
fn dispersion_through_the_square_array_levels_off_after_t_c_at_reduced_resolution() {
    // section 5.7 reduced (10 across the throat, 60 s of plume through the frozen steady flow;
    // the 15-across, 100 s run in the live flow is section_5_7_dispersion_reaches_a_plateau in
    // tests/suite/verification.rs)
    let rec = std::env::temp_dir().join(format!("poresph-disp-square-{}.mcap", std::process::id()));
    let r = rec.to_str().unwrap();
    let run = json(&[
        "run",
        "dispersion-square",
        "--set",
        "resolution.length=throat",
        "--set",
        "resolution.across=10",
        "--set",
        "transport.duration=60",
        "--set",
        "numerics.transport_flow=frozen",
        // the frozen flow takes long steps: record the plume's moments every other one
        "--set",
        "record.diagnostics_every=2",
        "--out",
        r,
        "--json",
    ]);
    let released = common::release_event(r)["time"].as_f64().unwrap();
    let window = |a: f64| {
        json(&[
            "analyze",
            "dispersion",
            r,
            "--from",
            &format!("{}", released + a),
            "--to",
            &format!("{}", released + a + 10.0),
            "--json",
        ])["D_L"]
            .as_f64()
            .unwrap()
    };
    let (early, late) = (window(5.0), [window(35.0), window(45.0)]);
    eprintln!("dispersion-square at 10 across: D_L {early:.3e} (5-15 s), {:.3e}, {:.3e} (35-45, 45-55 s); run D_L {:.3e}", late[0], late[1], run["D_L"].as_f64().unwrap());
    // growth before t_c = 25 s, a plateau after it
    assert!(early < 0.7 * late[0], "{early} vs {late:?}");
    assert!(
        (late[1] / late[0] - 1.0).abs() < 0.02,
        "no plateau: {late:?}"
    );
    // the plateau is the long-time coefficient: within 5% of the cell problem of the same
    // flow (an independent method: the steady closure problem, solved at the release;
    // measured -4.0% at this resolution)
    let cell = json(&["analyze", "dispersion", r, "--json"])["approach"]["D_L_cell"]
        .as_f64()
        .unwrap();
    eprintln!(
        "cell problem {cell:.3e}: plateau {:+.2}%",
        100.0 * (late[1] / cell - 1.0)
    );
    assert!((late[1] / cell - 1.0).abs() < 0.05, "{late:?} vs {cell}");
    assert!((run["plume_m0"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    let _ = std::fs::remove_file(&rec);
}
