//! `poresph verify`: the program checks itself against exact solutions and the report's tables.
//!
//! One [`Case`] is a run (a scene and its overrides), a quantity of that run's results (named
//! as `run --json` and `sweep collect` name it), a reference (its value and where it comes
//! from) and a tolerance. The cases of a tier are planned as a sweep (one task per distinct
//! run, so one run can serve several cases), run here or on a cluster, and judged from the
//! recordings by the same replay as `sweep collect`: the table of `verify` and of
//! `verify --collect DIR` is one function of the recordings.
//!
//! Two tiers: `quick` (every physics at reduced resolution, minutes) and `full` (every
//! published figure at the resolution the docs state, hours). Every precision figure in the
//! docs is the tolerance of one case here; the measured values are in the generated tables
//! (`docs/verify/*.md`).

pub mod cases;

use crate::sweep::{self, Manifest, Status, SweepError, Task};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

pub use cases::cases;

/// Which cases run: the quick tier (`verify`) or the published figures (`verify --full`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tier {
    Quick,
    Full,
}

impl Tier {
    pub fn name(self) -> &'static str {
        match self {
            Tier::Quick => "quick",
            Tier::Full => "full",
        }
    }
}

/// What kind of reference a case compares with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// A closed form or series (Rayleigh, Perrins, eqs 3.64, 3.66, 4.22, 4.24, 5.11, 5.14).
    Exact,
    /// A published converged solution (Sangani and Acrivos 1982, Perrins et al. 1979).
    Published,
    /// Converged finite elements (`tools/fem`, `tests/data/fem_permeability.csv`).
    Fem,
    /// The report's table (its SPH values run 1-5% low: a tolerance wide enough to say so).
    Report,
    /// An identity the numerics satisfy by construction (a consistency check, not accuracy).
    Consistency,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Exact => "exact",
            Source::Published => "published",
            Source::Fem => "FEM",
            Source::Report => "report",
            Source::Consistency => "consistency",
        }
    }
}

/// How a value is held against its reference.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "limit")]
pub enum Check {
    /// |value / reference - 1| <= limit.
    Relative(f64),
    /// |value - reference| <= limit.
    Absolute(f64),
    /// value <= limit (an error measure whose reference is 0: a profile's largest error).
    AtMost(f64),
}

impl Check {
    /// The deviation this check measures and whether it is within the limit.
    pub fn judge(self, value: f64, reference: f64) -> (f64, bool) {
        let (dev, limit) = match self {
            Check::Relative(l) => (value / reference - 1.0, l),
            Check::Absolute(l) => (value - reference, l),
            Check::AtMost(l) => (value, l),
        };
        (dev, dev.is_finite() && dev.abs() <= limit)
    }
    pub fn limit(self) -> f64 {
        match self {
            Check::Relative(l) | Check::Absolute(l) | Check::AtMost(l) => l,
        }
    }
    /// The deviation and the limit as printed: percent for relative checks.
    pub fn show(self, deviation: f64) -> (String, String) {
        match self {
            Check::Relative(l) => (
                format!("{:+.3}%", 100.0 * deviation),
                format!("{}%", trim(100.0 * l)),
            ),
            Check::Absolute(l) => (format!("{deviation:+.3e}"), format!("{l:.0e}")),
            Check::AtMost(l) => (format!("{deviation:.3e}"), format!("<= {l:.0e}")),
        }
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.3}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// One run a case reads: a scene and its `--set` overrides.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct RunSpec {
    pub scene: String,
    pub set: Vec<String>,
}

impl RunSpec {
    pub fn new(scene: &str, set: &[&str]) -> Self {
        RunSpec {
            scene: scene.to_string(),
            set: set.iter().map(|s| s.to_string()).collect(),
        }
    }
    /// The run as a command line would give it, the task's label in a sweep table.
    pub fn label(&self) -> String {
        let mut s = self.scene.clone();
        for kv in &self.set {
            s += &format!(" --set {kv}");
        }
        s
    }
}

/// One verification case.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Case {
    /// Unique, stable, `table-4.2/square-n0.5` style: what the docs quote.
    pub name: String,
    pub tier: Tier,
    /// flow, tensor, steady, channel, diffusivity, composite, source, tracers, plume, cell.
    pub physics: String,
    /// What the case holds, in a line.
    pub claim: String,
    pub run: RunSpec,
    /// The result's name in `run --json` / `sweep collect` (nested keys dotted).
    pub quantity: String,
    pub reference: f64,
    pub source: Source,
    /// Where the reference comes from, e.g. "Rayleigh (1892)", "eq 5.14 at the exact v_s".
    pub reference_note: String,
    pub check: Check,
}

