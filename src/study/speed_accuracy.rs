//! `poresph study speed-accuracy`: sweeps of resolution and of the choices that trade cost
//! for accuracy (kernel, h/dx, sound speed, density resets, time-step coefficients, time
//! stepping against the direct solve), each run timed and scored against a reference.

use crate::error::SceneError;
use crate::scene::voxels::sphere_array_overrides;
use serde::Serialize;

/// What a sweep measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Case {
    /// Poiseuille flow at t = 0.5 s against the series solution (eq 3.66): the largest error
    /// over the particles as a share of the peak velocity.
    Poiseuille,
    /// Square-lattice permeability (n = 0.5, Table 3.1 simulation 2) against the converged
    /// FEM k of the exact array (`exact::fem_cylinder_array_permeability`).
    SquarePermeability,
    /// Square-array d* (n = 0.6, S0 = 4000 1/m) against Rayleigh's formula.
    SquareDiffusivity,
    /// k_xx of a 1024-pixel picture of overlapping random disks
    /// (`media/overlapping-disks-1024.png`) against converged finite elements of the disks,
    /// resolutions across its critical throat: the steady solve against the explicit run (and
    /// lattice Boltzmann on the same disks with `--also`).
    ImagePermeability,
    /// k of the simple cubic array of spheres at c = 0.216 (`sphere-sc`, one load along x)
    /// against Zick & Homsy's K = 7.442, resolutions across the cell: the kernel and h/dx of
    /// the steady solve in 3D, and the explicit run.
    SpherePermeability,
    /// k_xx of the same array as a voxel volume (`volume`: 48 voxels a side, one load) against
    /// Zick & Homsy's k of the analytic array, resolutions across the critical throat: the
    /// steady solve, the explicit run, 96 and 128 voxels (and lattice Boltzmann on the same
    /// spheres' voxels with `--also`, benches/lbmpy/sphere-array-0.216.csv).
    VolumePermeability,
    /// The formation factor along x of the same voxel volume (`volume-diffusivity`: 48 voxels
    /// a side) against that of the analytic array by Rayleigh's formula, 1 / ((1 - c) d*),
    /// resolutions across the critical throat, and 96, 128 and 192 voxels (and PoreSpy's
    /// `tortuosity_fd` on the same voxels with `--also`, benches/porespy/sphere-array-0.216.csv).
    VolumeFormationFactor,
}

impl Case {
    pub fn name(self) -> &'static str {
        match self {
            Case::Poiseuille => "poiseuille",
            Case::SquarePermeability => "square-permeability",
            Case::SquareDiffusivity => "square-diffusivity",
            Case::ImagePermeability => "image-permeability",
            Case::SpherePermeability => "sphere-permeability",
            Case::VolumePermeability => "volume-permeability",
            Case::VolumeFormationFactor => "volume-formation-factor",
        }
    }
    fn scene(self) -> &'static str {
        match self {
            Case::Poiseuille => "poiseuille",
            Case::SquarePermeability => "square-lattice",
            Case::SquareDiffusivity => "diffusivity-square",
            Case::ImagePermeability => "image",
            Case::SpherePermeability => "sphere-sc",
            Case::VolumePermeability => "volume",
            Case::VolumeFormationFactor => "volume-diffusivity",
        }
    }
    fn base(self) -> Vec<String> {
        match self {
            Case::Poiseuille => vec!["time.end=0.5".into()],
            // its resolutions count across the cell, as the report's Table 3.1 does
            Case::SquarePermeability => vec!["resolution.length=\"cell\"".into()],
            Case::SquareDiffusivity => vec![],
            Case::ImagePermeability => vec![
                format!("geometry.image=\"{IMAGE_CASE_PICTURE}\""),
                "geometry.pixel_size=1e-6".into(),
                "drive.tensor=false".into(),
            ],
            Case::SpherePermeability => vec!["drive.tensor=false".into()],
            Case::VolumePermeability => {
                let mut o = sphere_array_overrides(VOLUME_CASE_SOLID_FRACTION, 48).to_vec();
                o.push("drive.tensor=false".into());
                o
            }
            Case::VolumeFormationFactor => {
                sphere_array_overrides(VOLUME_CASE_SOLID_FRACTION, 48).to_vec()
            }
        }
    }
}

