//! The glue between a run and its recording: which state goes to which topic and when.
//! The recorder itself ([`crate::record::Recorder`]) writes messages and knows no solver.

use super::flow::FlowSim;
use super::snapshots::CarriedRecords;
use super::Observer;
use crate::data::DiffusionDiagnostics;
use crate::data::{ConcentrationMsg, Diagnostics, EventKind, ParticlesMsg};
use crate::record::{RecordError, Recorder};
use crate::solver::DiffusionSim;
use crate::solver::Simulation;

/// Records a flow or dispersion run: /diagnostics at every record, /particles (and
/// /concentration) every N steps, /tracers every M steps once tagged, /viz/particles, /events.
pub struct FlowRecorder {
    pub recorder: Recorder,
    particles_every: u64,
    tracers_every: u64,
    viz_every: u64,
}

impl FlowRecorder {
    /// A recording of a flow run at `path`, with more entries for its metadata record.
    pub fn create<const D: usize>(
        path: &std::path::Path,
        sim: &Simulation<D>,
        extra: std::collections::BTreeMap<String, String>,
    ) -> Result<Self, RecordError> {
        let recorder = Recorder::create_with_metadata(
            path,
            &sim.scene,
            (sim.particles.n_fluid, sim.particles.n_boundary()),
            extra,
        )?;
        let r = &sim.scene.record;
        Ok(FlowRecorder {
            recorder,
            particles_every: r.particles_every as u64,
            tracers_every: r.tracers_every as u64,
            viz_every: r.viz_every as u64,
        })
    }

    fn tracers(&mut self, sim: &impl CarriedRecords) {
        if let Some(msg) = sim.tracers_msg() {
            self.recorder.tracers(&msg);
        }
    }
}

