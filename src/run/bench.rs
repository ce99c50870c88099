//! `poresph bench`: pair interactions and particle-steps per second of a scene, as text lines
//! (BENCHMARKS.md holds the figures).

use crate::error::RunError;
use crate::solver::Simulation;
use std::fmt::Write;

/// Diffusion scenes: pair terms and concentration updates (carriers x cells) per second of
/// the time stepping, and for diffusivity problems the wall time of the direct solve.
fn bench_diffusion(
    scene: &crate::Resolved,
    timing: Timing,
    threads: usize,
) -> Result<String, RunError> {
    let mut out = String::new();
    let t_build = std::time::Instant::now();
    let mut sim = crate::solver::diffusion::DiffusionSim::new(scene.clone());
    let build = t_build.elapsed().as_secs_f64();
    let steps = timing.steps;
    let repeats = timed_repeats(timing.repeats, || {
        let pairs0 = sim.pair_evaluations;
        let t0 = std::time::Instant::now();
        for _ in 0..steps {
            sim.step(f64::INFINITY);
        }
        Ok((
            t0.elapsed().as_secs_f64(),
            (sim.pair_evaluations - pairs0) as f64,
        ))
    })?;
    let (secs, pairs) = (repeats.wall, repeats.pairs);
    let values = sim.fields.iter().map(|f| f.len()).sum::<usize>() as f64;
    let _ = write!(out,
        "{} threads={} carriers={} cells={:?} steps={} setup={:.3}s wall={:.3}s  pair-terms/s={:.3e}  concentration-updates/s={:.3e}",
        scene.name,
        threads,
        sim.n_active,
        sim.cells,
        steps,
        build,
        secs,
        pairs / secs,
        values * steps as f64 / secs
    );
    if scene
        .transport
        .as_ref()
        .is_some_and(|t| t.problem == crate::data::TransportProblem::Diffusivity)
    {
        let mut direct = crate::solver::diffusion::DiffusionSim::new(scene.clone());
        let t1 = std::time::Instant::now();
        let it = direct.solve_steady(1e-12, 1_000_000, &crate::solver::Status::default());
        let _ = write!(
            out,
            "  direct-solve={:.3}s ({:?} CG iterations)",
            t1.elapsed().as_secs_f64(),
            it
        );
    }
    out.push('\n');
    out.push_str(&repeats.line());
    Ok(out)
}

/// The plume in the live flow and in the frozen flow from the same settled state, each for
/// `plume` simulated seconds: steps, mean tau and simulated seconds per wall second.
fn bench_frozen(
    scene: &crate::Resolved,
    threads: usize,
    settle: f64,
    plume: f64,
) -> Result<String, RunError> {
    let mut out = String::new();
    let mut sim = Simulation::new(scene.clone());
    sim.advance_to(settle)?;
    let rate = |sim: &mut Simulation| -> Result<(f64, u64, f64), RunError> {
        sim.release_source();
        let (t0, s0, w0) = (sim.time, sim.step, std::time::Instant::now());
        sim.advance_to(t0 + plume)?;
        let wall = w0.elapsed().as_secs_f64();
        Ok((plume / wall, sim.step - s0, plume / (sim.step - s0) as f64))
    };
    let (live, n_live, tau_live) = rate(&mut sim)?;
    sim.freeze();
    let (frozen, n_frozen, tau_frozen) = rate(&mut sim)?;
    let cells = sim.dispersal.as_ref().map_or([0, 0], |d| d.values.cells);
    let _ = writeln!(out,
        "{} threads={} d0={:.1e} cells={cells:?} settled {settle} s, {plume} s of plume each  live: {n_live} steps (tau {tau_live:.3e} s) {live:.3e} simulated-s/wall-s  frozen: {n_frozen} steps (tau {tau_frozen:.3e} s) {frozen:.3e} simulated-s/wall-s  frozen speed-up={:.0}x ({:.0}x fewer steps)",
        scene.name,
        threads,
        scene.transport.as_ref().map_or(0.0, |t| t.d0),
        frozen / live,
        n_live as f64 / n_frozen as f64
    );
    Ok(out)
}

/// How a bench is timed: `steps` steps, `repeats` times in a row on the same run (flow and
/// diffusion scenes; a `--settle` plume bench times one plume in each flow and refuses repeats).
#[derive(Debug, Clone, Copy)]
pub struct Timing {
    pub steps: u64,
    pub repeats: u32,
}

pub fn bench(
    scene: &crate::Resolved,
    timing: Timing,
    threads: usize,
    settle: f64,
    plume: f64,
) -> Result<String, RunError> {
    if scene.physics == crate::scene::Physics::Diffusion {
        return bench_diffusion(scene, timing, threads);
    }
    if scene.physics == crate::scene::Physics::Dispersion && settle > 0.0 {
        return bench_frozen(scene, threads, settle, plume);
    }
    if scene.dimension() == 3 {
        return bench_flow(Simulation::<3>::from_scene(scene.clone()), timing, threads);
    }
    let mut sim = Simulation::new(scene.clone());
    if scene.physics == crate::scene::Physics::Dispersion {
        sim.release_source();
    }
    bench_flow(sim, timing, threads)
}