/// The solid fraction of the simple cubic array of [`Case::VolumePermeability`] (that of
/// `sphere-sc`, a row of Zick & Homsy's table).
const VOLUME_CASE_SOLID_FRACTION: f64 = 0.216;

/// The picture of [`Case::ImagePermeability`] (compiled in; its FEM tensors in
/// `tests/data/fem_random_media.csv`).
pub const IMAGE_CASE_PICTURE: &str = "media/overlapping-disks-1024.png";

/// One choice swept over resolutions: scene overrides on top of the case's baseline.
#[derive(Debug, Clone, Serialize)]
pub struct Series {
    /// A label without commas (it is a CSV field and a legend entry).
    pub name: String,
    pub overrides: Vec<String>,
    pub resolutions: Vec<u32>,
    /// The run is judged at its end time whether or not its steady test passed (the explicit
    /// run's weakly compressible jitter can keep a fine 3D run from passing it); otherwise a
    /// run that is not steady by its end gives no result.
    pub judged_at_end: bool,
}

fn series(name: &str, overrides: &[&str], resolutions: &[u32]) -> Series {
    Series {
        name: name.to_string(),
        overrides: overrides.iter().map(|s| s.to_string()).collect(),
        resolutions: resolutions.to_vec(),
        judged_at_end: false,
    }
}

/// The explicit run of a 3D case to t = `end` s, judged there.
fn explicit_to(end: f64, resolutions: &[u32]) -> Series {
    Series {
        judged_at_end: true,
        ..series(
            &format!("explicit run to t = {end} s"),
            &[
                "numerics.flow_solver=\"explicit\"",
                &format!("time.end={end}"),
            ],
            resolutions,
        )
    }
}

/// The flow cases' series: the baseline at `baseline` resolutions, then kernel, h/dx, the two
/// sound speeds (`half_and_double_c`: label and override each), density resets and tau / 2 at
/// `r`.
fn flow_series(baseline: &[u32], r: &[u32], half_and_double_c: [(&str, &str); 2]) -> Vec<Series> {
    let [(half, half_set), (double, double_set)] = half_and_double_c;
    vec![
        series("quintic h = 2 dx (built-in)", &[], baseline),
        series(
            "the report's scheme (eq 3.18, no shifting)",
            &crate::study::stability::REPORT_SCHEME,
            r,
        ),
        series("cubic spline", &["resolution.kernel=cubic"], r),
        series("Wendland C2", &["resolution.kernel=wendland"], r),
        series("quintic h = 1.5 dx", &["resolution.h_over_dx=1.5"], r),
        series(half, &[half_set], r),
        series(double, &[double_set], r),
        series("no density reset", &["numerics.density_reset_every=0"], r),
        series(
            "tau / 2 (all of eqs 3.45-3.47)",
            &[
                "numerics.cfl=0.125",
                "numerics.force_coeff=0.125",
                "numerics.viscous_coeff=0.0625",
            ],
            r,
        ),
    ]
}

