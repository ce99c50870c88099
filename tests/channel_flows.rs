//! Couette and Poiseuille flow against the series solutions (eqs 3.64 and 3.66), section 3.4.1.

use poresph::{load_scene, Simulation};

/// Profile errors (fraction of the peak velocity) at the given times.
fn errors(scene: &str, across: u32, times: &[f64]) -> Vec<f64> {
    let s = load_scene(scene, &[format!("resolution.across={across}")]).unwrap();
    let mut sim = Simulation::new(s);
    times
        .iter()
        .map(|&t| {
            sim.advance_to(t).unwrap();
            sim.profile_error().unwrap()
        })
        .collect()
}

const TIMES: [f64; 5] = [0.02, 0.05, 0.1, 0.3, 1.5];

#[test]
fn couette_transient_and_steady_within_half_a_percent_at_50_across() {
    let e = errors("couette", 50, &TIMES);
    eprintln!("couette 50 across: {e:?}");
    for (t, e) in TIMES.iter().zip(&e) {
        assert!(
            *e < 0.005,
            "couette at t = {t}: error {:.3}% of u0",
            100.0 * e
        );
    }
}

#[test]
fn couette_within_two_percent_at_20_across() {
    let e = errors("couette", 20, &TIMES);
    eprintln!("couette 20 across: {e:?}");
    for (t, e) in TIMES.iter().zip(&e) {
        assert!(
            *e < 0.02,
            "couette at t = {t}: error {:.3}% of u0",
            100.0 * e
        );
    }
}

#[test]
fn poiseuille_transient_and_steady_within_half_a_percent_at_50_across() {
    let e = errors("poiseuille", 50, &TIMES);
    eprintln!("poiseuille 50 across: {e:?}");
    for (t, e) in TIMES.iter().zip(&e) {
        assert!(
            *e < 0.005,
            "poiseuille at t = {t}: error {:.3}% of the peak",
            100.0 * e
        );
    }
}

#[test]
fn poiseuille_error_falls_with_resolution() {
    // During the transient the error falls steadily with resolution; at steady state it
    // falls from 20 to 30 across and then levels off near 0.35% of the peak (measured:
    // 0.80%, 0.35%, 0.35% at 20, 30, 50 across), inside the report's 0.7% at 50 across.
    let at = [0.1, 1.5];
    let coarse = errors("poiseuille", 20, &at);
    let mid = errors("poiseuille", 30, &at);
    let fine = errors("poiseuille", 50, &at);
    eprintln!("poiseuille errors at t = {at:?}: 20 across {coarse:?}, 30 across {mid:?}, 50 across {fine:?}");
    assert!(
        coarse[0] < 0.02 && coarse[1] < 0.02,
        "20 across: {coarse:?}"
    );
    assert!(
        mid[0] < coarse[0] && fine[0] < mid[0],
        "no convergence in the transient: {} {} {}",
        coarse[0],
        mid[0],
        fine[0]
    );
    assert!(
        fine[1] < 0.5 * coarse[1],
        "steady error at 50 across {} not below half that at 20 across {}",
        fine[1],
        coarse[1]
    );
    assert!(fine[1] < 0.005);
}
