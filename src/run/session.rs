//! What `poresph run` does, as a library call: a run of any physics, fresh or resumed from a
//! recording, with its recording written alongside, to one [`Summary`].

use super::engine::Observer;
use super::recorder::{DiffusionRecorder, FlowRecorder};
use super::{run_diffusion, run_from, summarise, FlowStart, Resumed};
use crate::data::{DiffusionSummary, EventKind, ParticlesMsg, RunSummary};
use crate::error::{RunError, SceneError};
use crate::record::{RecordError, Recording};
use crate::scene::{Physics, Resolved};
use crate::solver::{DiffusionSim, Simulation};
use std::path::{Path, PathBuf};

/// The results of a run, per physics (`run --json` prints the one that applies).
#[derive(Debug, Clone, serde::Serialize)]
#[serde(untagged)]
pub enum Summary {
    /// Flow, tracers, dispersion (chapters 3 and 5).
    Flow(RunSummary),
    /// Diffusion on fixed particles (chapter 4).
    Diffusion(DiffusionSummary),
}

/// How a run starts: from a scene, or from a recording's last snapshot.
pub enum Start {
    Fresh(Resolved),
    /// `cap`: the step cap (`--max-steps`) the recorded run was given, which a resume keeps
    /// unless it is given another.
    Resume {
        from: PathBuf,
        scene: Box<Resolved>,
        snapshot: Box<ParticlesMsg>,
        resumed: Resumed,
        cap: Option<u64>,
    },
}

/// The metadata entry a recording keeps its run's step cap (`run --max-steps`) in.
pub const MAX_STEPS_CAP: &str = "max_steps_cap";

impl Start {
    pub fn scene(&self) -> &Resolved {
        match self {
            Start::Fresh(s) => s,
            Start::Resume { scene, .. } => scene,
        }
    }

    /// The step cap the recorded run was given (`run --max-steps`), for a resume.
    pub fn recorded_cap(&self) -> Option<u64> {
        match self {
            Start::Fresh(_) => None,
            Start::Resume { cap, .. } => *cap,
        }
    }
}

/// Why a run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// Bad input (exit code 2).
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// A recording that cannot be read or written (exit code 2).
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A recording that cannot be resumed (exit code 2).
    #[error("{0}")]
    Resume(String),
    /// The run went unstable (exit code 3).
    #[error(transparent)]
    Run(#[from] RunError),
}

/// What the caller sees of a run as it goes: lines of text (the start line, the recording
/// written) and the observer calls of a flow or diffusion run.
pub trait Progress:
    Observer<Simulation> + Observer<Simulation<3>> + Observer<DiffusionSim> + Observer<DiffusionSim<3>>
{
    fn line(&mut self, text: &str);
}

/// A run that says nothing as it goes (the studies' runs).
impl Progress for crate::run::Quiet {
    fn line(&mut self, _: &str) {}
}

/// Where `run --resume REC` picks up: the last /particles snapshot of REC, the diagnostics up
/// to it and whether steady state had been found by then.
pub fn resume_point(rec: &Recording) -> Result<Start, SessionError> {
    let path = Path::new(&rec.path);
    let scene = rec.scene().map_err(|e| {
        SessionError::Resume(format!(
            "the scene stored in the recording does not resolve: {e}"
        ))
    })?;
    if scene.physics != Physics::Flow {
        return Err(SessionError::Resume(format!(
            "{}: resume continues flow runs (physics = \"flow\"); this is a {:?} run, whose snapshots do not hold the concentration state",
            path.display(),
            scene.physics
        )));
    }
    let Some(snapshot) = rec.last_particles()? else {
        return Err(SessionError::Resume(format!(
            "{} has no /particles snapshot to resume from",
            path.display()
        )));
    };
    let step = snapshot.step;
    let history: Vec<_> = rec
        .diagnostics
        .iter()
        .filter(|d| d.step <= step)
        .cloned()
        .collect();
    let steady_time = rec
        .events
        .iter()
        .find(|e| e.kind == EventKind::Steady && e.step <= step)
        .map(|e| e.time);
    let cap = rec.metadata.get(MAX_STEPS_CAP).and_then(|v| v.parse().ok());
    Ok(Start::Resume {
        from: path.to_path_buf(),
        scene: Box::new(scene),
        snapshot: Box::new(snapshot),
        resumed: Resumed {
            history,
            steady_time,
        },
        cap,
    })
}

