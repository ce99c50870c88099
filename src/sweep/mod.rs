//! Parameter studies: a sweep file (a scene, fixed overrides, axes of values) planned into one
//! resolved scene per task and a manifest, the single source of truth of the study. Tasks run
//! here (`sweep run`, a few at a time) or as a Slurm job array (`sweep slurm`); each task
//! records into its own folder and leaves an outcome file; `collect` replays the recordings
//! into one table. No scheduling of our own: a task is one `poresph sweep task DIR ID`.

pub mod collect;
pub mod slurm;
pub mod task;

use crate::error::SceneError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The axis that picks the scene itself (a built-in name or a path) per task.
pub const SCENE_AXIS: &str = "scene";

/// Most tasks one sweep may plan.
pub const MAX_TASKS: usize = 100_000;

/// Why a sweep cannot be planned, run or collected.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The sweep file or folder is wrong (exit code 2), the field named.
    #[error("invalid sweep: {field}: {message}")]
    Invalid { field: String, message: String },
    /// A task's scene does not resolve (exit code 2).
    #[error("sweep task {task} ({overrides}): {source}")]
    Scene {
        task: usize,
        overrides: String,
        #[source]
        source: SceneError,
    },
    /// A file of the sweep cannot be read or written.
    #[error(transparent)]
    Io(#[from] crate::error::IoError),
}

impl SweepError {
    fn invalid(field: &str, message: impl Into<String>) -> Self {
        SweepError::Invalid {
            field: field.to_string(),
            message: message.into(),
        }
    }
    fn io<'a>(action: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> Self + 'a {
        move |source| {
            SweepError::Io(crate::error::IoError {
                action,
                path: path.display().to_string(),
                source,
            })
        }
    }
}

/// How the axes combine: every combination, or the i-th value of each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    #[default]
    Product,
    Zip,
}

/// A sweep file as written (docs/sweeps.md).
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepFile {
    /// What the study is, in a line.
    #[serde(default)]
    pub description: String,
    /// A built-in scene name or a path relative to the sweep file; or give the `scene` axis.
    pub scene: Option<String>,
    #[serde(default)]
    pub mode: Mode,
    /// A step cap for every task (as `run --max-steps`), kept when a task resumes.
    pub max_steps: Option<u64>,
    /// Overrides every task gets: dotted scene keys and their values.
    #[serde(default)]
    pub set: toml::Table,
    /// Dotted scene keys (or `scene`), each with a list of values.
    #[serde(default)]
    pub axes: toml::Table,
    /// What `sweep collect --plot` draws when it is not told.
    pub plot: Option<PlotSpec>,
}

/// A sweep's own figure: the column along x and the results along y, one panel each.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlotSpec {
    pub x: Option<String>,
    #[serde(default)]
    pub y: Vec<String>,
}

/// One task of a planned sweep. Paths are relative to the sweep folder.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Task {
    pub id: usize,
    /// The scene this task starts from (built-in name or absolute path).
    pub scene: String,
    /// The axis values of this task, by key (the table's columns).
    pub overrides: BTreeMap<String, serde_json::Value>,
    /// Every `--set` the task's scene was resolved with (fixed ones first).
    pub set: Vec<String>,
    /// The resolved scene the task runs.
    pub scene_file: String,
    pub recording: String,
    pub outcome: String,
    pub log: String,
}

/// A planned sweep: what `plan` writes as DIR/manifest.json and every later step reads.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Manifest {
    pub name: String,
    pub description: String,
    pub mode: Mode,
    /// The axes' keys, in the sweep file's order.
    pub axes: Vec<String>,
    pub max_steps: Option<u64>,
    /// The sweep file's `[plot]` (absent in manifests planned before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plot: Option<PlotSpec>,
    pub tasks: Vec<Task>,
}

pub const MANIFEST: &str = "manifest.json";

/// How a task ended, as its outcome file says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Started and not (yet) ended: running, or killed without a chance to say so.
    Running,
    Ok,
    /// The scene or a recording was refused (exit code 2 of `run`).
    BadInput,
    /// The numerics failed (exit code 3 of `run`).
    Unstable,
    /// Stopped by a signal (a time limit, a kill); a re-run resumes it.
    Killed,
    /// Anything else (a recording that could not be written).
    Failed,
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Running => "running",
            Status::Ok => "ok",
            Status::BadInput => "bad_input",
            Status::Unstable => "unstable",
            Status::Killed => "killed",
            Status::Failed => "failed",
        }
    }
}

