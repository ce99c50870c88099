//! Particles as a struct of arrays, in D = 2 or 3 dimensions (one array per axis). Fluid
//! particles come first (`0..n_fluid`), then boundary particles; both parts are kept in
//! neighbour-cell order.

/// Marks a fluid particle in [`Particles::surface`].
pub const FLUID: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct Particles<const D: usize = 2> {
    /// Stable identity (particles are reordered as they move).
    pub id: Vec<u32>,
    /// Position by axis (`pos[0]` x, `pos[1]` y, `pos[2]` z).
    pub pos: [Vec<f64>; D],
    /// Velocity by axis.
    pub vel: [Vec<f64>; D],
    pub rho: Vec<f64>,
    pub mass: Vec<f64>,
    /// Surface a boundary particle belongs to, or [`FLUID`].
    pub surface: Vec<u32>,
    /// Cell crossings by axis, so that the position in the infinite periodic medium is
    /// x + cross[0] * lx (figure 5.1).
    pub cross: [Vec<i32>; D],
    /// Tagged as a tracer (section 5.1).
    pub tracer: Vec<bool>,
    /// Trajectory length since tagging (accumulated every step for fluid particles).
    pub path: Vec<f64>,
    /// Unwrapped position at tagging, by axis.
    pub origin: [Vec<f64>; D],
    pub n_fluid: usize,
}

impl<const D: usize> Default for Particles<D> {
    fn default() -> Self {
        Particles {
            id: vec![],
            pos: std::array::from_fn(|_| vec![]),
            vel: std::array::from_fn(|_| vec![]),
            rho: vec![],
            mass: vec![],
            surface: vec![],
            cross: std::array::from_fn(|_| vec![]),
            tracer: vec![],
            path: vec![],
            origin: std::array::from_fn(|_| vec![]),
            n_fluid: 0,
        }
    }
}

impl<const D: usize> Particles<D> {
    /// What particle i is (the `kind` the recordings store).
    pub fn kind(&self, i: usize) -> crate::data::ParticleKind {
        use crate::data::ParticleKind;
        if self.surface[i] != FLUID {
            ParticleKind::Boundary
        } else if self.tracer[i] {
            ParticleKind::Tracer
        } else {
            ParticleKind::Fluid
        }
    }

    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    pub fn n_boundary(&self) -> usize {
        self.len() - self.n_fluid
    }
    /// Particle i's position.
    #[inline(always)]
    pub fn position(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|a| self.pos[a][i])
    }
    /// Particle i's velocity.
    #[inline(always)]
    pub fn velocity(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|a| self.vel[a][i])
    }
    pub fn push(&mut self, at: [f64; D], mass: f64, rho: f64, surface: u32) {
        self.id.push(self.id.len() as u32);
        for a in 0..D {
            self.pos[a].push(at[a]);
            self.vel[a].push(0.0);
            self.cross[a].push(0);
            self.origin[a].push(at[a]);
        }
        self.rho.push(rho);
        self.mass.push(mass);
        self.surface.push(surface);
        self.tracer.push(false);
        self.path.push(0.0);
    }

    /// Reorders every array so that new index i holds old index perm[i].
    pub fn permute(&mut self, perm: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            let out: Vec<T> = perm.iter().map(|&i| v[i as usize]).collect();
            *v = out;
        }
        apply(&mut self.id, perm);
        for a in 0..D {
            apply(&mut self.pos[a], perm);
            apply(&mut self.vel[a], perm);
            apply(&mut self.cross[a], perm);
            apply(&mut self.origin[a], perm);
        }
        apply(&mut self.rho, perm);
        apply(&mut self.mass, perm);
        apply(&mut self.surface, perm);
        apply(&mut self.tracer, perm);
        apply(&mut self.path, perm);
    }
}