/// Runs `start` to its end (or `max_steps`), recording into `out` when given.
pub fn execute(
    start: Start,
    max_steps: Option<u64>,
    out: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<Summary, SessionError> {
    check_footprint(start.scene(), available_memory(), progress)?;
    if let Start::Fresh(scene) = &start {
        if scene.physics == Physics::Diffusion {
            return Ok(Summary::Diffusion(execute_diffusion(
                scene.clone(),
                max_steps,
                out,
                progress,
            )?));
        }
    }
    Ok(Summary::Flow(match start.scene().dimension() {
        3 => execute_flow_with::<3>(start, max_steps, out, progress, None)?,
        _ => execute_flow_with::<2>(start, max_steps, out, progress, None)?,
    }))
}

/// The scene with its sound speed refined by a pre-run when it asks for one (eq 3.22).
fn refined(scene: Resolved, progress: &mut dyn Progress) -> Result<Resolved, RunError> {
    if scene.prerun_across.is_some() {
        progress.line(&format!(
            "{}: pre-run for the sound speed (eq 3.22)",
            scene.name
        ));
    }
    super::prerun::refine_sound_speed(scene)
}

/// The recorder first, then the caller's display: every call goes to both.
struct Tee<'a, R> {
    recorder: Option<R>,
    progress: &'a mut dyn Progress,
}

macro_rules! tee_observer {
    ($solver:ty, $recorder:ty) => {
        impl Observer<$solver> for Tee<'_, $recorder> {
            fn step(&mut self, sim: &$solver, record: Option<&<$solver as super::Solver>::Record>) {
                if let Some(r) = self.recorder.as_mut() {
                    r.step(sim, record);
                }
                Observer::<$solver>::step(self.progress, sim, record);
            }
            fn event(&mut self, sim: &$solver, kind: EventKind, message: &str) {
                if let Some(r) = self.recorder.as_mut() {
                    r.event(sim, kind, message);
                }
                Observer::<$solver>::event(self.progress, sim, kind, message);
            }
            fn failure(&self) -> Option<String> {
                self.recorder.as_ref().and_then(|r| r.recorder.failure())
            }
            fn status(&self) -> crate::solver::Status {
                Observer::<$solver>::status(self.progress)
            }
        }
    };
}
tee_observer!(DiffusionSim<2>, DiffusionRecorder);
tee_observer!(DiffusionSim<3>, DiffusionRecorder);

tee_observer!(Simulation<2>, FlowRecorder);
tee_observer!(Simulation<3>, FlowRecorder);

