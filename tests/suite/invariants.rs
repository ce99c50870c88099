//! Invariants: mass and particle count, periodic wrapping, determinism across thread counts.

use poresph::{load_scene, Simulation};

fn small_square() -> Simulation {
    Simulation::new(
        load_scene(
            "square-lattice",
            &[
                "resolution.length=\"cell\"".into(),
                "resolution.across=30".into(),
            ],
        )
        .unwrap(),
    )
}

#[test]
fn mass_and_particle_count_stay_constant_and_particles_stay_in_the_cell() {
    let mut sim = small_square();
    let n0 = sim.particles.n_fluid;
    let m0: f64 = sim.particles.mass[..n0].iter().sum();
    let mut ids0: Vec<u32> = sim.particles.id.clone();
    ids0.sort();
    for _ in 0..400 {
        sim.step(f64::INFINITY, false).unwrap();
    }
    let p = &sim.particles;
    assert_eq!(p.n_fluid, n0);
    let m1: f64 = p.mass[..p.n_fluid].iter().sum();
    assert!((m1 - m0).abs() <= 1e-12 * m0, "fluid mass {m0} -> {m1}");
    let mut ids: Vec<u32> = p.id.clone();
    ids.sort();
    assert_eq!(ids, ids0, "particles lost or duplicated");
    assert!(p.pos[0].iter().all(|&x| (0.0..sim.scene.lx).contains(&x)));
    assert!(p.pos[1].iter().all(|&y| (0.0..sim.scene.ly).contains(&y)));
    // mass of the density field: sum m/rho * rho over the cell equals the particle mass
    // right after a reset (eq 3.7), and densities stay within the 1% design band
    assert!(sim.max_density_deviation() < 0.02);
}

#[test]
fn one_and_two_threads_give_bitwise_identical_results() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = small_square();
            for k in 0..150 {
                sim.step(f64::INFINITY, k % 20 == 0).unwrap();
            }
            let p = &sim.particles;
            (
                p.id.clone(),
                p.pos[0].clone(),
                p.pos[1].clone(),
                p.vel[0].clone(),
                p.vel[1].clone(),
                p.rho.clone(),
                sim.diagnostics().drag,
            )
        })
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.0, b.0);
    for (u, v) in [
        (&a.1, &b.1),
        (&a.2, &b.2),
        (&a.3, &b.3),
        (&a.4, &b.4),
        (&a.5, &b.5),
    ] {
        assert!(u
            .iter()
            .zip(v.iter())
            .all(|(x, y)| x.to_bits() == y.to_bits()));
    }
    assert_eq!(format!("{:?}", a.6), format!("{:?}", b.6));
}

/// `run --json` at 1 and at 2 threads, wall time left out: every printed number equal (JSON
/// prints the shortest decimal that reads back to the same bits).
fn same_numbers_at_one_and_two_threads(args: &[&str]) {
    let run = |threads: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
            .args(args)
            .args(["--threads", threads, "--no-record", "--json"])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mut v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v.as_object_mut().unwrap().remove("wall_seconds");
        if let Some(c) = v.get_mut("cell_problem").and_then(|c| c.as_object_mut()) {
            c.remove("solve_seconds");
        }
        v
    };
    let (a, b) = (run("1"), run("2"));
    assert_eq!(a, b, "{args:?}: 1 and 2 threads differ");
}

#[test]
fn diffusion_is_deterministic_across_thread_counts() {
    // the direct solve (conjugate gradients, more carriers than one dot-product chunk), time
    // stepping, and a plume over a domain of 25 cells
    same_numbers_at_one_and_two_threads(&["run", "diffusivity-staggered"]);
    // the steady Stokes solve: the tensor's two loads on two threads or one
    same_numbers_at_one_and_two_threads(&[
        "run",
        "image",
        "--set",
        "resolution.across=8",
        "--set",
        "numerics.flow_solver=\"steady\"",
    ]);
    same_numbers_at_one_and_two_threads(&[
        "run",
        "diffusivity-square",
        "--set",
        "resolution.across=10",
        "--set",
        "resolution.length=\"throat\"",
        "--set",
        "transport.method=time",
        "--set",
        "time.steady_tol=1e-5",
    ]);
    same_numbers_at_one_and_two_threads(&[
        "run",
        "diffusion-moments-square",
        "--set",
        "resolution.across=10",
        "--max-steps",
        "400",
    ]);
}

#[test]
fn dispersion_and_frozen_flow_are_deterministic_across_thread_counts() {
    // a plume carried by the live flow, a plume carried through the frozen flow, tracers
    // through the frozen flow, and a cell problem in a steady flow
    same_numbers_at_one_and_two_threads(&[
        "run",
        "dispersion-square",
        "--set",
        "transport.start_at=0",
        "--set",
        "resolution.across=30",
        "--max-steps",
        "120",
    ]);
    same_numbers_at_one_and_two_threads(&[
        "run",
        "dispersion-tensor-square",
        "--set",
        "resolution.across=24",
    ]);
    same_numbers_at_one_and_two_threads(&[
        "run",
        "taylor",
        "--set",
        "resolution.across=20",
        "--set",
        "transport.start_at=2e-3",
        "--max-steps",
        "150",
    ]);
    same_numbers_at_one_and_two_threads(&[
        "run",
        "convection-square",
        "--set",
        "resolution.across=24",
        "--set",
        "numerics.transport_flow=frozen",
        "--set",
        "tracers.when=time",
        "--set",
        "tracers.at=0.05",
        "--max-steps",
        "300",
    ]);
}
