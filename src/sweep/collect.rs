//! A sweep gathered into one table: per task its status and message, its axis values (columns
//! named by their key) and the results replayed from its recording by the same analyses as
//! `analyze` (never the solver), named as `run --json` names them, nested keys joined by dots
//! (`d_star.xx`, `permeability_tensor.xy`).

use super::{read_manifest, read_outcome, Manifest, Status, SweepError, Task};
use crate::analysis;
use crate::data::{EventKind, SolveMethod};
use crate::record::{RecordError, Recording};
use polars::prelude::*;
use serde_json::{Map, Value};
use std::path::Path;

/// Why a recording's results cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("{0}")]
    Scene(#[from] crate::SceneError),
    #[error("{0}")]
    Frame(#[from] PolarsError),
    #[error("{0}")]
    Empty(String),
}

/// The results of one recording, as `run --json` names them: a flow's summary (with the
/// tensor from its `-load2` sibling, tracer tortuosity and seepage, a cell problem's
/// dispersion), or a diffusion run's d*.
pub fn replay(path: &Path) -> Result<Value, ReplayError> {
    let rec = Recording::open(path)?;
    let scene = rec.scene()?;
    if !rec.transport.is_empty() {
        return diffusion_results(&rec, &scene, path);
    }
    let setup = scene.flow_setup();
    let last = rec.last_particles()?;
    let profile_error = match (&last, rec.diagnostics.last(), scene.channel()) {
        (Some(p), Some(d), Some(c)) => analysis::snapshot_profile_error(p, c, d.time),
        _ => None,
    };
    let mut s = analysis::flow(
        &rec.diagnostics,
        &setup,
        rec.particle_counts(),
        profile_error,
        analysis::steady_event(&rec.events),
    )
    .ok_or_else(|| ReplayError::Empty(format!("{}: no /diagnostics records", path.display())))?;
    if scene.tensor {
        s.permeability_tensor = replay_tensor(path, &scene, &s)?;
    }
    if let Some(m) = rec.cell_problem.as_ref() {
        let c = analysis::cell_dispersion(m, scene.cell_peclet_length(), scene.is_channel());
        let only = scene
            .transport
            .as_ref()
            .is_some_and(|t| t.problem == crate::data::TransportProblem::Cell);
        analysis::add_cell_problem(&mut s, c, only, scene.is_channel());
    }
    analysis::add_tracer_results(
        &mut s,
        &rec.tracers,
        &rec.diagnostics,
        &scene.drive_components(),
        scene.nominal_porosity,
    )?;
    Ok(serde_json::to_value(&s).unwrap_or(Value::Null))
}

/// A diffusion run's results from its /transport records: d* (diffusivity problems), the
/// source's comparisons with the exact solution and its moments (slab, disk), the solute's
/// conservation, and what the scene says of the run.
fn diffusion_results(
    rec: &Recording,
    scene: &crate::Resolved,
    path: &Path,
) -> Result<Value, ReplayError> {
    let tr = scene.transport.as_ref().ok_or_else(|| {
        ReplayError::Empty(format!(
            "{}: a diffusion recording whose scene has no transport",
            path.display()
        ))
    })?;
    let (nf, nb) = rec.particle_counts();
    let records = analysis::diffusion_records(&rec.transport, tr.d0);
    let mut v = serde_json::json!({
        "scene": scene.name,
        "problem": tr.problem,
        "d0": tr.d0,
        "beta": tr.beta,
        "particles": {"fluid": nf, "boundary": nb},
        "porosity": {"nominal": scene.nominal_porosity},
        "m0_change": records.m0_change,
        "steps": rec.transport.last().map(|d| d.step),
        "time": rec.transport.last().map(|d| d.time),
    });
    if let Some(m) = scene.medium.as_ref() {
        v["medium"] = serde_json::to_value(&m.report).unwrap_or(Value::Null);
    }
    if tr.problem == crate::data::TransportProblem::Diffusivity {
        let frame = analysis::transport_frame(&rec.transport)?;
        let direct = tr.method == SolveMethod::Direct;
        let finished = rec.events.iter().any(|e| e.kind == EventKind::Finished);
        let steady = rec.events.iter().any(|e| e.kind == EventKind::Steady);
        let d = analysis::diffusivity(&frame, steady || (direct && finished), scene.steady_window)?
            .ok_or_else(|| ReplayError::Empty(format!("{}: no d* records", path.display())))?;
        v["d_star"] = serde_json::to_value(d.d_star).unwrap_or(Value::Null);
        v["principal"] = serde_json::to_value(d.principal).unwrap_or(Value::Null);
        v["theta_deg"] = d.theta_deg.into();
        if let Some(axes) = &d.axes {
            v["axes"] = serde_json::to_value(axes).unwrap_or(Value::Null);
        }
        v["converged"] = d.converged.into();
        v["d_star_estimator"] = if tr.d_star_is_flux() {
            "flux"
        } else {
            "gradient"
        }
        .into();
        if let Some(last) = rec.transport.last() {
            v["d_star_flux"] = serde_json::to_value(last.d_star_flux).unwrap_or(Value::Null);
            v["d_star_gradient"] =
                serde_json::to_value(last.d_star_gradient).unwrap_or(Value::Null);
        }
        if !tr.composite() {
            // impermeable solids
            v["formation_factor"] = serde_json::json!(crate::data::formation_factor(
                &d.d_star,
                scene.nominal_porosity
            ));
            v["diffusive_tortuosity"] =
                serde_json::json!(crate::data::diffusive_tortuosity(&d.d_star));
        }
    } else {
        // a source: converged once every comparison time was reached
        v["converged"] = (records.profile_checks.len() >= tr.compare_times.len()).into();
        v["profile_checks"] = serde_json::to_value(&records.profile_checks).unwrap_or(Value::Null);
        v["max_profile_error"] =
            serde_json::to_value(records.max_profile_error).unwrap_or(Value::Null);
        v["moments"] = serde_json::to_value(&records.moments).unwrap_or(Value::Null);
    }
    Ok(v)
}

/// The sub-volume axis of a representative-volume study.
pub const CROP_AXIS: &str = "geometry.crop";

/// The edge of a crop's sub-volume (or sub-picture) in voxels: the geometric mean of its
/// extents, so that growing cubes and growing boxes read on one axis; none for a value that is
/// not a list of [lo, hi] pairs.
pub fn crop_side(v: &Value) -> Option<f64> {
    let extents = v
        .as_array()?
        .iter()
        .map(|r| match r.as_array()?.as_slice() {
            [lo, hi] => Some(hi.as_f64()? - lo.as_f64()?),
            _ => None,
        })
        .collect::<Option<Vec<f64>>>()?;
    let first = *extents.first()?;
    // a cube's side as it is, not as the cube root of its cube
    Some(if extents.iter().all(|&e| e == first) {
        first
    } else {
        extents
            .iter()
            .product::<f64>()
            .powf(1.0 / extents.len() as f64)
    })
}

/// One row of the table before it is a frame.
struct Row {
    cells: Vec<(String, Value)>,
}

fn row(dir: &Path, m: &Manifest, t: &Task) -> Row {
    let mut cells: Vec<(String, Value)> = vec![("task".into(), t.id.into())];
    let outcome = read_outcome(dir, t);
    let rec = dir.join(&t.recording);
    let (mut status, mut message) = match &outcome {
        Some(o) => (o.status.name().to_string(), o.message.clone()),
        None => ("pending".to_string(), String::new()),
    };
    // a task whose outcome still says running has no process writing it if its recording is
    // cut short and the sweep is over: the caller sees "running" and decides
    let results = if outcome.as_ref().is_some_and(|o| o.status == Status::Ok) {
        match replay(&rec) {
            Ok(v) => Some(v),
            Err(e) => {
                (status, message) = ("unreadable".into(), e.to_string());
                None
            }
        }
    } else {
        None
    };
    cells.push(("status".into(), status.into()));
    cells.push(("message".into(), message.into()));
    for k in &m.axes {
        let v = t.overrides.get(k).cloned().unwrap_or(Value::Null);
        let side = (k == CROP_AXIS).then(|| crop_side(&v)).flatten();
        cells.push((k.clone(), v));
        if let Some(side) = side {
            cells.push((format!("{CROP_AXIS}.side"), side.into()));
        }
    }
    if let Some(v) = results {
        cells.extend(
            crate::data::results_by_name(&v)
                .into_iter()
                .filter(|(k, _)| k != "wall_seconds"),
        );
    }
    cells.push((
        "wall_seconds".into(),
        outcome
            .as_ref()
            .map_or(Value::Null, |o| o.wall_seconds.into()),
    ));
    Row { cells }
}

/// The sweep in `dir` as one table, one row per task in task order.
pub fn collect(dir: &Path) -> Result<DataFrame, SweepError> {
    let m = read_manifest(dir)?;
    let rows: Vec<Row> = m.tasks.iter().map(|t| row(dir, &m, t)).collect();
    frame(&rows).map_err(|e| SweepError::Invalid {
        field: "collect".into(),
        message: e.to_string(),
    })
}

/// Columns in the order they first appear; numbers as f64, true/false as booleans, anything
/// else as text; a cell a row lacks is null.
fn frame(rows: &[Row]) -> PolarsResult<DataFrame> {
    let mut names: Vec<String> = vec![];
    for r in rows {
        for (k, _) in &r.cells {
            if !names.contains(k) {
                names.push(k.clone());
            }
        }
    }
    let maps: Vec<Map<String, Value>> = rows
        .iter()
        .map(|r| r.cells.iter().cloned().collect())
        .collect();
    let mut columns = vec![];
    for name in &names {
        let vals: Vec<Option<&Value>> = maps
            .iter()
            .map(|m| m.get(name).filter(|v| !v.is_null()))
            .collect();
        let col = if name == "task" {
            Column::new(
                name.into(),
                vals.iter()
                    .map(|v| v.and_then(Value::as_u64))
                    .collect::<Vec<_>>(),
            )
        } else if vals.iter().flatten().all(|v| v.is_number()) {
            Column::new(
                name.into(),
                vals.iter()
                    .map(|v| v.and_then(Value::as_f64))
                    .collect::<Vec<_>>(),
            )
        } else if vals.iter().flatten().all(|v| v.is_boolean()) {
            Column::new(
                name.into(),
                vals.iter()
                    .map(|v| v.and_then(Value::as_bool))
                    .collect::<Vec<_>>(),
            )
        } else {
            Column::new(
                name.into(),
                vals.iter()
                    .map(|v| v.map(|x| x.as_str().map_or_else(|| x.to_string(), str::to_string)))
                    .collect::<Vec<_>>(),
            )
        };
        columns.push(col);
    }
    DataFrame::new(rows.len(), columns)
}

/// The permeability tensor of a run recorded at `path` from its other loads' recordings beside
/// it (none when one is missing or empty), as the run computed it.
pub fn replay_tensor(
    path: &Path,
    scene: &crate::scene::Resolved,
    first: &crate::data::RunSummary,
) -> Result<Option<crate::data::PermeabilityTensor>, ReplayError> {
    let d = scene.dimension();
    let unit = |s: &crate::scene::Resolved| match d {
        3 => s.drive_unit::<3>().to_vec(),
        _ => s.drive_unit::<2>().to_vec(),
    };
    let mut directions = vec![unit(scene)];
    let mut velocities = vec![first.darcy_velocity[..d].to_vec()];
    for load in crate::run::session::other_load_paths(path, d) {
        if !load.exists() {
            return Ok(None);
        }
        let rec = Recording::open(&load)?;
        let scene_k = rec.scene()?;
        let Some(s_k) = analysis::flow(
            &rec.diagnostics,
            &scene_k.flow_setup(),
            rec.particle_counts(),
            None,
            analysis::steady_event(&rec.events),
        ) else {
            return Ok(None);
        };
        directions.push(unit(&scene_k));
        velocities.push(s_k.darcy_velocity[..d].to_vec());
    }
    Ok(Some(crate::data::PermeabilityTensor::from_load_set(
        scene.nu,
        scene.force_magnitude(),
        &directions,
        &velocities,
    )))
}