/// A flow run in D dimensions, fresh or resumed, recorded into `out` when given, with the
/// tensor's other loads when the scene asks for them; `preset`: the steady field a first load
/// solved for this one (a load with a preset runs no further loads).
fn execute_flow_with<const D: usize>(
    start: Start,
    max_steps: Option<u64>,
    out: Option<&Path>,
    progress: &mut dyn Progress,
    preset: Option<crate::solver::flow::SteadyState>,
) -> Result<RunSummary, SessionError>
where
    Simulation<D>: super::flow::FlowSim + crate::solver::flow::InCell,
    for<'a> Tee<'a, FlowRecorder>: Observer<Simulation<D>>,
{
    let resuming = matches!(start, Start::Resume { .. });
    let (mut sim, recorder, flow_start) = match start {
        Start::Fresh(scene) => {
            let sim =
                <Simulation<D> as crate::solver::flow::InCell>::in_cell(refined(scene, progress)?);
            let recorder = out
                .map(|p| FlowRecorder::create(p, &sim, cap_metadata(max_steps)))
                .transpose()?;
            let start = preset.map_or(FlowStart::Fresh, FlowStart::Preset);
            (sim, recorder, start)
        }
        Start::Resume {
            from,
            scene,
            snapshot,
            resumed,
            ..
        } => {
            let sim = Simulation::<D>::from_snapshot(refined(*scene, progress)?, &snapshot)
                .map_err(|m| {
                    SessionError::Resume(format!("cannot resume {}: {m}", from.display()))
                })?;
            let recorder = match out {
                Some(p) => {
                    let mut meta = cap_metadata(max_steps);
                    meta.insert("resumed_from".to_string(), from.display().to_string());
                    meta.insert("resumed_at_step".to_string(), sim.step.to_string());
                    let mut r = FlowRecorder::create(p, &sim, meta)?;
                    r.recorder.copy_until(&from, snapshot.time)?;
                    Some(r)
                }
                None => None,
            };
            (sim, recorder, FlowStart::Resumed(resumed))
        }
    };
    let (summary, progress) =
        run_recorded(&mut sim, recorder, flow_start, max_steps, out, progress)?;
    let mut summary = summary;
    if sim.tag_time.is_some() {
        // the tracers' results come from their recorded moments, as a replay reads them
        match out {
            Some(p) => {
                let rec = crate::record::Recording::open(p)?;
                crate::analysis::add_tracer_results(
                    &mut summary,
                    &rec.tracers,
                    &rec.diagnostics,
                    &sim.scene.drive_components(),
                    sim.scene.nominal_porosity,
                )
                .map_err(|e| RecordError::Decode {
                    path: p.display().to_string(),
                    topic: "/tracers".into(),
                    message: e.to_string(),
                })?;
            }
            None => summary.notes.push("tortuosity, seepage velocity and effective porosity come from the recorded tracers: run without --no-record (or analyze the recording)".into()),
        }
    }
    if sim.scene.tensor && !resuming {
        summary.permeability_tensor = other_loads(&sim, &summary, max_steps, out, progress)?;
    }
    Ok(summary)
}