/// The built-in sweep of a case. The first series is the baseline (the built-in scene's
/// settings); `quick` keeps two coarse resolutions and three series (for the test suite).
pub fn plan(case: Case, quick: bool) -> Vec<Series> {
    let mut s = match case {
        Case::Poiseuille => flow_series(
            &[10, 20, 40, 80],
            &[10, 20, 40],
            [
                (
                    "c from eq 3.20 with lambda = 4% (c / 2)",
                    "fluid.lambda=0.04",
                ),
                (
                    "c from eq 3.20 with lambda = 0.25% (2 c)",
                    "fluid.lambda=0.0025",
                ),
            ],
        ),
        // (from 42 across: at 30 the step-to-step jitter of the Darcy velocity, 0.2-0.6%, keeps
        // the whole-window steady test from passing)
        Case::SquarePermeability => {
            let mut explicit = flow_series(
                &[42, 84, 168],
                &[42, 84],
                [
                    ("c = 0.0225 m/s (c / 2)", "fluid.sound_speed=0.0225"),
                    ("c = 0.09 m/s (2 c)", "fluid.sound_speed=0.09"),
                ],
            );
            // the explicit series step in time; the built-in solves the steady field
            explicit[0].name = "explicit run, quintic h = 2 dx".into();
            for x in &mut explicit {
                x.overrides.push("numerics.flow_solver=\"explicit\"".into());
            }
            let mut all = vec![series(
                "steady Stokes solve (built-in)",
                &[],
                // from 28: at 20 across the cell the throat holds 4 particles, refused
                &[28, 42, 84],
            )];
            all.extend(explicit);
            all
        }
        Case::SquareDiffusivity => {
            let r: &[u32] = &[10, 20];
            vec![
                series("direct solve quintic (built-in)", &[], &[10, 20, 40]),
                series("time stepping (eqs 4.5-4.8)", &["transport.method=time"], r),
                series("direct cubic spline", &["resolution.kernel=cubic"], r),
                series("direct Wendland C2", &["resolution.kernel=wendland"], r),
                series(
                    "direct quintic h = 1.5 dx",
                    &["resolution.h_over_dx=1.5"],
                    r,
                ),
                series(
                    "direct with the report's wall set-up",
                    &["transport.wall=report"],
                    r,
                ),
            ]
        }
        Case::ImagePermeability => vec![
            series("steady Stokes solve (built-in)", &[], &[8, 11, 15, 22]),
            series(
                "explicit run",
                &["numerics.flow_solver=\"explicit\""],
                &[8, 11, 15],
            ),
        ],
        Case::SpherePermeability => vec![
            series(
                "steady solve cubic h = 1.95 dx (built-in)",
                &[],
                // from 14: the cell must hold three supports with their skin
                &[14, 16, 20, 24, 32],
            ),
            series(
                "steady solve quintic h = 1.3 dx",
                &["resolution.kernel=quintic", "resolution.h_over_dx=1.3"],
                &[16, 20, 24],
            ),
            series(
                "steady solve Wendland C2 h = 1.95 dx",
                &["resolution.kernel=wendland"],
                &[16, 20, 24],
            ),
            explicit_to(1.5, &[14, 16, 20]),
        ],
        Case::VolumePermeability => {
            let finer = sphere_array_overrides(VOLUME_CASE_SOLID_FRACTION, 96);
            let finest = sphere_array_overrides(VOLUME_CASE_SOLID_FRACTION, 128);
            vec![
                // 11 across the throat is the coarsest: at 8 the cell is narrower than three
                // kernel supports
                series("steady solve (built-in)", &[], &[11, 15, 22]),
                explicit_to(1.5, &[11, 15]),
                series(
                    "steady solve 96 voxels a side",
                    &[&finer[0], &finer[1]],
                    &[11, 15, 22],
                ),
                series(
                    "steady solve 128 voxels a side",
                    &[&finest[0], &finest[1]],
                    &[15],
                ),
            ]
        }
        Case::VolumeFormationFactor => {
            let voxels = |n: usize| sphere_array_overrides(VOLUME_CASE_SOLID_FRACTION, n);
            let ([a, b], [c, d], [e, f]) = (voxels(96), voxels(128), voxels(192));
            vec![
                series("direct solve (built-in)", &[], &[10, 15, 20, 30]),
                series("direct solve 96 voxels a side", &[&a, &b], &[15, 20]),
                series("direct solve 128 voxels a side", &[&c, &d], &[20, 40]),
                series("direct solve 192 voxels a side", &[&e, &f], &[20]),
            ]
        }
    };
    if quick {
        s.truncate(3);
        for x in &mut s {
            x.resolutions.truncate(2);
        }
    }
    s
}

/// One run of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub case: &'static str,
    pub series: String,
    pub across: u32,
    pub particles: usize,
    pub steps: u64,
    pub particle_steps: f64,
    pub wall_seconds: f64,
    /// What the run gives: the profile error (poiseuille), k in m^2, or d*.
    pub value: f64,
    /// What it is scored against (NaN for Poiseuille: the value is already the error).
    pub reference: f64,
    /// |value / reference - 1| (the profile error for Poiseuille).
    pub error: f64,
    /// On the Pareto front of the case: no other run is both faster and more accurate.
    pub pareto: bool,
    /// Why a run gave no result, if it did not.
    pub failure: String,
}

/// A sweep's rows and its reference.
#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    pub case: &'static str,
    pub reference: f64,
    /// Uncertainty of a self-reference (the gap between the extrapolation and the finest run).
    pub reference_uncertainty: f64,
    pub reference_kind: String,
    pub rows: Vec<Row>,
}