/// A foxglove.PointCloud of the particles: little-endian f32 x, y (z in 3D), speed, pressure,
/// kind.
fn flow_point_cloud<const D: usize>(sim: &Simulation<D>) -> Vec<(&'static str, Vec<f32>)>
where
    Simulation<D>: FlowSim,
{
    let p = &sim.particles;
    let mut cols = vec![
        ("x", p.pos[0].iter().map(|&v| v as f32).collect()),
        ("y", p.pos[1].iter().map(|&v| v as f32).collect()),
    ];
    if D == 3 {
        cols.push(("z", p.pos[D - 1].iter().map(|&v| v as f32).collect()));
    }
    cols.extend([
        (
            "speed",
            (0..p.len())
                .map(|i| {
                    let u: [f64; D] = std::array::from_fn(|k| p.vel[k][i]);
                    crate::vector::norm(u) as f32
                })
                .collect(),
        ),
        (
            "pressure",
            p.rho.iter().map(|&r| sim.pressure_of(r) as f32).collect(),
        ),
        (
            "kind",
            (0..p.len()).map(|i| p.kind(i).code() as f32).collect(),
        ),
    ]);
    cols
}

impl<const D: usize> Observer<Simulation<D>> for FlowRecorder
where
    Simulation<D>: FlowSim + CarriedRecords,
{
    fn step(&mut self, sim: &Simulation<D>, diagnostics: Option<&Diagnostics>) {
        if let Some(d) = diagnostics {
            self.recorder.diagnostics(d);
        }
        if self.particles_every > 0 && sim.step.is_multiple_of(self.particles_every) {
            self.recorder.particles(&ParticlesMsg::from_sim(sim));
            if let Some(m) = sim.concentration_msg() {
                self.recorder.concentration(&m);
            }
        }
        if sim.tag_time.is_some() && sim.step.is_multiple_of(self.tracers_every) {
            self.tracers(sim);
        }
        if self.viz_every > 0 && sim.step.is_multiple_of(self.viz_every) {
            self.recorder.point_cloud(sim.time, &flow_point_cloud(sim));
        }
    }

    fn event(&mut self, sim: &Simulation<D>, kind: EventKind, message: &str) {
        self.recorder.event_at(sim.time, sim.step, kind, message);
        match kind {
            // the state right after tagging, and the final state, always go in
            EventKind::TracersTagged => {
                self.tracers(sim);
                self.recorder.particles(&ParticlesMsg::from_sim(sim));
            }
            EventKind::CellSolved => {
                if let Some(m) = sim.cell_problem_msg() {
                    self.recorder.cell_problem(&m);
                    self.recorder.point_cloud(m.time, &m.point_cloud());
                }
            }
            // an interrupted run ends with the state a resume picks up from
            EventKind::Finished | EventKind::Interrupted => {
                if sim.tag_time.is_some() && !sim.step.is_multiple_of(self.tracers_every) {
                    self.tracers(sim);
                }
                if self.particles_every == 0 || !sim.step.is_multiple_of(self.particles_every) {
                    self.recorder.particles(&ParticlesMsg::from_sim(sim));
                    if let Some(m) = sim.concentration_msg() {
                        self.recorder.concentration(&m);
                    }
                }
            }
            _ => {}
        }
    }

    fn failure(&self) -> Option<String> {
        self.recorder.failure()
    }
}

/// Records a diffusion run: /transport every K steps, /concentration every N steps and at the
/// end, /viz/particles (x, y, C, kind) every `viz_every` steps, /events.
pub struct DiffusionRecorder {
    pub recorder: Recorder,
    particles_every: u64,
    viz_every: u64,
}

impl DiffusionRecorder {
    pub fn create<const D: usize>(
        path: &std::path::Path,
        sim: &DiffusionSim<D>,
    ) -> Result<Self, RecordError> {
        let recorder = Recorder::create_with_metadata(
            path,
            &sim.scene,
            (sim.particles.n_fluid, sim.particles.n_boundary()),
            Default::default(),
        )?;
        let r = &sim.scene.record;
        Ok(DiffusionRecorder {
            recorder,
            particles_every: r.particles_every as u64,
            viz_every: r.viz_every as u64,
        })
    }
    fn snapshot<const D: usize>(&mut self, sim: &DiffusionSim<D>) {
        self.recorder
            .concentration(&ConcentrationMsg::from_sim(sim));
    }
    fn viz<const D: usize>(&mut self, sim: &DiffusionSim<D>) {
        let n = sim.n_active;
        let p = &sim.particles;
        let c = sim.concentration(0);
        let mut cols = vec![
            ("x", p.pos[0][..n].iter().map(|&v| v as f32).collect()),
            ("y", p.pos[1][..n].iter().map(|&v| v as f32).collect()),
        ];
        if D == 3 {
            cols.push(("z", p.pos[D - 1][..n].iter().map(|&v| v as f32).collect()));
        }
        cols.extend([
            ("concentration", c.iter().map(|&v| v as f32).collect()),
            ("kind", (0..n).map(|i| p.kind(i).code() as f32).collect()),
        ]);
        self.recorder.point_cloud(sim.time, &cols);
    }
}

impl<const D: usize> Observer<DiffusionSim<D>> for DiffusionRecorder {
    fn step(&mut self, sim: &DiffusionSim<D>, d: Option<&DiffusionDiagnostics>) {
        let Some(d) = d else { return };
        self.recorder.transport(d);
        if self.particles_every > 0 && sim.step.is_multiple_of(self.particles_every) {
            self.snapshot(sim);
        }
        if self.viz_every > 0 && sim.step.is_multiple_of(self.viz_every) {
            self.viz(sim);
        }
    }
    fn event(&mut self, sim: &DiffusionSim<D>, kind: EventKind, message: &str) {
        self.recorder.event_at(sim.time, sim.step, kind, message);
        if matches!(kind, EventKind::Finished | EventKind::Interrupted) {
            self.snapshot(sim);
            self.viz(sim);
        }
    }
    fn failure(&self) -> Option<String> {
        self.recorder.failure()
    }
}