/// A flow run in D dimensions with its start line, recorded when `recorder` is given, to its
/// summary (the recording closed, its path in the summary); the progress handed back.
fn run_recorded<'p, const D: usize>(
    sim: &mut Simulation<D>,
    recorder: Option<FlowRecorder>,
    flow_start: FlowStart,
    max_steps: Option<u64>,
    out: Option<&Path>,
    progress: &'p mut dyn Progress,
) -> Result<(RunSummary, &'p mut dyn Progress), SessionError>
where
    Simulation<D>: super::flow::FlowSim,
    for<'a> Tee<'a, FlowRecorder>: Observer<Simulation<D>>,
{
    let s = &sim.scene;
    progress.line(&format!(
        "{}: {} ({}); {} fluid + {} boundary particles, dx = {:.3e} m ({}), h = {:.3e} m, c = {:.3e} m/s{}, kernel {}",
        s.name,
        match s.numerics.flow_solver {
            crate::scene::FlowSolver::Steady => "steady Stokes solve",
            _ => "explicit time stepping",
        },
        s.flow_solver_why,
        sim.particles.n_fluid,
        sim.particles.n_boundary(),
        s.dx,
        s.resolution_source(),
        s.h,
        s.c,
        s.sound_speed_source.describe(),
        s.kernel.name()
    ));
    if let Some(m) = s.medium.as_ref() {
        progress.line(&medium_line(m));
    }
    if let Some(v) = s.volume.as_ref() {
        progress.line(&volume_line(v));
    }
    let mut tee = Tee { recorder, progress };
    let outcome = run_from(sim, max_steps, &mut tee, flow_start);
    let closed = close(tee.recorder.take().map(|r| r.recorder), out, tee.progress);
    // the run's own error first: a recording that failed stopped the run, and says so there
    let outcome = outcome?;
    closed?;
    let mut summary = summarise(sim, &outcome);
    summary.recording = out.map(|p| p.display().to_string());
    Ok((summary, tee.progress))
}

/// Where load `k` (2, or 3 in space) of the tensor of the run recorded at `first` is
/// recorded: NAME-load{k}.mcap beside it.
pub fn load_path(first: &Path, k: usize) -> PathBuf {
    first.with_file_name(format!(
        "{}-load{k}.mcap",
        first
            .file_stem()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default()
    ))
}

/// The recordings of a tensor's other loads beside `first`, for a scene in `dimension` D.
pub fn other_load_paths(first: &Path, dimension: usize) -> Vec<PathBuf> {
    (2..=dimension).map(|k| load_path(first, k)).collect()
}

/// One line on a pixel medium: the picture, its cell, porosities and throats.
fn medium_line(m: &crate::scene::media::PixelMedium) -> String {
    let r = &m.report;
    let t = |v: Option<f64>| v.map_or("none".to_string(), |t| format!("{t:.3e} m"));
    format!(
        "medium: {} ({} x {} pixels of {:.3e} m{}; x along the columns, y up the rows), porosity {:.4} nominal, {:.4} connected; critical throat x {}, y {}",
        m.name,
        r.width_px,
        r.height_px,
        r.pixel_size,
        if r.mirrored { ", mirrored" } else { "" },
        r.nominal_porosity,
        r.effective_porosity,
        t(r.throat[0]),
        t(r.throat[1])
    )
}

fn volume_line(v: &crate::scene::voxels::VoxelMedium) -> String {
    let r = &v.report;
    let t = |v: Option<f64>| v.map_or("none".to_string(), |t| format!("{t:.3e} m"));
    let [nx, ny, nz] = r.dims;
    format!(
        "medium: {} ({nx} x {ny} x {nz} voxels of {:.3e} m{}), porosity {:.4} nominal, {:.4} connected; critical throat x {}, y {}, z {}",
        v.name,
        r.voxel_size,
        r.cut_words(),
        r.nominal_porosity,
        r.effective_porosity,
        t(r.throat[0]),
        t(r.throat[1]),
        t(r.throat[2])
    )
}

/// The tensor's other loads: the same set-up driven at right angles (in space, along the two
/// directions completing a right-handed frame), each recorded next to the first
/// (`NAME-load{k}.mcap`), each installing the field the first load's steady solve solved for
/// it. None, with a line saying why, when the pore space does not span the cell that way (no
/// flow crosses it: the tensor is then the first load's column alone).
fn other_loads<const D: usize>(
    first: &Simulation<D>,
    summary: &RunSummary,
    max_steps: Option<u64>,
    out: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<Option<crate::data::PermeabilityTensor>, SessionError>
where
    Simulation<D>: super::flow::FlowSim + crate::solver::flow::InCell,
    for<'a> Tee<'a, FlowRecorder>: Observer<Simulation<D>>,
{
    let scenes = match first.scene.other_loads() {
        Ok(s) => s,
        Err(e) => {
            progress.line(&format!(
                "{}: no second load for the tensor: {e}",
                first.scene.name
            ));
            return Ok(None);
        }
    };
    let mut directions = vec![first.scene.drive_unit::<D>().to_vec()];
    let mut velocities = vec![summary.darcy_velocity[..D].to_vec()];
    let mut recordings = vec![];
    for (i, scene) in scenes.into_iter().enumerate() {
        let k = i + 2;
        let out_k = out.map(|p| load_path(p, k));
        // the load's direction as its scene resolves it, as the replay reads it
        let e = scene.drive_unit::<D>().to_vec();
        if D == 2 {
            progress.line(&format!(
                "{}: second load at {} deg from +x for the permeability tensor",
                first.scene.name, scene.drive_angle_deg
            ));
        } else {
            progress.line(&format!(
                "{}: load {k} along ({:.4}, {:.4}, {:.4}) for the permeability tensor",
                first.scene.name, e[0], e[1], e[2]
            ));
        }
        // a steady solve of the first load solved this one too
        let preset = first.steady.as_ref().and_then(|st| {
            st.other_loads
                .get(i)
                .cloned()
                .map(|field| crate::solver::flow::SteadyState {
                    field,
                    other_loads: vec![],
                    ..st.clone()
                })
        });
        let s_k = execute_flow_with::<D>(
            Start::Fresh(scene),
            max_steps,
            out_k.as_deref(),
            progress,
            preset,
        )?;
        directions.push(e);
        velocities.push(s_k.darcy_velocity[..D].to_vec());
        recordings.push(s_k.recording);
    }
    let mut k = crate::data::PermeabilityTensor::from_load_set(
        first.scene.nu,
        first.scene.force_magnitude(),
        &directions,
        &velocities,
    );
    let mut recordings = recordings.into_iter();
    k.second_load = recordings.next().flatten();
    k.third_load = recordings.next().flatten();
    Ok(Some(k))
}

fn execute_diffusion(
    scene: Resolved,
    max_steps: Option<u64>,
    out: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<DiffusionSummary, SessionError> {
    if scene.dimension() == 3 {
        return execute_diffusion_in(DiffusionSim::<3>::new_3d(scene), max_steps, out, progress);
    }
    execute_diffusion_in(DiffusionSim::new(scene), max_steps, out, progress)
}

/// A diffusion run in D dimensions with its start line, recorded when `out` is given.
fn execute_diffusion_in<const D: usize>(
    mut sim: DiffusionSim<D>,
    max_steps: Option<u64>,
    out: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<DiffusionSummary, SessionError>
where
    for<'a> Tee<'a, DiffusionRecorder>: Observer<DiffusionSim<D>>,
{
    let s = &sim.scene;
    if let Some(m) = s.medium.as_ref() {
        progress.line(&medium_line(m));
    }
    if let Some(v) = s.volume.as_ref() {
        progress.line(&volume_line(v));
    }
    for note in super::medium_notes(s) {
        progress.line(&format!("warning: {note}"));
    }
    progress.line(&format!(
        "{}: {} fluid + {} boundary particles ({} carry concentration), dx = {:.3e} m ({}), h = {:.3e} m, tau = {:.3e} s (eq 4.4), kernel {}",
        s.name,
        sim.particles.n_fluid,
        sim.particles.n_boundary(),
        sim.n_active,
        s.dx,
        s.resolution_source(),
        s.h,
        sim.stable_time_step(),
        s.kernel.name()
    ));
    let recorder = out
        .map(|p| DiffusionRecorder::create(p, &sim))
        .transpose()?;
    let mut tee = Tee { recorder, progress };
    let outcome = run_diffusion(&mut sim, max_steps, &mut tee);
    let recorded = tee.recorder.is_some();
    let closed = close(tee.recorder.take().map(|r| r.recorder), out, tee.progress);
    let mut summary = outcome?;
    closed?;
    if recorded {
        summary.recording = out.map(|p| p.display().to_string());
    }
    Ok(summary)
}

/// Closes a run's recording (summary and indexes written) and says where it is.
fn close(
    recorder: Option<crate::record::Recorder>,
    out: Option<&Path>,
    progress: &mut dyn Progress,
) -> Result<(), RecordError> {
    if let Some(mut r) = recorder {
        r.finish()?;
        progress.line(&format!(
            "recording: {}",
            out.map(|p| p.display().to_string()).unwrap_or_default()
        ));
    }
    Ok(())
}

/// The step cap of a run as a metadata entry (none without one).
fn cap_metadata(max_steps: Option<u64>) -> std::collections::BTreeMap<String, String> {
    max_steps
        .map(|n| (MAX_STEPS_CAP.to_string(), n.to_string()))
        .into_iter()
        .collect()
}

/// Memory this machine can give a run now, bytes (MemAvailable of /proc/meminfo; None where
/// there is none to read).
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Refuses, before anything is allocated, a scene whose estimated memory exceeds what the
/// machine has (`available`, bytes), naming the key that set the particle spacing; says how
/// big a large set-up will be before it starts.
pub fn check_footprint(
    scene: &Resolved,
    available: Option<f64>,
    progress: &mut dyn Progress,
) -> Result<(), SceneError> {
    let f = scene.footprint();
    let key = if scene.across.is_some() {
        "resolution.across"
    } else {
        "resolution.dx"
    };
    let gib = |b: f64| b / (1u64 << 30) as f64;
    if let Some(avail) = available {
        // a size that is not a number (an absurd length somewhere) is refused as too big
        if !(f.bytes <= avail) {
            return Err(SceneError::invalid(
                key,
                format!(
                    "{} gives ~{:.3e} particles and ~{:.3e} neighbour pairs, ~{:.1} GiB, more than the {:.1} GiB this machine has available: lower {key} (dx = {:.3e} m now)",
                    scene.resolution_source(),
                    f.particles,
                    f.pairs,
                    gib(f.bytes),
                    gib(avail),
                    scene.dx
                ),
            ));
        }
    }
    if f.particles > 2e5 {
        progress.line(&format!("{}: setting up ~{:.2e} particles (~{:.1} GiB estimated); placement and neighbour lists take a while", scene.name, f.particles, gib(f.bytes)));
    }
    Ok(())
}
