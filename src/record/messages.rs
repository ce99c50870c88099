use crate::particles::FLUID;
use crate::run::EventKind;
use crate::simulation::Simulation;
use serde::{Deserialize, Serialize};

/// Full particle state (schemas/particles.schema.json), enough to analyse or resume.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ParticlesMsg {
    pub schema_version: String,
    pub time: f64,
    pub step: u64,
    pub lx: f64,
    pub ly: f64,
    pub id: Vec<u32>,
    /// 0 fluid, 1 boundary, 2 tracer
    pub kind: Vec<u8>,
    pub surface: Vec<u32>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub cross_x: Vec<i32>,
    pub cross_y: Vec<i32>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub rho: Vec<f64>,
    pub pressure: Vec<f64>,
    pub mass: Vec<f64>,
    /// What `run --resume` needs beyond the state above (schema 1.1; empty in 1.0 files).
    #[serde(default)]
    pub resume: Option<ResumeState>,
}

/// The solver state a bit-for-bit resume needs: the last midpoint rates the next predictor
/// reuses (section 3.2.8), the positions at the last neighbour build, and the tracer
/// trajectories, in storage order.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ResumeState {
    pub tau: f64,
    pub tag_time: Option<f64>,
    pub neighbor_builds: u64,
    pub ax: Vec<f64>,
    pub ay: Vec<f64>,
    pub drho: Vec<f64>,
    pub x_ref: Vec<f64>,
    pub y_ref: Vec<f64>,
    pub path: Vec<f64>,
    pub x0: Vec<f64>,
    pub y0: Vec<f64>,
}

impl ParticlesMsg {
    pub fn from_sim(sim: &Simulation) -> Self {
        let p = &sim.particles;
        let kind = (0..p.len())
            .map(|i| if p.surface[i] != FLUID { 1 } else if p.tracer[i] { 2 } else { 0 })
            .collect();
        ParticlesMsg {
            schema_version: super::SCHEMA_VERSION.into(),
            time: sim.time,
            step: sim.step,
            lx: sim.domain.lx,
            ly: sim.domain.ly,
            id: p.id.clone(),
            kind,
            surface: p.surface.clone(),
            x: p.x.clone(),
            y: p.y.clone(),
            cross_x: p.cross_x.clone(),
            cross_y: p.cross_y.clone(),
            vx: p.vx.clone(),
            vy: p.vy.clone(),
            rho: p.rho.clone(),
            pressure: p.rho.iter().map(|&r| sim.pressure_of(r)).collect(),
            mass: p.mass.clone(),
            resume: Some(sim.resume_state()),
        }
    }
}

/// Tracer state (schemas/tracers.schema.json): positions in the infinite periodic medium.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TracersMsg {
    pub schema_version: String,
    pub time: f64,
    pub step: u64,
    pub tag_time: f64,
    pub id: Vec<u32>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub x0: Vec<f64>,
    pub y0: Vec<f64>,
    pub path_length: Vec<f64>,
}

impl TracersMsg {
    /// Tracers sorted by id, so consecutive records line up whatever the storage order.
    pub fn from_sim(sim: &Simulation) -> Option<Self> {
        let tag_time = sim.tag_time?;
        let p = &sim.particles;
        let mut idx: Vec<usize> = (0..p.n_fluid).filter(|&i| p.tracer[i]).collect();
        idx.sort_unstable_by_key(|&i| p.id[i]);
        let u: Vec<[f64; 2]> = idx.iter().map(|&i| sim.unwrapped(i)).collect();
        Some(TracersMsg {
            schema_version: super::SCHEMA_VERSION.into(),
            time: sim.time,
            step: sim.step,
            tag_time,
            id: idx.iter().map(|&i| p.id[i]).collect(),
            x: u.iter().map(|v| v[0]).collect(),
            y: u.iter().map(|v| v[1]).collect(),
            x0: idx.iter().map(|&i| p.x0[i]).collect(),
            y0: idx.iter().map(|&i| p.y0[i]).collect(),
            path_length: idx.iter().map(|&i| p.path[i]).collect(),
        })
    }

    /// Moments of this record along `e` (L) and `t` (T) (eqs 5.2-5.5, 5.16).
    pub fn moments(&self, e: [f64; 2], t: [f64; 2]) -> crate::transport::TracerMoments {
        let pos: Vec<[f64; 2]> = self.x.iter().zip(&self.y).map(|(&x, &y)| [x, y]).collect();
        let start: Vec<[f64; 2]> = self.x0.iter().zip(&self.y0).map(|(&x, &y)| [x, y]).collect();
        crate::transport::moments(&pos, &start, &self.path_length, e, t)
    }
}

/// A run event (schemas/events.schema.json).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EventMsg {
    pub time: f64,
    pub step: u64,
    pub kind: EventKind,
    pub message: String,
}

/// Concentration state of a diffusion run (schemas/concentration.schema.json): the full
/// concentration C = C~ + G.R of each field at each carrier, in storage order.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ConcentrationMsg {
    pub schema_version: String,
    pub time: f64,
    pub step: u64,
    pub id: Vec<u32>,
    /// 0 fluid, 1 solid (composite media)
    pub kind: Vec<u8>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    /// The imposed macroscopic gradient of each field (eq 4.11), 1/m.
    pub gradients: Vec<[f64; 2]>,
    /// The concentration domain in unit cells [I, J]; each field holds I J values per particle.
    #[serde(default = "one_cell")]
    pub cells: [u32; 2],
    /// One array per field.
    pub c: Vec<Vec<f64>>,
}

impl ConcentrationMsg {
    /// The concentration a dispersion run carries, one field: every fluid particle's values
    /// for each cell of the domain, cell-major (cell (i, j) of particle a at
    /// (i + I j) n_fluid + a), with the particle positions in the unit cell.
    pub fn from_dispersal(sim: &Simulation) -> Option<Self> {
        let d = sim.dispersal.as_ref()?;
        let p = &sim.particles;
        let n = p.n_fluid;
        let nc = d.values.per_particle();
        let mut c = vec![0.0; n * nc];
        for a in 0..n {
            for q in 0..nc {
                c[q * n + a] = d.values.values[a * nc + q];
            }
        }
        Some(ConcentrationMsg {
            schema_version: super::SCHEMA_VERSION.into(),
            time: sim.time,
            step: sim.step,
            id: p.id[..n].to_vec(),
            kind: vec![0; n],
            x: p.x[..n].to_vec(),
            y: p.y[..n].to_vec(),
            gradients: vec![[0.0, 0.0]],
            cells: [d.values.cells[0] as u32, d.values.cells[1] as u32],
            c: vec![c],
        })
    }

    pub fn from_sim(sim: &crate::diffusion::DiffusionSim) -> Self {
        let p = &sim.particles;
        let n = sim.n_active;
        ConcentrationMsg {
            schema_version: super::SCHEMA_VERSION.into(),
            time: sim.time,
            step: sim.step,
            id: p.id[..n].to_vec(),
            kind: (0..n).map(|i| (p.surface[i] != FLUID) as u8).collect(),
            x: p.x[..n].to_vec(),
            y: p.y[..n].to_vec(),
            gradients: sim.gradients.clone(),
            cells: [sim.cells[0] as u32, sim.cells[1] as u32],
            c: (0..sim.fields.len()).map(|k| sim.concentration(k)).collect(),
        }
    }
}

fn one_cell() -> [u32; 2] {
    [1, 1]
}