/// One run: (value, particles, steps, wall seconds) or why it failed.
/// The scene of one run of a sweep: the case's scene and base, the series' overrides, the
/// resolution.
pub fn scene_of(case: Case, s: &Series, across: u32) -> Result<crate::Resolved, SceneError> {
    let mut o = case.base();
    o.extend(s.overrides.iter().cloned());
    o.push(format!("resolution.across={across}"));
    crate::scene::load_scene(case.scene(), &o)
}

/// One unrecorded run of `scene` as `run` does it, whichever its physics and dimension.
fn session_run(scene: crate::Resolved) -> Result<crate::run::session::Summary, String> {
    crate::run::session::execute(
        crate::run::session::Start::Fresh(scene),
        None,
        None,
        &mut crate::run::Quiet,
    )
    .map_err(|e| e.to_string())
}

fn run_one(case: Case, s: &Series, across: u32) -> Result<(f64, usize, u64, f64), String> {
    let scene = scene_of(case, s, across).map_err(|e| e.to_string())?;
    match case {
        Case::SquareDiffusivity => {
            let mut sim = crate::solver::diffusion::DiffusionSim::new(scene);
            let n = sim.particles.len();
            let r = crate::run::run_diffusion(&mut sim, None, &mut crate::run::Quiet)
                .map_err(|e| e.to_string())?;
            let d = r.d_star.ok_or("no d* computed")?;
            Ok((d.xx, n, r.steps, r.wall_seconds))
        }
        // the session's run, as `run volume-diffusivity` does it; F along the first axis
        Case::VolumeFormationFactor => {
            let summary = match session_run(scene)? {
                crate::run::session::Summary::Diffusion(d) => d,
                crate::run::session::Summary::Flow(_) => return Err("not a diffusion run".into()),
            };
            let f = summary
                .formation_factor
                .as_ref()
                .and_then(|f| f.first().copied())
                .ok_or("no formation factor")?;
            Ok((f, summary.carriers, summary.steps, summary.wall_seconds))
        }
        // space: the session's run, whichever the dimension
        Case::SpherePermeability | Case::VolumePermeability => {
            let summary = match session_run(scene)? {
                crate::run::session::Summary::Flow(f) => f,
                crate::run::session::Summary::Diffusion(_) => return Err("not a flow run".into()),
            };
            if !summary.steady && !s.judged_at_end {
                return Err(format!("not steady by t = {:.3} s", summary.time));
            }
            let k = summary.permeability.ok_or("no permeability")?;
            let n = summary.particles.fluid + summary.particles.boundary;
            Ok((k, n, summary.steps, summary.wall_seconds))
        }
        Case::Poiseuille | Case::SquarePermeability | Case::ImagePermeability => {
            let mut sim = crate::Simulation::new(scene);
            let n = sim.particles.len();
            let out = crate::run::run(&mut sim, None, &mut crate::run::Quiet)
                .map_err(|e| e.to_string())?;
            let summary = crate::run::summarise(&sim, &out);
            let v = match case {
                Case::Poiseuille => summary.profile_error.ok_or("no profile error")?,
                _ => {
                    if !summary.steady {
                        return Err(format!("not steady by t = {:.3} s", summary.time));
                    }
                    summary.permeability.ok_or("no permeability")?
                }
            };
            Ok((v, n, sim.step, out.wall_seconds))
        }
    }
}