/// A task's outcome file.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    pub status: Status,
    pub message: String,
    /// Wall time of the task's run, s (the last attempt's, resumed parts included).
    pub wall_seconds: f64,
    /// Where it ran (host name), for a cluster's logs.
    pub host: String,
    /// When the outcome was written, UTC, RFC 3339.
    pub at: String,
}

/// A sweep by built-in name or path: its text and the folder its relative paths start from.
pub fn load_sweep_text(
    name_or_path: &str,
) -> Result<(String, String, Option<PathBuf>), SweepError> {
    if let Some(text) = builtin_text(name_or_path) {
        return Ok((name_or_path.to_string(), text.to_string(), None));
    }
    let path = Path::new(name_or_path);
    if !path.exists() {
        return Err(SweepError::invalid(
            "sweep",
            format!(
                "'{name_or_path}' is neither a built-in sweep ({}) nor a file",
                builtin_names().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    let text = std::fs::read_to_string(path).map_err(SweepError::io("read", path))?;
    let name = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "sweep".into());
    Ok((name, text, path.parent().map(Path::to_path_buf)))
}

const BUILTIN: &[(&str, &str)] = &[
    ("darcy-law", include_str!("../../sweeps/darcy-law.toml")),
    (
        "diffusivity-arrays",
        include_str!("../../sweeps/diffusivity-arrays.toml"),
    ),
    ("rev", include_str!("../../sweeps/rev.toml")),
    (
        "taylor-forces",
        include_str!("../../sweeps/taylor-forces.toml"),
    ),
];

pub fn builtin_names() -> impl Iterator<Item = &'static str> {
    BUILTIN.iter().map(|(n, _)| *n)
}

pub fn builtin_text(name: &str) -> Option<&'static str> {
    BUILTIN.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// Nested tables flattened into dotted keys (`[axes.geometry] porosity = ...` and
/// `"geometry.porosity" = ...` are the same key).
fn dotted(table: &toml::Table, prefix: &str, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in table {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Table(t) => dotted(t, &key, out),
            v => out.push((key, v.clone())),
        }
    }
}

/// A value as `--set` takes it; a picture path relative to the sweep file made absolute.
fn set_value(key: &str, v: &toml::Value, base: Option<&Path>) -> String {
    if let (toml::Value::String(s), Some(base)) = (v, base) {
        if key == "geometry.image"
            && !Path::new(s).is_absolute()
            && !crate::scene::media::is_registered(s)
        {
            if let Ok(abs) = std::fs::canonicalize(base.join(s)) {
                return format!("{key}={}", toml::Value::String(abs.display().to_string()));
            }
        }
    }
    format!("{key}={v}")
}

/// A scene given relative to the sweep file, made absolute (built-in names stay names).
fn scene_ref(scene: &str, base: Option<&Path>) -> String {
    if crate::scene::builtin_text(scene).is_some() {
        return scene.to_string();
    }
    match base {
        Some(b) => std::fs::canonicalize(b.join(scene))
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| b.join(scene).display().to_string()),
        None => scene.to_string(),
    }
}

/// A sweep file's description and how many tasks it plans, without resolving their scenes
/// (`poresph sweeps`).
pub fn outline(text: &str) -> Result<(String, usize), SweepError> {
    let (file, _, _, combos) = combinations(text)?;
    Ok((file.description, combos.len()))
}

type Axes = Vec<(String, Vec<toml::Value>)>;

/// A sweep file read and checked: the file, its fixed keys, its axes and each task's values.
#[allow(clippy::type_complexity)]
fn combinations(
    text: &str,
) -> Result<
    (
        SweepFile,
        Vec<(String, toml::Value)>,
        Axes,
        Vec<Vec<toml::Value>>,
    ),
    SweepError,
