//! The studies of issue 5: stability where methods fail (every failure mode classified as
//! the report predicts, by the detectors every run uses) and speed against accuracy (a
//! quick Poiseuille sweep through the CLI: CSV, PNG and SVG written, error falling with
//! resolution, the Pareto front holding the fastest and the most accurate run).

use poresph::study::{speed_accuracy as sa, stability as st};

#[test]
fn every_failure_mode_ends_as_the_report_predicts() {
    let modes = st::failure_modes();
    let results = st::run(&modes, 2, &|_| {});
    let mut wrong = vec![];
    for r in &results {
        eprintln!(
            "{:<90} expected {:<8} got {:<8} step {:>5}  {}",
            r.mode,
            r.expected.name(),
            r.outcome.name(),
            r.step,
            r.diagnostic.chars().take(160).collect::<String>()
        );
        if r.outcome != r.expected {
            wrong.push(r.mode);
        }
    }
    assert!(wrong.is_empty(), "unexpected outcomes: {wrong:?}");
    // the detector names the likely cause
    let cause = |mode_start: &str| {
        results
            .iter()
            .find(|r| r.mode.starts_with(mode_start))
            .unwrap()
            .diagnostic
            .clone()
    };
    assert!(cause("p = c^2 (rho - rho0)").contains("tensile instability"));
    assert!(cause("cubic spline").contains("kernel cubic"));
    assert!(cause("eq 3.45 beyond").contains("numerics.cfl = 1"));
    assert!(cause("eq 3.47 beyond").contains("time step beyond the stable limit"));
    assert!(cause("eq 4.4 beyond").contains("eq 4.4"));
    assert!(cause("sound speed 0.01").contains("sound speed"));
    assert!(cause("under-resolved").contains("pore throat"));
}

/// eq 3.47: every kernel is stable at the report's 0.125 (with h' = support / 3) and
/// unstable at twice that; below the limit the runs are clean.
#[test]
fn the_viscous_step_limit_holds_for_every_kernel() {
    let grid = st::coefficient_grid();
    let cases: Vec<st::Case> = grid.iter().map(|g| g.case.clone()).collect();
    let results = st::run(&cases, 2, &|_| {});
    for (g, r) in grid.iter().zip(&results) {
        eprintln!(
            "{:<70} {:<8} step {}",
            r.overrides,
            r.outcome.name(),
            r.step
        );
        let coeff = g.coeff;
        if coeff <= 0.125 {
            assert_eq!(
                r.outcome,
                st::Outcome::Stable,
                "{}: {}",
                r.overrides,
                r.diagnostic
            );
        }
        if coeff >= 0.25 {
            assert_eq!(r.outcome, st::Outcome::Unstable, "{}", r.overrides);
        }
    }
}

#[test]
fn speed_accuracy_quick_sweep_writes_its_table_and_charts() {
    let dir = std::env::temp_dir().join(format!("poresph-study-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args([
            "study",
            "speed-accuracy",
            "--case",
            "poiseuille",
            "--quick",
            "--jobs",
            "2",
            "--out",
            dir.to_str().unwrap(),
            "--size",
            "800x500",
            "--font-scale",
            "1.2",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for ext in ["csv", "png", "svg"] {
        let p = dir.join(format!("speed-accuracy-poiseuille.{ext}"));
        assert!(
            std::fs::metadata(&p)
                .map(|m| m.len() > 500)
                .unwrap_or(false),
            "{} missing or empty",
            p.display()
        );
    }
    // the chart at the size asked for
    let png = image::open(dir.join("speed-accuracy-poiseuille.png")).unwrap();
    assert_eq!((png.width(), png.height()), (800, 500));
    let svg = std::fs::read_to_string(dir.join("speed-accuracy-poiseuille.svg")).unwrap();
    assert!(
        svg.contains("width=\"800\"") && svg.contains("height=\"500\""),
        "svg size"
    );
    let csv = std::fs::read_to_string(dir.join("speed-accuracy-poiseuille.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| {
            l.split(',')
                .map(|s| s.trim_matches('"').to_string())
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 6, "three series at two resolutions: {csv}");
    let f = |r: &Vec<String>, n: &str| r[col(n)].parse::<f64>().unwrap();
    // the baseline's error falls with resolution (eq 3.66)
    let base: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[col("series")].contains("built-in"))
        .collect();
    assert!(f(base[1], "error") < 0.6 * f(base[0], "error"), "{csv}");
    assert!(f(base[1], "error") < 0.02, "{csv}");
    // the fastest and the most accurate runs are on the Pareto front
    let fastest = rows
        .iter()
        .min_by(|a, b| f(a, "wall_seconds").total_cmp(&f(b, "wall_seconds")))
        .unwrap();
    let best = rows
        .iter()
        .min_by(|a, b| f(a, "error").total_cmp(&f(b, "error")))
        .unwrap();
    assert_eq!(fastest[col("pareto")], "true");
    assert_eq!(best[col("pareto")], "true");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_built_in_plans_cover_the_choices_the_issue_names() {
    let names: Vec<String> = [
        sa::Case::Poiseuille,
        sa::Case::SquarePermeability,
        sa::Case::SquareDiffusivity,
    ]
    .iter()
    .flat_map(|&c| sa::plan(c, false))
    .map(|s| s.overrides.join(" "))
    .collect();
    for key in [
        "resolution.kernel=cubic",
        "resolution.kernel=wendland",
        "resolution.h_over_dx",
        "fluid.",
        "numerics.density_reset_every",
        "numerics.viscous_coeff",
        "transport.method=time",
    ] {
        assert!(
            names.iter().any(|n| n.contains(key)),
            "no series varies {key}"
        );
    }
}
