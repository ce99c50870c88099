//! `poresph study stability`: the known failure modes run for a bounded number of steps and
//! classified as stable, noisy or unstable by the same detectors every `run` uses
//! ([`crate::run::quality_warnings`], [`crate::run::resolution_warning`] and the stops of
//! `Simulation::check_stability` and `DiffusionSim::check`).

use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    Stable,
    Noisy,
    Unstable,
}

impl Outcome {
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Stable => "stable",
            Outcome::Noisy => "noisy",
            Outcome::Unstable => "unstable",
        }
    }
}

/// One run of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Case {
    /// The failure mode (or its control).
    pub mode: &'static str,
    pub scene: &'static str,
    pub overrides: Vec<String>,
    pub max_steps: u64,
    /// What the report (or the method's theory) predicts.
    pub expected: Outcome,
}

/// What a case did.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    pub mode: &'static str,
    pub scene: &'static str,
    pub overrides: String,
    pub expected: Outcome,
    pub outcome: Outcome,
    /// Step at which it stopped (unstable) or its last step.
    pub step: u64,
    /// The detector that tripped, with its figures; empty when stable.
    pub diagnostic: String,
    pub wall_seconds: f64,
}

/// The failure modes are those of the report's scheme: its flow cases run with eq 3.18 and
/// without particle shifting (the built-in numerics differ; see docs/numerics.md, Long runs).
pub const REPORT_SCHEME: [&str; 3] = [
    "numerics.background_pressure=1",
    "numerics.shifting=0",
    "numerics.flow_solver=\"explicit\"",
];

fn case(
    mode: &'static str,
    scene: &'static str,
    overrides: &[&str],
    max_steps: u64,
    expected: Outcome,
) -> Case {
    let report = if scene.starts_with("diffusion") {
        &[][..]
    } else {
        &REPORT_SCHEME[..]
    };
    Case {
        mode,
        scene,
        overrides: report
            .iter()
            .chain(overrides)
            .map(|s| s.to_string())
            .collect(),
        max_steps,
        expected,
    }
}

/// The failure modes of sections 3.2.1, 3.2.6, 3.3 and 4.2, each with a control that differs
/// only in the setting at fault.
pub fn failure_modes() -> Vec<Case> {
    use Outcome::*;
    // the square lattice of Table 3.1 (n = 0.5, Re ~ 0.1) at 42 across, past any steady test
    let sq: &[&str] = &[
        "resolution.length=\"cell\"",
        "resolution.across=42",
        "time.steady_window=100",
    ];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        sq.iter().copied().chain(extra.iter().copied()).collect()
    };
    vec![
        case("control: quintic spline, eq 3.18 (the square lattice of Table 3.1)", "square-lattice", &with(&[]), 1500, Stable),
        case("cubic spline at low Re (section 3.2.6)", "square-lattice", &with(&["resolution.kernel=cubic"]), 1500, Noisy),
        case("Tait, gamma = 7, at low Re (eq 3.17, section 3.2.1)", "square-lattice", &with(&["numerics.eos=tait"]), 1500, Noisy),
        case("control: eq 3.18 started 5% below rho0", "square-lattice", &["resolution.length=\"cell\"", "resolution.across=30", "time.steady_window=100", "fluid.initial_density=950"], 1500, Noisy),
        case("p = c^2 (rho - rho0) under sustained low pressure (started 5% below rho0; section 3.2.1)", "square-lattice", &["resolution.length=\"cell\"", "resolution.across=30", "time.steady_window=100", "fluid.initial_density=950", "numerics.eos=offset"], 1500, Unstable),
        case("sound speed 0.02 m/s, below eq 3.20 (0.077 m/s) and the report's 0.045", "square-lattice", &with(&["fluid.sound_speed=0.02"]), 1500, Noisy),
        case("sound speed 0.01 m/s", "square-lattice", &with(&["fluid.sound_speed=0.01"]), 1500, Unstable),
        case("control: c = 0.5 m/s, eq 3.45 at cfl = 0.25", "square-lattice", &["resolution.length=\"cell\"", "resolution.across=42", "time.steady_window=100", "fluid.sound_speed=0.5"], 300, Stable),
        case("eq 3.45 beyond its limit: cfl = 1.0 (c = 0.5 m/s)", "square-lattice", &["resolution.length=\"cell\"", "resolution.across=42", "time.steady_window=100", "fluid.sound_speed=0.5", "numerics.cfl=1.0", "numerics.unchecked_coefficients=true"], 300, Unstable),
        case("eq 3.47 beyond its limit: viscous_coeff = 0.25 (Poiseuille)", "poiseuille", &["resolution.across=20", "time.end=0.5", "numerics.viscous_coeff=0.25", "numerics.unchecked_coefficients=true"], 2000, Unstable),
        case("control: transport.coeff = 0.125 (eq 4.4)", "diffusion-slab", &[], 400, Stable),
        case("eq 4.4 beyond its limit: transport.coeff = 0.3", "diffusion-slab", &["transport.coeff=0.3", "numerics.unchecked_coefficients=true"], 400, Unstable),
        case("control: 12 particles across the throat", "square-lattice", &["geometry.porosity=0.4", "resolution.length=throat", "resolution.across=12", "time.steady_window=100"], 300, Stable),
        case("under-resolved pore throat: 6 particles across (n = 0.4)", "square-lattice", &["geometry.porosity=0.4", "resolution.length=throat", "resolution.across=6", "time.steady_window=100"], 300, Noisy),
    ]
}