> {
    let file: SweepFile = toml::from_str(text)
        .map_err(|e| SweepError::invalid("sweep file", e.message().to_string()))?;
    let mut fixed = vec![];
    dotted(&file.set, "", &mut fixed);
    let mut axes = vec![];
    dotted(&file.axes, "", &mut axes);
    if axes.is_empty() {
        return Err(SweepError::invalid("axes", "no axes: give at least one scene key with a list of values, e.g. \"geometry.porosity\" = [0.4, 0.6]"));
    }
    let mut lists = vec![];
    for (k, v) in &axes {
        let toml::Value::Array(values) = v else {
            return Err(SweepError::invalid(
                &format!("axes.{k}"),
                format!("must be a list of values, got {v}"),
            ));
        };
        if values.is_empty() {
            return Err(SweepError::invalid(
                &format!("axes.{k}"),
                "is empty: give at least one value",
            ));
        }
        if fixed.iter().any(|(f, _)| f == k) {
            return Err(SweepError::invalid(
                &format!("axes.{k}"),
                "is also in [set]: a key is either fixed or swept",
            ));
        }
        lists.push((k.clone(), values.clone()));
    }
    if let Some((k, _)) = fixed.iter().find(|(k, _)| k == SCENE_AXIS) {
        return Err(SweepError::invalid(
            &format!("set.{k}"),
            "the scene is the top-level `scene` key (or an axis)",
        ));
    }
    let scene_axis = lists.iter().any(|(k, _)| k == SCENE_AXIS);
    if scene_axis == file.scene.is_some() {
        return Err(SweepError::invalid(
            "scene",
            if scene_axis {
                "given both as `scene` and as an axis: keep one"
            } else {
                "missing: name a built-in scene or a .toml file (or make `scene` an axis)"
            },
        ));
    }
    let combos: Vec<Vec<toml::Value>> = match file.mode {
        Mode::Zip => {
            let n = lists[0].1.len();
            if let Some((k, l)) = lists.iter().find(|(_, l)| l.len() != n) {
                return Err(SweepError::invalid(&format!("axes.{k}"), format!("has {} values but axes.{} has {n}: zip pairs the i-th values, so every axis needs as many", l.len(), lists[0].0)));
            }
            (0..n)
                .map(|i| lists.iter().map(|(_, l)| l[i].clone()).collect())
                .collect()
        }
        Mode::Product => {
            let total = lists
                .iter()
                .try_fold(1usize, |acc, (_, l)| acc.checked_mul(l.len()));
            if total.is_none_or(|t| t > MAX_TASKS) {
                return Err(SweepError::invalid(
                    "axes",
                    format!("the product of the axes is more than {MAX_TASKS} tasks"),
                ));
            }
            let mut combos: Vec<Vec<toml::Value>> = vec![vec![]];
            for (_, l) in &lists {
                combos = combos
                    .into_iter()
                    .flat_map(|c| l.iter().map(move |v| [c.clone(), vec![v.clone()]].concat()))
                    .collect();
            }
            combos
        }
    };
    if combos.len() > MAX_TASKS {
        return Err(SweepError::invalid(
            "axes",
            format!("{} tasks, more than {MAX_TASKS}", combos.len()),
        ));
    }
    Ok((file, fixed, lists, combos))
}