/// The median of the timed repeats (the lower middle of an even count), and their minimum.
fn median_and_min(walls: &[f64]) -> (usize, f64) {
    let mut order: Vec<usize> = (0..walls.len()).collect();
    order.sort_by(|&a, &b| walls[a].total_cmp(&walls[b]));
    (order[(walls.len() - 1) / 2], walls[order[0]])
}

/// The timed repeats of a bench: each wall time, and the median repeat's wall and pair count.
struct Repeats {
    walls: Vec<f64>,
    wall: f64,
    pairs: f64,
    fastest: f64,
}

impl Repeats {
    /// The line listing every repeat, empty for a single one.
    fn line(&self) -> String {
        if self.walls.len() < 2 {
            return String::new();
        }
        let list: Vec<String> = self.walls.iter().map(|w| format!("{w:.3}")).collect();
        format!(
            "  repeats={} wall median={:.3}s min={:.3}s (each: {})\n",
            self.walls.len(),
            self.wall,
            self.fastest,
            list.join(" ")
        )
    }
}

/// Runs `time_once` (wall seconds and pair evaluations of one timed block) `repeats` times in
/// a row and keeps the median repeat: a shared machine's speed wanders by tens of percent
/// within minutes.
fn timed_repeats(
    repeats: u32,
    mut time_once: impl FnMut() -> Result<(f64, f64), RunError>,
) -> Result<Repeats, RunError> {
    let mut walls = Vec::new();
    let mut pair_counts = Vec::new();
    for _ in 0..repeats.max(1) {
        let (wall, pairs) = time_once()?;
        walls.push(wall);
        pair_counts.push(pairs);
    }
    let (median, fastest) = median_and_min(&walls);
    Ok(Repeats {
        wall: walls[median],
        pairs: pair_counts[median],
        fastest,
        walls,
    })
}

/// The explicit step's throughput of a flow in D dimensions.
fn bench_flow<const D: usize>(
    mut sim: Simulation<D>,
    timing: Timing,
    threads: usize,
) -> Result<String, RunError>
where
    Simulation<D>: crate::solver::flow::StepHooks,
{
    let mut out = String::new();
    // warm up: let the neighbour lists settle
    for _ in 0..20 {
        sim.step(f64::INFINITY, false)?;
    }
    let steps = timing.steps;
    let repeats = timed_repeats(timing.repeats, || {
        let pairs0 = sim.pair_evaluations;
        let t0 = std::time::Instant::now();
        for _ in 0..steps {
            sim.step(f64::INFINITY, false)?;
        }
        Ok((
            t0.elapsed().as_secs_f64(),
            (sim.pair_evaluations - pairs0) as f64,
        ))
    })?;
    let (secs, pairs) = (repeats.wall, repeats.pairs);
    let n = sim.particles.len() as f64;
    let nf = sim.particles.n_fluid as f64;
    let _ = writeln!(out,
        "{} threads={} particles={} (fluid {}) steps={} wall={:.3}s  pair-interactions/s={:.3e}  particle-steps/s={:.3e}  fluid-particle-steps/s={:.3e}  neighbour-builds={}",
        sim.scene.name,
        threads,
        n,
        nf,
        steps,
        secs,
        pairs / secs,
        n * steps as f64 / secs,
        nf * steps as f64 / secs,
        sim.neighbor_builds()
    );
    out.push_str(&repeats.line());
    if let Some(d) = sim.dispersal.as_ref() {
        let _ = writeln!(
            out,
            "  concentration-updates/s={:.3e} ({} values: fluid particles x {:?} cells)",
            d.values.values.len() as f64 * steps as f64 / secs,
            d.values.values.len(),
            d.values.cells
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::{median_and_min, timed_repeats};

    #[test]
    fn the_repeats_report_the_median_wall_with_its_own_pair_count() {
        let blocks = [(3.0, 30.0), (1.0, 10.0), (2.0, 21.0)];
        let mut next = blocks.iter();
        let r = timed_repeats(3, || Ok(*next.next().unwrap())).unwrap();
        assert_eq!((r.wall, r.pairs, r.fastest), (2.0, 21.0, 1.0));
        assert_eq!(
            r.line(),
            "  repeats=3 wall median=2.000s min=1.000s (each: 3.000 1.000 2.000)\n"
        );
        let one = timed_repeats(1, || Ok((4.0, 8.0))).unwrap();
        assert_eq!((one.wall, one.pairs, one.line()), (4.0, 8.0, String::new()));
    }

    #[test]
    fn the_median_repeat_is_the_middle_one_and_the_lower_middle_of_an_even_count() {
        assert_eq!(median_and_min(&[3.0, 1.0, 2.0]), (2, 1.0));
        assert_eq!(median_and_min(&[4.0, 1.0, 3.0, 2.0]), (3, 1.0));
        assert_eq!(median_and_min(&[5.0]), (0, 5.0));
    }
}