/// The kernels of the coefficient grid, in chart order.
pub const GRID_KERNELS: [&str; 3] = ["quintic", "cubic", "wendland"];

/// One point of the coefficient grid: its kernel (index into [`GRID_KERNELS`]), its eq 3.47
/// coefficient, and the run.
#[derive(Debug, Clone)]
pub struct GridCase {
    pub kernel: usize,
    pub coeff: f64,
    pub case: Case,
}

/// Time-step coefficient of eq 3.47 against kernel on Poiseuille flow at 20 across (0.5 s).
pub fn coefficient_grid() -> Vec<GridCase> {
    let mut v = vec![];
    for (kernel, name) in GRID_KERNELS.iter().enumerate() {
        for coeff in [0.0625, 0.125, 0.1875, 0.25, 0.5] {
            let o = vec![
                REPORT_SCHEME[0].into(),
                REPORT_SCHEME[1].into(),
                REPORT_SCHEME[2].into(),
                format!("resolution.kernel={name}"),
                format!("numerics.viscous_coeff={coeff}"),
                "numerics.unchecked_coefficients=true".into(),
                "resolution.across=20".into(),
                "time.end=0.5".into(),
            ];
            let expected = if coeff <= 0.125 {
                Outcome::Stable
            } else {
                Outcome::Unstable
            };
            let case = Case {
                mode: "eq 3.47 coefficient against kernel (Poiseuille, 20 across)",
                scene: "poiseuille",
                overrides: o,
                max_steps: 5000,
                expected,
            };
            v.push(GridCase {
                kernel,
                coeff,
                case,
            });
        }
    }
    v
}

/// Runs one case and classifies it.
pub fn run_case(c: &Case) -> CaseResult {
    let t0 = std::time::Instant::now();
    let (outcome, step, diagnostic) = classify(c);
    CaseResult {
        mode: c.mode,
        scene: c.scene,
        overrides: c.overrides.join(" "),
        expected: c.expected,
        outcome,
        step,
        diagnostic,
        wall_seconds: t0.elapsed().as_secs_f64(),
    }
}

/// Collects the warnings a run emits.
struct Warnings(Vec<String>);
impl crate::run::Observer<crate::solver::Simulation> for Warnings {
    fn event(&mut self, _sim: &crate::Simulation, kind: crate::data::EventKind, message: &str) {
        if kind == crate::data::EventKind::Warning {
            self.0.push(message.to_string());
        }
    }
}

fn classify(c: &Case) -> (Outcome, u64, String) {
    let scene = match crate::scene::load_scene(c.scene, &c.overrides) {
        Ok(s) => s,
        Err(e) => return (Outcome::Unstable, 0, format!("rejected: {e}")),
    };
    let unstable = |e: crate::RunError| {
        let step = match &e {
            crate::RunError::Unstable { step, .. }
            | crate::RunError::PlumeAtEdge { step, .. }
            | crate::RunError::CellProblem { step, .. }
            | crate::RunError::Interrupted { step, .. }
            | crate::RunError::RecordingFailed { step, .. } => *step,
            crate::RunError::SteadySolve { .. } => 0,
        };
        (Outcome::Unstable, step, e.to_string())
    };
    if scene.physics == crate::scene::Physics::Diffusion {
        let mut sim = crate::solver::diffusion::DiffusionSim::new(scene);
        return match crate::run::run_diffusion(&mut sim, Some(c.max_steps), &mut crate::run::Quiet)
        {
            Ok(r) => (Outcome::Stable, r.steps, String::new()),
            Err(e) => unstable(e),
        };
    }
    let mut sim = crate::Simulation::new(scene);
    let mut w = Warnings(vec![]);
    match crate::run::run(&mut sim, Some(c.max_steps), &mut w) {
        Ok(_) if w.0.is_empty() => (Outcome::Stable, sim.step, String::new()),
        Ok(_) => (Outcome::Noisy, sim.step, w.0.join("; ")),
        Err(e) => unstable(e),
    }
}

/// Runs the cases `jobs` at a time, in order.
pub fn run(
    cases: &[Case],
    jobs: usize,
    progress: &(dyn Fn(&CaseResult) + Sync),
) -> Vec<CaseResult> {
    super::one_thread_each(cases, jobs, &|c| {
        let r = run_case(c);
        progress(&r);
        r
    })
}

/// The cases of a stability study, one row each.
pub fn stability_frame(
    rows: &[CaseResult],
) -> polars::prelude::PolarsResult<polars::prelude::DataFrame> {
    use polars::prelude::*;
    df!(
        "mode" => rows.iter().map(|r| r.mode).collect::<Vec<&str>>(),
        "scene" => rows.iter().map(|r| r.scene).collect::<Vec<&str>>(),
        "overrides" => rows.iter().map(|r| r.overrides.as_str()).collect::<Vec<&str>>(),
        "expected" => rows.iter().map(|r| r.expected.name()).collect::<Vec<&str>>(),
        "outcome" => rows.iter().map(|r| r.outcome.name()).collect::<Vec<&str>>(),
        "step" => rows.iter().map(|r| r.step).collect::<Vec<u64>>(),
        "diagnostic" => rows.iter().map(|r| r.diagnostic.as_str()).collect::<Vec<&str>>(),
        "wall_seconds" => rows.iter().map(|r| r.wall_seconds).collect::<Vec<f64>>(),
    )
}