/// The tasks of a sweep file, each resolved (so that every bad value is found before any task
/// runs), with the resolved scene's TOML.
pub fn expand(
    name: &str,
    text: &str,
    base: Option<&Path>,
) -> Result<(Manifest, Vec<String>), SweepError> {
    let (file, fixed, lists, combos) = combinations(text)?;
    let mut tasks = vec![];
    let mut scenes = vec![];
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for (id, values) in combos.into_iter().enumerate() {
        let mut scene = file.scene.clone().unwrap_or_default();
        let mut set: Vec<String> = fixed.iter().map(|(k, v)| set_value(k, v, base)).collect();
        let mut overrides = BTreeMap::new();
        for ((k, _), v) in lists.iter().zip(&values) {
            if k == SCENE_AXIS {
                let toml::Value::String(s) = v else {
                    return Err(SweepError::invalid(
                        "axes.scene",
                        format!("values must be scene names or paths (strings), got {v}"),
                    ));
                };
                scene = s.clone();
            } else {
                set.push(set_value(k, v, base));
            }
            overrides.insert(
                k.clone(),
                serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
            );
        }
        let scene = scene_ref(&scene, base);
        let label = values
            .iter()
            .zip(&lists)
            .map(|(v, (k, _))| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ");
        if let Some(first) = seen.insert(label.clone(), id) {
            return Err(SweepError::invalid(
                "axes",
                format!(
                    "tasks {first} and {id} are the same run ({label}): remove the repeated value"
                ),
            ));
        }
        let (task, resolved) = resolve_task(id, scene, set, overrides, &label)?;
        scenes.push(resolved);
        tasks.push(task);
    }
    let manifest = Manifest {
        name: name.to_string(),
        description: file.description,
        mode: file.mode,
        axes: lists.into_iter().map(|(k, _)| k).collect(),
        max_steps: file.max_steps,
        plot: file.plot,
        tasks,
    };
    Ok((manifest, scenes))
}

/// One task: its scene resolved with every `--set` (so that a bad value is found before any
/// task runs), and the resolved scene's TOML. `label` names the task in an error.
pub fn resolve_task(
    id: usize,
    scene: String,
    set: Vec<String>,
    overrides: BTreeMap<String, serde_json::Value>,
    label: &str,
) -> Result<(Task, String), SweepError> {
    let resolved = crate::scene::load_scene(&scene, &set).map_err(|source| SweepError::Scene {
        task: id,
        overrides: label.to_string(),
        source,
    })?;
    let dir = format!("tasks/{id:04}");
    let task = Task {
        id,
        scene,
        overrides,
        set,
        scene_file: format!("{dir}/scene.toml"),
        recording: format!("{dir}/run.mcap"),
        outcome: format!("{dir}/outcome.json"),
        log: format!("{dir}/log.txt"),
    };
    Ok((task, resolved.to_toml()))
}

/// Writes a planned sweep into `dir`: one resolved scene per task, the text it was planned
/// from (`sweep.toml`) and the manifest, last. A folder that holds the same plan already is
/// left as it is; one holding another plan is refused.
pub fn write_plan(
    dir: &Path,
    manifest: Manifest,
    scenes: &[String],
    text: &str,
) -> Result<Manifest, SweepError> {
    let path = dir.join(MANIFEST);
    if path.exists() {
        let old = read_manifest(dir)?;
        if old == manifest {
            return Ok(old);
        }
        return Err(SweepError::invalid(
            "--out",
            format!(
                "{} holds another sweep ({}, {} tasks): plan into a new folder, or delete it first",
                dir.display(),
                old.name,
                old.tasks.len()
            ),
        ));
    }
    for (t, scene) in manifest.tasks.iter().zip(scenes) {
        let p = dir.join(&t.scene_file);
        std::fs::create_dir_all(p.parent().unwrap_or(dir))
            .map_err(SweepError::io("create", dir))?;
        std::fs::write(&p, scene).map_err(SweepError::io("write", &p))?;
    }
    std::fs::write(dir.join("sweep.toml"), text).map_err(SweepError::io("write", dir))?;
    write_atomic(
        &path,
        &serde_json::to_string_pretty(&manifest).unwrap_or_default(),
    )?;
    Ok(manifest)
}

/// Plans a sweep into `dir`: the manifest and one resolved scene per task. A folder that
/// holds the same plan already is left as it is; one holding another sweep is refused.
pub fn plan(name_or_path: &str, dir: &Path) -> Result<Manifest, SweepError> {
    let (name, text, base) = load_sweep_text(name_or_path)?;
    let (manifest, scenes) = expand(&name, &text, base.as_deref())?;
    write_plan(dir, manifest, &scenes, &text)
}

/// The manifest of a planned sweep folder.
pub fn read_manifest(dir: &Path) -> Result<Manifest, SweepError> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => SweepError::invalid(
            "DIR",
            format!(
                "{} has no {MANIFEST}: plan it first with `poresph sweep plan SWEEP.toml --out {}`",
                dir.display(),
                dir.display()
            ),
        ),
        _ => SweepError::Io(crate::error::IoError {
            action: "read",
            path: path.display().to_string(),
            source: e,
        }),
    })?;
    serde_json::from_str(&text)
        .map_err(|e| SweepError::invalid(MANIFEST, format!("{}: {e}", path.display())))
}

/// A task's outcome, if it has one.
pub fn read_outcome(dir: &Path, task: &Task) -> Option<Outcome> {
    serde_json::from_str(&std::fs::read_to_string(dir.join(&task.outcome)).ok()?).ok()
}

/// Writes `text` to `path` through a temporary file and a rename, so that a kill never
/// leaves half a file.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), SweepError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(SweepError::io("write", &tmp))?;
    std::fs::rename(&tmp, path).map_err(SweepError::io("rename", path))
}

/// The tasks that are not done (no `ok` outcome with a complete recording).
pub fn pending(dir: &Path, m: &Manifest) -> Vec<usize> {
    m.tasks
        .iter()
        .filter(|t| !task::is_done(dir, t))
        .map(|t| t.id)
        .collect()
}