/// A case judged.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Verdict {
    pub case: String,
    pub tier: Tier,
    pub physics: String,
    pub claim: String,
    pub run: String,
    pub quantity: String,
    /// Null when the run did not give the quantity (then `error` says why).
    pub value: Option<f64>,
    pub reference: f64,
    pub source: Source,
    pub reference_note: String,
    pub check: Check,
    /// value / reference - 1 (relative), value - reference (absolute) or the value (at most).
    pub deviation: Option<f64>,
    pub passed: bool,
    pub wall_seconds: Option<f64>,
    pub error: Option<String>,
}

/// The cases of a tier (the quick tier is a subset of what `--full` runs), or those named.
pub fn select(tier: Tier, names: &[String]) -> Result<Vec<Case>, SweepError> {
    let all = cases();
    if !names.is_empty() {
        let mut out = vec![];
        for n in names {
            // `table-4.2/` names the same prefix as `table-4.2`
            let n = n.trim_end_matches('/');
            let found: Vec<&Case> = all
                .iter()
                .filter(|c| c.name == n || c.name.starts_with(&format!("{n}/")))
                .collect();
            if found.is_empty() {
                let near = all
                    .iter()
                    .map(|c| (strsim::jaro_winkler(&c.name, n), &c.name))
                    .max_by(|a, b| a.0.total_cmp(&b.0))
                    .map(|(_, c)| c.clone())
                    .unwrap_or_default();
                return Err(SweepError::Invalid {
                    field: "--case".into(),
                    message: format!(
                        "no case {n:?} (did you mean {near:?}? `poresph verify --list` lists them)"
                    ),
                });
            }
            out.extend(found.into_iter().cloned());
        }
        return Ok(out);
    }
    Ok(all
        .into_iter()
        .filter(|c| tier == Tier::Full || c.tier == Tier::Quick)
        .collect())
}

/// What `verify --plan` writes beside the sweep's manifest: the cases it judges.
pub const CASES_FILE: &str = "verify.json";

/// Plans the cases as a sweep in `dir`: one task per distinct run (axis `run`, its command
/// line), every scene resolved first. The same cases into the same folder are kept (so an
/// interrupted verify resumes); other cases into it are refused.
pub fn plan(dir: &Path, name: &str, cases: &[Case]) -> Result<Manifest, SweepError> {
    let runs: Vec<RunSpec> = {
        let mut seen = std::collections::BTreeSet::new();
        cases
            .iter()
            .filter(|c| seen.insert(c.run.clone()))
            .map(|c| c.run.clone())
            .collect()
    };
    let mut tasks = vec![];
    let mut scenes = vec![];
    for (id, r) in runs.iter().enumerate() {
        let overrides = BTreeMap::from([("run".to_string(), serde_json::Value::from(r.label()))]);
        let (t, s) =
            sweep::resolve_task(id, r.scene.clone(), r.set.clone(), overrides, &r.label())?;
        tasks.push(t);
        scenes.push(s);
    }
    let manifest = Manifest {
        name: name.to_string(),
        description: format!(
            "poresph verify: {} cases in {} runs",
            cases.len(),
            runs.len()
        ),
        mode: sweep::Mode::Zip,
        axes: vec!["run".into()],
        max_steps: None,
        plot: None,
        tasks,
    };
    let text = format!(
        "# planned by `poresph verify`; the cases are in {CASES_FILE}\n# {}\n",
        manifest.description
    );
    let cases_path = dir.join(CASES_FILE);
    let cases_text = serde_json::to_string_pretty(cases).unwrap_or_default();
    if let Ok(old) = std::fs::read_to_string(&cases_path) {
        if old != cases_text {
            return Err(SweepError::Invalid {
                field: "--dir".into(),
                message: format!(
                    "{} holds other verify cases: plan into a new folder, or delete it first",
                    dir.display()
                ),
            });
        }
    }
    let m = sweep::write_plan(dir, manifest, &scenes, &text)?;
    sweep::write_atomic(&cases_path, &cases_text)?;
    Ok(m)
}

/// The cases planned in `dir`.
pub fn planned_cases(dir: &Path) -> Result<Vec<Case>, SweepError> {
    let path = dir.join(CASES_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| SweepError::Invalid {
        field: "DIR".into(),
        message: format!(
            "{}: {e} (plan it with `poresph verify --plan {}`)",
            path.display(),
            dir.display()
        ),
    })?;
    serde_json::from_str(&text).map_err(|e| SweepError::Invalid {
        field: CASES_FILE.into(),
        message: format!("{}: {e}", path.display()),
    })
}