/// What a case's runs are scored against: (value, uncertainty, what it is), read at the scene
/// of the sweep's first planned run (the medium does not depend on the resolution).
fn reference(case: Case, series: &[Series]) -> (f64, f64, String) {
    if case == Case::Poiseuille {
        return (
            f64::NAN,
            0.0,
            "eq 3.66 (series solution) at t = 0.5 s; error = max |u - u_exact| / u_peak".into(),
        );
    }
    let first = series
        .first()
        .and_then(|s| s.resolutions.first().map(|&r| scene_of(case, s, r)));
    let scene = match first {
        Some(Ok(scene)) => scene,
        Some(Err(e)) => return (f64::NAN, f64::NAN, format!("no reference: {e}")),
        None => return (f64::NAN, f64::NAN, "no reference: no runs planned".into()),
    };
    let (lx, ly, n) = (scene.lx, scene.ly, scene.nominal_porosity);
    let found = match case {
        Case::Poiseuille => unreachable!("returned above"),
        Case::SquareDiffusivity => Some((
            crate::exact::rayleigh_square_d_star(n),
            format!("Rayleigh's formula at n = {n}"),
        )),
        Case::ImagePermeability => crate::exact::fem_random_medium(IMAGE_CASE_PICTURE).map(|m| {
            (
                m.k[0] * lx * ly,
                format!("converged FEM of the disks of {IMAGE_CASE_PICTURE} (tools/fem/periodic_disks.py)"),
            )
        }),
        // the analytic array, also for its voxels (whose porosity is the staircase's)
        Case::SpherePermeability | Case::VolumePermeability => {
            let c = VOLUME_CASE_SOLID_FRACTION;
            crate::exact::zick_homsy_simple_cubic_k(c, lx).map(|k| {
                (
                    k,
                    format!("L^3 / (6 pi a K), K: Zick & Homsy 1982, Table 2, the analytic array at c = {c}"),
                )
            })
        }
        Case::VolumeFormationFactor => {
            let c = VOLUME_CASE_SOLID_FRACTION;
            Some((
                1.0 / ((1.0 - c) * crate::exact::simple_cubic_d_star(c, 0.0)),
                format!("1 / ((1 - c) d*), d*: Rayleigh 1892 (McKenzie et al. 1978), the analytic array at c = {c}"),
            ))
        }
        // the converged FEM k of the exact array (tools/fem), as the verify cases have it
        Case::SquarePermeability => {
            crate::exact::cylinder_array_permeability("square", n, lx, ly).and_then(|(k, from)| {
                (from == crate::exact::CylinderArraySource::Fem).then(|| {
                    (
                        k,
                        format!("converged FEM of the exact square array at n = {n} (tools/fem)"),
                    )
                })
            })
        }
    };
    match found {
        Some((value, kind)) => (value, 0.0, kind),
        None => (f64::NAN, f64::NAN, "no reference at this scene".into()),
    }
}

/// Marks the runs no other run beats in both wall time and error.
pub fn mark_pareto(rows: &mut [Row]) {
    let pts: Vec<(f64, f64)> = rows.iter().map(|r| (r.wall_seconds, r.error)).collect();
    for (i, r) in rows.iter_mut().enumerate() {
        let (t, e) = pts[i];
        r.pareto = t.is_finite()
            && e.is_finite()
            && !pts
                .iter()
                .enumerate()
                .any(|(j, &(tj, ej))| j != i && tj <= t && ej <= e && (tj < t || ej < e));
    }
}

/// Runs the sweep, `jobs` runs at a time (each on one thread, so timings compare).
pub fn run(case: Case, series: &[Series], jobs: usize, progress: &(dyn Fn(&str) + Sync)) -> Sweep {
    let work: Vec<(usize, u32)> = series
        .iter()
        .enumerate()
        .flat_map(|(k, s)| s.resolutions.iter().map(move |&r| (k, r)))
        .collect();
    let results: Vec<Result<(f64, usize, u64, f64), String>> =
        super::one_thread_each(&work, jobs, &|&(k, r)| {
            let res = run_one(case, &series[k], r);
            let what = match &res {
                Ok((v, n, steps, w)) => {
                    format!("{v:.6e} ({n} particles, {steps} steps, {w:.1} s)")
                }
                Err(e) => format!("failed: {e}"),
            };
            progress(&format!(
                "{}: {} at {r} across: {what}",
                case.name(),
                series[k].name
            ));
            res
        });
    let (reference, uncertainty, kind) = reference(case, series);
    let mut rows: Vec<Row> = work
        .iter()
        .zip(results)
        .map(|(&(k, across), r)| {
            let (value, particles, steps, wall, failure) = match r {
                Ok((v, n, s, w)) => (v, n, s, w, String::new()),
                Err(e) => (f64::NAN, 0, 0, f64::NAN, e),
            };
            let error = if case == Case::Poiseuille {
                value
            } else {
                (value / reference - 1.0).abs()
            };
            Row {
                case: case.name(),
                series: series[k].name.clone(),
                across,
                particles,
                steps,
                particle_steps: particles as f64 * steps as f64,
                wall_seconds: wall,
                value,
                reference,
                error,
                pareto: false,
                failure,
            }
        })
        .collect();
    mark_pareto(&mut rows);
    Sweep {
        case: case.name(),
        reference,
        reference_uncertainty: uncertainty,
        reference_kind: kind,
        rows,
    }
}

