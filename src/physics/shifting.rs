//! Particle shifting: a numerical regulariser that the report does not use.
//!
//! In a steady flow the particles of chapter 3 keep their lattice for a while and then, as
//! they shear past the inclusions, disorder and pair up (section 3.4.2.4). On a disordered,
//! clumped field the kernel sums lose accuracy: with the report's settings the Darcy
//! velocity of `square-lattice` falls 3-8% below its ordered steady value once the lattice
//! breaks (t = 0.3-0.8 s) and stays about 3% low. Shifting moves each fluid particle a little
//! down the gradient of the particle concentration, so that the particles stay evenly spread
//! without a lattice (Lind et al. 2012, J. Comput. Phys. 231, 1499; with the advective
//! scaling of Skillen et al. 2013, Comput. Methods Appl. Mech. Eng. 265, 163):
//!
//!   dr_a = -A h |u_a| tau grad C_a,
//!   grad C_a = sum_b V_b (1 + R (W_ab / W(dx))^4) grad_a W_ab,   R = 0.2,
//!
//! so a particle moves by a small share of the distance it is carried (at most 0.05 dx per
//! step), and a particle at rest never moves. Velocity and density are carried to the new
//! position by a first-order Taylor step, u_a += (grad u)_a . dr_a, with SPH gradients over
//! the same neighbours (boundary particles with the extrapolated velocities of eq 3.40). The
//! sums are taken in the midpoint pass of the step (the pairs are there already) and the
//! shift is applied after the corrector.
//!
//! The same gradient relaxes the particles as placed before a steady solve: a lattice cut by
//! a curved surface leaves the fluid particles next to it between half a layer and a layer
//! and a half from the boundary ring, unevenly, and a solve on them keeps that noise (on
//! `square-lattice` k_xx and k_yy differed by 0.4-1.1% and did not converge monotonically).
//! Sweeps of dr_a = -RELAX_COEFF h^2 grad C_a with the solids' boundary particles held move
//! them to an even spread (SPHinXsys relaxes its bodies the same way before a run).

use crate::kernels::Kernel;
use crate::neighbors::{Domain, NeighborList};
use crate::particles::Particles;
use rayon::prelude::*;

/// Lind et al.'s anti-clumping weight R (with exponent 4).
const ANTI_CLUMPING: f64 = 0.2;
/// No particle shifts by more than this share of dx in one step.
const MAX_SHIFT: f64 = 0.05;

/// 1 / W(dx), for the anti-clumping weight.
#[derive(Debug, Clone, Copy)]
pub struct AntiClumping {
    inv_w_dx: f64,
}

impl AntiClumping {
    pub fn new<K: Kernel>(h: f64, dx: f64) -> Self {
        AntiClumping {
            inv_w_dx: 1.0 / K::w(dx, h),
        }
    }
}

/// The neighbour sums of one fluid particle that shifting needs: grad C (with the
/// anti-clumping weight), grad u as [du/dx, du/dy, dv/dx, dv/dy], and grad rho.
#[derive(Debug, Clone, Copy, Default)]
pub struct ShiftSums {
    grad_c: [f64; 2],
    grad_u: [f64; 4],
    grad_rho: [f64; 2],
}

impl ShiftSums {
    /// One neighbour b of a: `w` = W_ab, `vol_f` = V_b (dW/dr) / r, (`rx`, `ry`) = r_a - r_b,
    /// `du` = u_b - u_a (the extrapolated velocity for a boundary particle), `drho` = rho_b - rho_a.
    #[inline(always)]
    pub fn add(
        &mut self,
        clump: &AntiClumping,
        w: f64,
        vol_f: f64,
        rx: f64,
        ry: f64,
        du: [f64; 2],
        drho: f64,
    ) {
        let (gx, gy) = (vol_f * rx, vol_f * ry);
        let q = w * clump.inv_w_dx;
        let q2 = q * q;
        let c = 1.0 + ANTI_CLUMPING * q2 * q2;
        self.grad_c[0] += c * gx;
        self.grad_c[1] += c * gy;
        self.grad_u[0] += du[0] * gx;
        self.grad_u[1] += du[0] * gy;
        self.grad_u[2] += du[1] * gx;
        self.grad_u[3] += du[1] * gy;
        self.grad_rho[0] += drho * gx;
        self.grad_rho[1] += drho * gy;
    }

    /// The shift of a particle moving at `u` over a step `tau` with coefficient `coeff` (A).
    pub fn shift(&self, u: [f64; 2], h: f64, dx: f64, coeff: f64, tau: f64) -> Shift {
        let [sx, sy] = self.down_gradient(coeff * h * u[0].hypot(u[1]) * tau, dx);
        let g = &self.grad_u;
        Shift {
            dx: sx,
            dy: sy,
            dvx: g[0] * sx + g[1] * sy,
            dvy: g[2] * sx + g[3] * sy,
            drho: self.grad_rho[0] * sx + self.grad_rho[1] * sy,
        }
    }

    /// -d grad C, at most `MAX_SHIFT` dx long.
    fn down_gradient(&self, d: f64, dx: f64) -> [f64; 2] {
        let (mut sx, mut sy) = (-d * self.grad_c[0], -d * self.grad_c[1]);
        let len = sx.hypot(sy);
        if len > MAX_SHIFT * dx {
            let s = MAX_SHIFT * dx / len;
            sx *= s;
            sy *= s;
        }
        [sx, sy]
    }
}

/// Relaxation before a steady solve: shift = -RELAX_COEFF h^2 grad C per sweep (a pseudo-time
/// of shifting with no flow).
pub const RELAX_COEFF: f64 = 0.2;
/// Relaxation stops once no particle moves more than this share of dx in a sweep.
pub const RELAX_TOLERANCE: f64 = 5e-4;

impl ShiftSums {
    /// The relaxation shift of a particle at rest (grad C alone, each sweep at most
    /// `MAX_SHIFT` dx): what the sweeps of a relaxation move it by.
    pub fn relax(&self, h: f64, dx: f64) -> [f64; 2] {
        self.down_gradient(RELAX_COEFF * h * h, dx)
    }
}

/// One relaxation sweep: the shift of every fluid particle (boundary particles are held),
/// from its neighbours in `nl` within the kernel's reach.
pub fn relaxation_shifts<K: Kernel>(
    p: &Particles,
    nl: &NeighborList,
    domain: &Domain,
    h: f64,
    dx: f64,
    rho0: f64,
) -> Vec<[f64; 2]> {
    let clump = AntiClumping::new::<K>(h, dx);
    let reach2 = (K::SUPPORT * h).powi(2);
    (0..p.n_fluid)
        .into_par_iter()
        .map(|a| {
            let mut sums = ShiftSums::default();
            for &b in nl.of(a) {
                let b = b as usize;
                let (rx, ry) = domain.delta(p.pos[0][a] - p.pos[0][b], p.pos[1][a] - p.pos[1][b]);
                let r2 = rx * rx + ry * ry;
                if b == a || r2 >= reach2 || r2 == 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let vol_f = p.mass[b] / rho0 * K::dw_dr(r, h) / r;
                sums.add(&clump, K::w(r, h), vol_f, rx, ry, [0.0, 0.0], 0.0);
            }
            sums.relax(h, dx)
        })
        .collect()
}

/// What shifting does to one fluid particle in one step: the shift and the Taylor
/// corrections of velocity and density that go with it.
#[derive(Debug, Clone, Copy, Default)]
pub struct Shift {
    pub dx: f64,
    pub dy: f64,
    pub dvx: f64,
    pub dvy: f64,
    pub drho: f64,
}