/// Judges every case planned in `dir` from its task's recording (through
/// `sweep::collect::replay`, the analyses only).
pub fn judge(dir: &Path) -> Result<Vec<Verdict>, SweepError> {
    let m = sweep::read_manifest(dir)?;
    let cases = planned_cases(dir)?;
    let by_label: BTreeMap<String, &Task> = m
        .tasks
        .iter()
        .filter_map(|t| Some((t.overrides.get("run")?.as_str()?.to_string(), t)))
        .collect();
    let mut replayed: BTreeMap<usize, Result<BTreeMap<String, serde_json::Value>, String>> =
        BTreeMap::new();
    let mut out = vec![];
    for c in &cases {
        let task = by_label.get(&c.run.label()).copied();
        let outcome = task.and_then(|t| sweep::read_outcome(dir, t));
        let results = match (task, &outcome) {
            (None, _) => Err("no task runs this case (re-plan the folder)".to_string()),
            (Some(_), None) => Err("not run yet".to_string()),
            (Some(t), Some(o)) if o.status != Status::Ok => Err(format!(
                "the run ended {}: {} (log: {})",
                o.status.name(),
                o.message,
                dir.join(&t.log).display()
            )),
            (Some(t), Some(_)) => replayed
                .entry(t.id)
                .or_insert_with(|| {
                    sweep::collect::replay(&dir.join(&t.recording))
                        .map(|v| crate::data::results_by_name(&v).into_iter().collect())
                        .map_err(|e| e.to_string())
                })
                .clone(),
        };
        out.push(verdict(c, results, outcome.map(|o| o.wall_seconds)));
    }
    Ok(out)
}

/// One case judged against the results of its run (or why there are none).
pub fn verdict(
    c: &Case,
    results: Result<BTreeMap<String, serde_json::Value>, String>,
    wall_seconds: Option<f64>,
) -> Verdict {
    let (value, error) = match results {
        Ok(r) => match r.get(&c.quantity).and_then(serde_json::Value::as_f64) {
            Some(v) => (Some(v), None),
            None => (
                None,
                Some(format!("the run's results have no {}", c.quantity)),
            ),
        },
        Err(e) => (None, Some(e)),
    };
    let judged = value.map(|v| c.check.judge(v, c.reference));
    Verdict {
        case: c.name.clone(),
        tier: c.tier,
        physics: c.physics.clone(),
        claim: c.claim.clone(),
        run: c.run.label(),
        quantity: c.quantity.clone(),
        value,
        reference: c.reference,
        source: c.source,
        reference_note: c.reference_note.clone(),
        check: c.check,
        deviation: judged.map(|j| j.0),
        passed: judged.is_some_and(|j| j.1),
        wall_seconds,
        error,
    }
}

/// The verdicts as a Markdown table (what docs/verify/*.md hold), headed by how they were
/// made.
pub fn markdown(verdicts: &[Verdict], stamp: &str) -> String {
    let mut s = format!("{stamp}\n\n| case | quantity | ours | reference | source | deviation | tolerance | pass | wall s |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for v in verdicts {
        let (dev, tol) = v.check.show(v.deviation.unwrap_or(f64::NAN));
        s += &format!(
            "| `{}` | `{}` | {} | {:.5e} | {} ({}) | {} | {} | {} | {} |\n",
            v.case,
            v.quantity,
            v.value
                .map_or_else(|| "-".to_string(), |x| format!("{x:.5e}")),
            v.reference,
            v.source.name(),
            v.reference_note,
            if v.deviation.is_some() {
                dev
            } else {
                v.error.clone().unwrap_or_default()
            },
            tol,
            if v.passed { "yes" } else { "**no**" },
            v.wall_seconds
                .map_or_else(|| "-".to_string(), |w| format!("{w:.0}")),
        );
    }
    let failed = verdicts.iter().filter(|v| !v.passed).count();
    s += &format!(
        "\n{} cases, {} passed, {failed} failed.\n",
        verdicts.len(),
        verdicts.len() - failed
    );
    s
}

/// The verdicts as text for a terminal.
pub fn text(verdicts: &[Verdict]) -> String {
    let w = verdicts
        .iter()
        .map(|v| v.case.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let mut s = format!(
        "{:w$}  {:>12}  {:>12}  {:>10}  {:>9}  {}\n",
        "case", "ours", "reference", "deviation", "tolerance", "result"
    );
    for v in verdicts {
        let (dev, tol) = v.check.show(v.deviation.unwrap_or(f64::NAN));
        s += &format!(
            "{:w$}  {:>12}  {:>12.5e}  {:>10}  {:>9}  {}\n",
            v.case,
            v.value
                .map_or_else(|| "-".to_string(), |x| format!("{x:.5e}")),
            v.reference,
            if v.deviation.is_some() {
                dev
            } else {
                "-".into()
            },
            tol,
            match (&v.error, v.passed) {
                (Some(e), _) => format!("FAILED: {e}"),
                (None, true) => "ok".to_string(),
                (None, false) => "FAILED: outside the tolerance".to_string(),
            }
        );
    }
    let failed = verdicts.iter().filter(|v| !v.passed).count();
    s += &format!("{} passed, {failed} failed\n", verdicts.len() - failed);
    s
}