/// A run of another code on a sweep's case (lattice Boltzmann on the same picture, say),
/// charted beside ours and scored against the same reference.
#[derive(Debug, Clone)]
pub struct OtherRun {
    pub series: String,
    /// Its resolution in its own terms (lattice nodes across the cell, say).
    pub across: u32,
    pub particles: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub value: f64,
}

/// Adds other codes' runs to a sweep and marks the Pareto front again over all.
pub fn add_other_runs(sweep: &mut Sweep, runs: &[OtherRun]) {
    for r in runs {
        sweep.rows.push(Row {
            case: sweep.case,
            series: r.series.clone(),
            across: r.across,
            particles: r.particles,
            steps: r.steps,
            particle_steps: r.particles as f64 * r.steps as f64,
            wall_seconds: r.wall_seconds,
            value: r.value,
            reference: sweep.reference,
            error: (r.value / sweep.reference - 1.0).abs(),
            pareto: false,
            failure: String::new(),
        });
    }
    mark_pareto(&mut sweep.rows);
}

/// The runs of a speed-accuracy sweep, one row each.
pub fn speed_accuracy_frame(
    rows: &[Row],
) -> polars::prelude::PolarsResult<polars::prelude::DataFrame> {
    use polars::prelude::*;
    let f = |g: &dyn Fn(&Row) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    df!(
        "case" => rows.iter().map(|r| r.case).collect::<Vec<&str>>(),
        "series" => rows.iter().map(|r| r.series.as_str()).collect::<Vec<&str>>(),
        "across" => rows.iter().map(|r| r.across).collect::<Vec<u32>>(),
        "particles" => rows.iter().map(|r| r.particles as u64).collect::<Vec<u64>>(),
        "steps" => rows.iter().map(|r| r.steps).collect::<Vec<u64>>(),
        "particle_steps" => f(&|r| r.particle_steps),
        "wall_seconds" => f(&|r| r.wall_seconds),
        "value" => f(&|r| r.value),
        "reference" => f(&|r| r.reference),
        "error" => f(&|r| r.error),
        "pareto" => rows.iter().map(|r| r.pareto).collect::<Vec<bool>>(),
        "failure" => rows.iter().map(|r| r.failure.as_str()).collect::<Vec<&str>>(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(t: f64, e: f64) -> Row {
        Row {
            case: "x",
            series: String::new(),
            across: 0,
            particles: 0,
            steps: 0,
            particle_steps: 0.0,
            wall_seconds: t,
            value: 0.0,
            reference: 0.0,
            error: e,
            pareto: false,
            failure: String::new(),
        }
    }

    #[test]
    fn pareto_front_keeps_only_undominated_runs() {
        let mut rows = vec![
            row(1.0, 0.1),
            row(2.0, 0.05),
            row(2.5, 0.08),
            row(4.0, 0.01),
            row(5.0, 0.01),
            row(f64::NAN, f64::NAN),
        ];
        mark_pareto(&mut rows);
        let front: Vec<bool> = rows.iter().map(|r| r.pareto).collect();
        assert_eq!(front, vec![true, true, false, true, false, false]);
    }

    /// Every run a sweep plans is a scene that resolves: a typo in an override or a resolution
    /// below what the cell holds fails here, not an hour into the sweep; and each case has its
    /// reference, the same in the quick plan as in the full one.
    #[test]
    fn every_planned_run_resolves() {
        use clap::ValueEnum;
        for &case in Case::value_variants() {
            for s in plan(case, false) {
                for &across in &s.resolutions {
                    if let Err(e) = scene_of(case, &s, across) {
                        panic!("{} / {} at {across}: {e}", case.name(), s.name);
                    }
                }
            }
            // and every case but Poiseuille (scored by its own profile error) has a reference
            let (value, _, kind) = reference(case, &plan(case, false));
            assert!(
                value.is_finite() == (case != Case::Poiseuille),
                "{}: {value} ({kind})",
                case.name()
            );
            assert_eq!(
                reference(case, &plan(case, true)).0.to_bits(),
                value.to_bits()
            );
        }
    }
}
