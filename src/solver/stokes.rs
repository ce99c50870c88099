//! Steady Stokes flow on the fixed particles of a flow scene (`numerics.flow_solver =
//! "steady"`): the steady state the explicit run of chapter 3 steps towards, solved for at
//! once. A permeability needs no more than that (Re -> 0, no sound waves, no time).
//!
//! The unknowns are the fluid particles' velocities u_a and pressures p_a where placement put
//! them. Per fluid particle a, with V = m / rho0 and grad_a W_ab = F_ab r_ab:
//!
//!   momentum (eq 3.36 at steady state, Re -> 0):
//!     - sum_b m_b nu (2 / rho0) F_ab (u_a - v_b) + (1/rho0) sum_b V_b (p_b - p_a) F_ab r_ab = f
//!   continuity (eq 3.5 at steady state, with pressure stabilisation):
//!     sum_b V_b (u_b - u_a) . F_ab r_ab - eps sum_b 2 V_b (p_a - p_b) F_ab = 0,
//!
//! v_b the eq 3.40 velocity of a boundary particle (linear in u_a, so the viscous operator
//! stays one sparse symmetric positive definite matrix per component), p_b of a boundary
//! particle Adami et al.'s (2012) extrapolation p_w = sum_f W_wf (p_f + rho0 f . r_wf) /
//! sum_f W_wf, the pressure gradient in difference form (a constant pressure exerts nothing,
//! next to walls too). eps = `STABILISATION` dx^2 / mu keeps the pressure free of the
//! checkerboard modes equal-order collocation allows. The stabilisation is made consistent
//! the way delta-SPH's density diffusion is (Antuono et al. 2010): each pair's pressure
//! difference less what a smooth pressure explains, (p_a - p_b) - (g_a + g_b) . r_ab / 2, g the
//! gradient of a quadratic fitted to each particle's fluid neighbours. The pair term vanishes
//! on every quadratic pressure, next to walls too (where Brezzi-Pitkaranta's plain difference
//! reads the one-sided neighbourhood as a flux through the wall), yet still sees a checkerboard.
//!
//! Solution: the velocity block A (scaled by m_a, symmetric) is factored once by sparse
//! Cholesky and serves both components and every load. The pressure solves the Schur
//! complement S q = C q + H R q - D A^-1 G q (C the pair differences, R the fitted gradient,
//! H the pairs' smooth part; one operator; each load on its own thread) by faer's BiCGSTAB;
//! constants span its null space (G 1 = 0, C 1 = 0, R 1 = 0), which a rank-one term pins (the
//! mean pressure is arbitrary and is set to zero afterwards). The operators that share the
//! fluid pairs' pattern (C, H, R, D) are stored together and read in one pass.
//!
//! In space the factor of A fills in fast (tens of seconds at 25,000 fluid particles, and
//! growing faster than the particles), so beyond [`crate::scene::DIRECT_LIMIT_3D`] (or with
//! `numerics.velocity_solve = "iterative"`) velocity and pressure are solved together:
//! BiCGSTAB on the coupled system [A G; D C + H R] [u; q] = [f; w], right-preconditioned by
//! the block-triangular [Ã G; 0 sigma I], Ã the velocity block of the pairs nearer than
//! `NEAR_PAIRS` dx (factored: a stencil as sparse as a lattice's nearest and next-nearest
//! neighbours, its couplings scaled so that its second moment is A's), sigma the scale of
//! the Schur complement it implies. The same equations, solved to [`COUPLED_TOLERANCE`]:
//! the result differs from the direct solve's in the digits below that tolerance.

use crate::kernels::Kernel;
use crate::physics::pair::{viscous_coefficient, NoSlip, WallImage};
use crate::solver::Status;
use crate::with_kernel;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::matrix_free::bicgstab::{bicgstab, bicgstab_scratch, BicgParams};
use faer::matrix_free::{IdentityPrecond, LinOp};
use faer::prelude::*;
use faer::sparse::linalg::solvers::Llt;
use faer::sparse::{SparseColMat, Triplet};
use faer::Side;

/// Pressure stabilisation coefficient: eps = STABILISATION dx^2 / mu.
pub const STABILISATION: f64 = 0.05;

/// Relative residual of the pressure equation at which the iteration stops.
pub const PRESSURE_TOLERANCE: f64 = 1e-9;

/// Iterations after which the pressure solve gives up.
pub const MAX_ITERATIONS: usize = 2000;

/// Relative residual of the coupled velocity-pressure system at which its iteration stops.
pub const COUPLED_TOLERANCE: f64 = 1e-10;

/// Iterations after which the coupled solve gives up.
pub const COUPLED_MAX_ITERATIONS: usize = 10_000;

/// Fluid pairs nearer than this many dx make the coupled solve's preconditioner (a lattice's
/// 6 face and 12 edge neighbours in space).
const NEAR_PAIRS: f64 = 1.5;

/// How the velocity block A is inverted.
enum VelocityBlock {
    /// Its Cholesky factor: the Schur complement's exact A^-1.
    Factored(Llt<usize, f64>),
    /// A by rows (for products), and the Cholesky factor of its near pairs' part Ã, which
    /// preconditions the coupled system; `sigma` the Schur complement's scale under Ã.
    Coupled {
        rows: Rows<1>,
        near: Llt<usize, f64>,
        sigma: f64,
    },
}

/// Why a steady solve failed.
#[derive(Debug, thiserror::Error)]
pub enum StokesError {
    #[error("the sparse Cholesky factorisation of the viscous operator failed ({0}): some fluid particle has no neighbour")]
    Factorisation(String),
    #[error("the pressure iteration did not converge in {iterations} iterations (relative residual {residual:.2e}, asked {PRESSURE_TOLERANCE:.0e})")]
    NoConvergence { iterations: usize, residual: f64 },
    #[error("the coupled velocity-pressure iteration did not converge in {iterations} iterations (relative residual {residual:.2e}, asked {COUPLED_TOLERANCE:.0e}); numerics.velocity_solve = \"direct\" factors the velocity block instead, if memory allows")]
    CoupledNoConvergence { iterations: usize, residual: f64 },
    #[error("the steady solution is not finite")]
    NotFinite,
}

/// The assembled steady problem of one set of fixed particles, in D = 2 or 3 dimensions.
pub struct StokesProblem<const D: usize = 2> {
    nf: usize,
    /// V_a = m_a / rho0 of the fluid particles.
    volume: Vec<f64>,
    cell_area: f64,
    /// The velocity block (one component; every component uses it).
    viscous: VelocityBlock,
    /// Pressure to momentum rows G, all D components (its pattern reaches through the walls'
    /// extrapolated pressures).
    grad: Rows<D>,
    /// The operators on the fluid pairs' pattern (`PAIR_*`): the stabilisation's pair
    /// differences C (positive semi-definite), what C's pairs see of a smooth pressure H (C q +
    /// H g is the consistent stabilisation), each particle's pressure gradient g = R q from its
    /// quadratic fit, and the velocity-to-continuity rows D: 1 + 3 D coefficients per entry
    /// (`Self::PAIR_*`).
    pairs: StridedRows,
    /// Momentum right sides per unit body force along each axis (m_a e_j and the walls'
    /// hydrostatic pressure): `load[j][c]` is component c.
    load: [[Vec<f64>; D]; D],
    /// Momentum and continuity right sides of the moving walls.
    wall_momentum: [Vec<f64>; D],
    wall_continuity: Vec<f64>,
    /// Weight of the rank-one term that pins the mean pressure.
    pin: f64,
    /// Entries assembled for the velocity block and the x pressure coupling (for reports).
    pub nonzeros: usize,
    pub assemble_seconds: f64,
    pub factor_seconds: f64,
}

/// One matrix row of the D pressure-coupling components, summed per column in the order the
/// contributions come (as the duplicates of a triplet list would be), then written once.
struct RowAccumulator<const D: usize> {
    sums: Vec<[f64; D]>,
    seen: Vec<bool>,
    columns: Vec<usize>,
}

impl<const D: usize> RowAccumulator<D> {
    fn new(n: usize) -> Self {
        RowAccumulator {
            sums: vec![[0.0; D]; n],
            seen: vec![false; n],
            columns: vec![],
        }
    }

    fn add(&mut self, column: usize, v: [f64; D]) {
        if !self.seen[column] {
            self.seen[column] = true;
            self.columns.push(column);
        }
        for (s, v) in self.sums[column].iter_mut().zip(v) {
            *s += v;
        }
    }

    /// Writes the row as the next row of `out` and clears it.
    fn drain(&mut self, out: &mut Rows<D>) {
        for &col in &self.columns {
            out.push(col, self.sums[col]);
            self.sums[col] = [0.0; D];
            self.seen[col] = false;
        }
        out.end_row();
        self.columns.clear();
    }
}

/// Compressed sparse rows over the fluid particles with `K` coefficients per entry: the
/// operators that share a pattern are read in one pass, each row in order, so that a product's
/// sums do not depend on the thread count.
struct Rows<const K: usize> {
    start: Vec<usize>,
    col: Vec<u32>,
    val: Vec<[f64; K]>,
}

impl<const K: usize> Rows<K> {
    fn new() -> Self {
        Rows {
            start: vec![0],
            col: vec![],
            val: vec![],
        }
    }

    fn push(&mut self, col: usize, v: [f64; K]) {
        self.col.push(col as u32);
        self.val.push(v);
    }

    fn end_row(&mut self) {
        self.start.push(self.col.len());
    }

    fn entries(&self) -> usize {
        self.col.len()
    }

    /// Row a's entries: (column, coefficients).
    fn row(&self, a: usize) -> impl Iterator<Item = (usize, &[f64; K])> {
        let r = self.start[a]..self.start[a + 1];
        self.col[r.clone()]
            .iter()
            .map(|&c| c as usize)
            .zip(&self.val[r])
    }
}

/// Compressed sparse rows with `stride` coefficients per entry (what [`Rows`] is when the
/// count depends on the dimension).
struct StridedRows {
    stride: usize,
    start: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl StridedRows {
    fn new(stride: usize) -> Self {
        StridedRows {
            stride,
            start: vec![0],
            col: vec![],
            val: vec![],
        }
    }

    fn push(&mut self, col: usize, v: &[f64]) {
        debug_assert_eq!(v.len(), self.stride);
        self.col.push(col as u32);
        self.val.extend_from_slice(v);
    }

    fn end_row(&mut self) {
        self.start.push(self.col.len());
    }

    /// Row a's entries: (column, coefficients).
    fn row(&self, a: usize) -> impl Iterator<Item = (usize, &[f64])> {
        let r = self.start[a]..self.start[a + 1];
        self.col[r.clone()]
            .iter()
            .map(|&c| c as usize)
            .zip(self.val[r.start * self.stride..r.end * self.stride].chunks_exact(self.stride))
    }
}

impl<const D: usize> StokesProblem<D> {
    // The coefficients of `pairs`: C, then H (D), R (D) and D (D).
    const PAIR_C: usize = 0;
    const PAIR_H: usize = 1;
    const PAIR_R: usize = 1 + D;
    const PAIR_D: usize = 1 + 2 * D;
    const PAIR_STRIDE: usize = 1 + 3 * D;
}

/// The steady field under one load (D components per vector).
#[derive(Debug, Clone)]
pub struct StokesField {
    /// The body force of the load, m/s^2.
    pub force: Vec<f64>,
    /// Velocity of each fluid particle by axis, m/s.
    pub velocity: Vec<Vec<f64>>,
    /// Pressure of each fluid particle (mean zero over the fluid), Pa.
    pub pressure: Vec<f64>,
    /// Darcy velocity sum V u / cell volume, m/s.
    pub darcy_velocity: Vec<f64>,
}

/// What a steady solve gives: one field per load, and how the solve went.
#[derive(Debug, Clone)]
pub struct StokesSolution {
    pub fields: Vec<StokesField>,
    pub iterations: usize,
    pub residual: f64,
    pub solve_seconds: f64,
}

/// What the steady solve reads of a flow's particles, as placed: the scene, the particles,
/// their neighbour lists, the periodic domain and the solid surfaces (eq 3.40).
#[derive(Clone, Copy)]
pub struct FixedParticles<'a, const D: usize = 2> {
    pub scene: &'a crate::scene::Resolved,
    pub particles: &'a crate::particles::Particles<D>,
    pub neighbors: &'a crate::neighbors::NeighborList<D>,
    pub domain: &'a crate::neighbors::Domain<D>,
    pub surfaces: &'a crate::geometry::Surfaces,
}

impl<const D: usize> StokesProblem<D> {
    /// The steady problem of the particles as placed.
    pub fn new(sim: FixedParticles<D>) -> Result<Self, StokesError> {
        Self::with_status(sim, &Status::default())
    }

    /// [`StokesProblem::new`], saying when it assembles and when it factors.
    pub fn with_status(sim: FixedParticles<D>, status: &Status) -> Result<Self, StokesError> {
        with_kernel!(sim.scene.kernel, K => Self::assemble::<K>(sim, status))
    }

    fn assemble<K: Kernel>(sim: FixedParticles<D>, status: &Status) -> Result<Self, StokesError> {
        let start = std::time::Instant::now();
        status.say(|| {
            format!(
                "steady solve: assembling the operator of {} fluid particles",
                sim.particles.n_fluid
            )
        });
        let s = sim.scene;
        let p = sim.particles;
        let nl = sim.neighbors;
        let nf = p.n_fluid;
        let (h, nu, rho0) = (s.h, s.nu, s.rho0);
        let support2 = (K::SUPPORT * h).powi(2);
        let da_min = 3f64.sqrt() / 4.0 * s.dx;
        let eps = STABILISATION * s.dx * s.dx / (rho0 * nu);
        let inv_rho0 = 1.0 / rho0;
        let vol: Vec<f64> = p.mass.iter().map(|m| m / rho0).collect();
        let coupled = s.numerics.velocity_solve.coupled(D, nf);
        // the coupled solve's A by rows, its near pairs, and each row's wall share of the
        // diagonal (what the fluid couplings leave of it)
        let mut rows = Rows::<1>::new();
        let mut near: Vec<Triplet<usize, usize, f64>> = vec![];
        let mut near_sum = vec![0.0; if coupled { nf } else { 0 }];
        let mut wall_share = vec![0.0; if coupled { nf } else { 0 }];
        let (mut moment_all, mut moment_near) = (0.0, 0.0);
        let near2 = (NEAR_PAIRS * s.dx).powi(2);
        let delta = |a: usize, b: usize| -> [f64; D] {
            sim.domain
                .minimum_image(std::array::from_fn(|k| p.pos[k][a] - p.pos[k][b]))
        };

        // Each boundary particle's pressure as weights over its fluid neighbours, and the
        // hydrostatic offset per unit force, sum_f c_wf r_wf.
        let n = p.len();
        let mut wall_start = vec![0usize; n - nf + 1];
        let mut wall_weights: Vec<(u32, f64)> = vec![];
        let mut wall_offset = vec![[0.0; D]; n - nf];
        for w in nf..n {
            let k = w - nf;
            let first = wall_weights.len();
            let mut sum = 0.0;
            let mut r = [0.0; D];
            for &f in nl.fluid_of(w, nf) {
                let d = delta(w, f as usize);
                let r2 = crate::vector::norm2(d);
                if r2 >= support2 {
                    continue;
                }
                let wt = K::w_in::<D>(r2.sqrt(), h);
                wall_weights.push((f, wt));
                sum += wt;
                for c in 0..D {
                    r[c] += wt * d[c];
                }
            }
            if sum > 0.0 {
                wall_weights[first..]
                    .iter_mut()
                    .for_each(|(_, wt)| *wt /= sum);
                wall_offset[k] = std::array::from_fn(|c| r[c] / sum);
            }
            wall_start[k + 1] = wall_weights.len();
        }

        let mut visc = vec![];
        let mut grad = Rows::<D>::new();
        let mut pairs = StridedRows::new(Self::PAIR_STRIDE);
        let mut fluid_pairs: Vec<FluidPair<D>> = vec![];
        let mut load: [[Vec<f64>; D]; D] =
            std::array::from_fn(|_| std::array::from_fn(|_| vec![0.0; nf]));
        let mut wall_momentum: [Vec<f64>; D] = std::array::from_fn(|_| vec![0.0; nf]);
        let mut wall_continuity = vec![0.0; nf];
        // one row of the pressure coupling, summed before it becomes triplets: each boundary
        // neighbour's extrapolated pressure reaches a's fluid neighbours again and again
        let mut grad_row = RowAccumulator::new(nf);
        for a in 0..nf {
            let pa: [f64; D] = std::array::from_fn(|k| p.pos[k][a]);
            let (mut diag, mut pdiag) = (0.0, [0.0; D]);
            let mut fluid_diag = 0.0;
            let mut ddiag = [0.0; D];
            for (j, load) in load.iter_mut().enumerate() {
                load[j][a] = p.mass[a];
            }
            let mut no_slip = NoSlip::<D>::new(sim.surfaces, da_min);
            fluid_pairs.clear();
            for &b in nl.of(a) {
                let b = b as usize;
                let d = delta(a, b);
                let r2 = crate::vector::norm2(d);
                if r2 >= support2 {
                    continue;
                }
                let r = r2.sqrt().max(1e-12 * h);
                let fab = K::dw_dr_in::<D>(r, h) / r;
                // viscous coefficient of (u_a - v_b) in -m_a (momentum rate), > 0
                let vc = -p.mass[a] * viscous_coefficient(p.mass[b], nu, inv_rho0, inv_rho0, fab);
                // pressure-difference coefficient V_a V_b F_ab r_ab
                let pc: [f64; D] = std::array::from_fn(|c| vol[a] * vol[b] * fab * d[c]);
                if b < nf {
                    diag += vc;
                    fluid_diag += vc;
                    if coupled {
                        rows.push(b, [-vc]);
                        moment_all += vc * r2;
                        if r2 < near2 {
                            near.push(Triplet::new(a, b, -vc));
                            near_sum[a] += vc;
                            moment_near += vc * r2;
                        }
                    } else {
                        visc.push(Triplet::new(a, b, -vc));
                    }
                    grad_row.add(b, pc);
                    for c in 0..D {
                        pdiag[c] -= pc[c];
                        ddiag[c] -= pc[c];
                    }
                    fluid_pairs.push(FluidPair {
                        b,
                        r: d,
                        w: K::w_in::<D>(r, h),
                        fab,
                    });
                } else {
                    // eq 3.40: v_b = u_w - ratio (u_a - u_w)
                    let WallImage { ratio, wall: uw } =
                        no_slip.image(p.surface[b], pa, crate::vector::sub(pa, d));
                    diag += vc * (1.0 + ratio);
                    let k = b - nf;
                    // p_w - p_a with p_w = sum_f c_wf p_f + rho0 F . offset
                    for &(fl, wt) in &wall_weights[wall_start[k]..wall_start[k + 1]] {
                        grad_row.add(fl as usize, std::array::from_fn(|c| pc[c] * wt));
                    }
                    for c in 0..D {
                        wall_momentum[c][a] += vc * (1.0 + ratio) * uw[c];
                        pdiag[c] -= pc[c];
                        for j in 0..D {
                            load[j][c][a] -= pc[c] * rho0 * wall_offset[k][j];
                        }
                        // continuity: the wall's own velocity (eq 3.5)
                        ddiag[c] -= pc[c];
                        wall_continuity[a] -= pc[c] * uw[c];
                    }
                }
            }
            if coupled {
                wall_share[a] = diag - fluid_diag;
                rows.push(a, [diag]);
                rows.end_row();
            } else {
                visc.push(Triplet::new(a, a, diag));
            }
            grad_row.add(a, pdiag);
            grad_row.drain(&mut grad);
            // per fluid pair: C = 2 eps V_a V_b F_ab (sum over the row on the diagonal, negated),
            // H = eps V_a V_b F_ab r_ab (the smooth part, -(C / 2)(g_a + g_b) . r_ab, on both
            // ends), R the quadratic fit's gradient weights, D = V_a V_b F_ab r_ab
            let gradient = quadratic_gradient(&fluid_pairs, h);
            let mut diagonal = [0.0; 10];
            let mut e = [0.0; 10];
            for (&FluidPair { b, r, fab, .. }, g) in fluid_pairs.iter().zip(&gradient) {
                let vv = vol[a] * vol[b] * fab;
                let c = 2.0 * eps * vv;
                e[Self::PAIR_C] = c;
                for i in 0..D {
                    e[Self::PAIR_H + i] = eps * vv * r[i];
                    e[Self::PAIR_R + i] = g[i];
                    e[Self::PAIR_D + i] = vv * r[i];
                }
                pairs.push(b, &e[..Self::PAIR_STRIDE]);
                diagonal[Self::PAIR_C] -= c;
                for i in 0..D {
                    diagonal[Self::PAIR_H + i] += e[Self::PAIR_H + i];
                    diagonal[Self::PAIR_R + i] -= g[i];
                }
            }
            diagonal[Self::PAIR_D..Self::PAIR_STRIDE].copy_from_slice(&ddiag);
            pairs.push(a, &diagonal[..Self::PAIR_STRIDE]);
            pairs.end_row();
        }
        let build = |t: &[Triplet<usize, usize, f64>]| {
            SparseColMat::<usize, f64>::try_new_from_triplets(nf, nf, t)
                .map_err(|e| StokesError::Factorisation(format!("{e:?}")))
        };
        let nonzeros = visc.len() + rows.entries() + grad.entries();
        let factor = |matrix: SparseColMat<usize, f64>| {
            matrix
                .sp_cholesky(Side::Lower)
                .map_err(|e| StokesError::Factorisation(format!("{e:?}")))
        };
        let (viscous, assemble_seconds, factor_seconds) = if coupled {
            // Ã: the near couplings scaled to A's second moment sum_ab A_ab r_ab^2 (the
            // strength A has on smooth fields), on the diagonal with the walls' share
            let scale = if moment_near > 0.0 {
                moment_all / moment_near
            } else {
                1.0
            };
            near.iter_mut().for_each(|t| t.val *= scale);
            for a in 0..nf {
                // (a particle with no near pair keeps A's own diagonal, its row's last entry:
                // Ã stays definite)
                let d = if near_sum[a] > 0.0 {
                    wall_share[a] + scale * near_sum[a]
                } else {
                    rows.row(a).last().map_or(0.0, |(_, v)| v[0])
                };
                near.push(Triplet::new(a, a, d));
            }
            let near = build(&near)?;
            let assembled = start.elapsed().as_secs_f64();
            let start = std::time::Instant::now();
            status.say(|| {
                format!(
                    "steady solve: factoring the near pairs' velocity block ({nf} unknowns, {} nonzeros)",
                    near.compute_nnz()
                )
            });
            let near = factor(near)?;
            let block = VelocityBlock::Coupled {
                rows,
                near,
                sigma: 0.0,
            };
            (block, assembled, start.elapsed().as_secs_f64())
        } else {
            let viscous = build(&visc)?;
            let assembled = start.elapsed().as_secs_f64();
            let start = std::time::Instant::now();
            status.say(|| {
                format!(
                    "steady solve: factoring the velocity block ({nf} unknowns, {} nonzeros)",
                    viscous.compute_nnz()
                )
            });
            let block = VelocityBlock::Factored(factor(viscous)?);
            (block, assembled, start.elapsed().as_secs_f64())
        };
        let mut problem = StokesProblem {
            nf,
            volume: vol[..nf].to_vec(),
            cell_area: s.cell_area(),
            viscous,
            grad,
            pairs,
            load,
            wall_momentum,
            wall_continuity,
            pin: 0.0,
            nonzeros,
            assemble_seconds,
            factor_seconds,
        };
        problem.pin = problem.operator_scale();
        let pin = problem.pin;
        if let VelocityBlock::Coupled { sigma, .. } = &mut problem.viscous {
            *sigma = pin;
        }
        Ok(problem)
    }

    /// |S x| / |x| for a fixed oscillating x: the scale the rank-one pin is given.
    fn operator_scale(&self) -> f64 {
        let x = Mat::<f64>::from_fn(self.nf, 1, |i, _| if i % 2 == 0 { 1.0 } else { -1.0 });
        let mut y = Mat::<f64>::zeros(self.nf, 1);
        self.schur(y.as_mut(), x.as_ref());
        y.norm_l2() / x.norm_l2()
    }

    pub fn fluid_particles(&self) -> usize {
        self.nf
    }

    /// Unknowns of the coupled system: D velocity components and the pressure per particle.
    fn coupled_size(&self) -> usize {
        (D + 1) * self.nf
    }

    /// Whether velocity and pressure are solved together (the iterative velocity solve).
    pub fn is_coupled(&self) -> bool {
        matches!(self.viscous, VelocityBlock::Coupled { .. })
    }

    /// A^-1 applied to every momentum component (Ã^-1, the near pairs' part, when the
    /// velocity block is solved with the pressure: the coupled solve's preconditioner).
    fn velocity_of(&self, momentum: &[Vec<f64>; D]) -> [Vec<f64>; D] {
        let mut all = Mat::<f64>::from_fn(self.nf, D, |i, c| momentum[c][i]);
        match &self.viscous {
            VelocityBlock::Factored(llt) => llt.solve_in_place(all.as_mut()),
            VelocityBlock::Coupled { near, .. } => near.solve_in_place(all.as_mut()),
        }
        std::array::from_fn(|c| all.col(c).iter().copied().collect())
    }

    /// G q: the pressure gradient in the momentum rows, every component (rows in parallel,
    /// each summed in order).
    fn gradient_of(&self, q: &[f64]) -> [Vec<f64>; D] {
        let rows = by_rows(self.nf, |a| {
            let mut sum = [0.0; D];
            for (b, v) in self.grad.row(a) {
                for c in 0..D {
                    sum[c] += v[c] * q[b];
                }
            }
            sum
        });
        std::array::from_fn(|c| rows.iter().map(|r| r[c]).collect())
    }

    /// D u: the continuity rows of a velocity field.
    fn divergence_of(&self, u: &[Vec<f64>; D]) -> Vec<f64> {
        (0..self.nf)
            .map(|a| {
                self.pairs
                    .row(a)
                    .map(|(b, v)| {
                        let mut s = v[Self::PAIR_D] * u[0][b];
                        for c in 1..D {
                            s += v[Self::PAIR_D + c] * u[c][b];
                        }
                        s
                    })
                    .sum()
            })
            .collect()
    }

    /// S q = C q + H R q - D A^-1 G q + the pin, for one pressure q.
    fn schur_column(&self, q: &[f64], out: &mut [f64]) {
        let u = self.velocity_of(&self.gradient_of(q));
        self.continuity_less(q, &u, out);
    }

    /// C q + H R q - D v + the pin: the continuity rows with the velocity v subtracted (the
    /// Schur complement's A^-1 G q; the coupled system's -u). Rows in parallel, each summed
    /// in order.
    fn continuity_less(&self, q: &[f64], u: &[Vec<f64>; D], out: &mut [f64]) {
        use rayon::prelude::*;
        let fitted = by_rows(self.nf, |a| {
            let mut g = [0.0; D];
            for (b, v) in self.pairs.row(a) {
                for c in 0..D {
                    g[c] += v[Self::PAIR_R + c] * q[b];
                }
            }
            g
        });
        let total: f64 = self.volume.iter().sum();
        let mean = self.volume.iter().zip(q).map(|(v, q)| v * q).sum::<f64>() / total;
        out.par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .for_each(|(a, o)| {
                let mut sum = 0.0;
                for (b, v) in self.pairs.row(a) {
                    // (left to right, as the plane's sum was written: C, the H terms, the D
                    // terms)
                    let mut t = v[Self::PAIR_C] * q[b];
                    for c in 0..D {
                        t += v[Self::PAIR_H + c] * fitted[b][c];
                    }
                    for c in 0..D {
                        t -= v[Self::PAIR_D + c] * u[c][b];
                    }
                    sum += t;
                }
                *o = sum + self.pin * mean;
            });
    }

    /// out = S q, column by column.
    fn schur(&self, out: MatMut<'_, f64>, q: MatRef<'_, f64>) {
        self.by_columns(out, q, |x, o| self.schur_column(x, o))
    }

    /// The steady fields under each of `forces` (body forces per unit mass, m/s^2), each load
    /// on its own thread (each solve is sequential in itself, so the numbers do not depend on
    /// the thread count).
    /// The fields of the loads `forces` (in parallel), each saying how far it has got.
    pub fn solve(
        &self,
        forces: &[[f64; D]],
        status: &Status,
    ) -> Result<StokesSolution, StokesError> {
        let start = std::time::Instant::now();
        use rayon::prelude::*;
        let loads: Vec<Result<(StokesField, usize, f64), StokesError>> = forces
            .par_iter()
            .enumerate()
            .map(|(l, &f)| {
                let what = if forces.len() > 1 {
                    format!("steady solve, load {} of {}", l + 1, forces.len())
                } else {
                    "steady solve".to_string()
                };
                self.solve_load(f, &Progress { status, what })
            })
            .collect();
        let (mut fields, mut iterations, mut residual) = (vec![], 0, 0.0f64);
        for load in loads {
            let (field, it, res) = load?;
            fields.push(field);
            iterations = iterations.max(it);
            residual = residual.max(res);
        }
        Ok(StokesSolution {
            fields,
            iterations,
            residual,
            solve_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// One load's field, the pressure iterations and their relative residual.
    fn solve_load(
        &self,
        force: [f64; D],
        progress: &Progress,
    ) -> Result<(StokesField, usize, f64), StokesError> {
        let nf = self.nf;
        let momentum: [Vec<f64>; D] = std::array::from_fn(|c| {
            (0..nf)
                .map(|i| {
                    let mut m = force[0] * self.load[0][c][i];
                    for (j, f) in force.iter().enumerate().skip(1) {
                        m += f * self.load[j][c][i];
                    }
                    m + self.wall_momentum[c][i]
                })
                .collect()
        });
        let (velocity, q, iterations, residual) = match &self.viscous {
            VelocityBlock::Factored(_) => {
                // S q = w - D A^-1 f
                let div0 = self.divergence_of(&self.velocity_of(&momentum));
                let rhs = Mat::<f64>::from_fn(nf, 1, |i, _| self.wall_continuity[i] - div0[i]);
                let (q, iterations, residual) = self.pressure(rhs.as_ref(), progress)?;
                let q: Vec<f64> = q.col(0).iter().copied().collect();
                // u = A^-1 (f - G q)
                let gq = self.gradient_of(&q);
                let rest: [Vec<f64>; D] =
                    std::array::from_fn(|c| (0..nf).map(|i| momentum[c][i] - gq[c][i]).collect());
                (self.velocity_of(&rest), q, iterations, residual)
            }
            VelocityBlock::Coupled { .. } => self.coupled(&momentum, progress)?,
        };
        let total: f64 = self.volume.iter().sum();
        let mean = self.volume.iter().zip(&q).map(|(v, q)| v * q).sum::<f64>() / total;
        let pressure: Vec<f64> = q.iter().map(|q| q - mean).collect();
        let darcy_velocity: Vec<f64> = (0..D)
            .map(|c| {
                self.volume
                    .iter()
                    .zip(&velocity[c])
                    .map(|(v, u)| v * u)
                    .sum::<f64>()
                    / self.cell_area
            })
            .collect();
        if !velocity
            .iter()
            .flatten()
            .chain(&pressure)
            .all(|v| v.is_finite())
        {
            return Err(StokesError::NotFinite);
        }
        Ok((
            StokesField {
                force: force.to_vec(),
                velocity: velocity.into_iter().collect(),
                pressure,
                darcy_velocity,
            },
            iterations,
            residual,
        ))
    }
}

/// `row(a)` for every row a < n, the rows in parallel (each row's sum stays in its order, so
/// a product does not depend on the thread count).
fn by_rows<T: Send>(n: usize, row: impl Fn(usize) -> T + Sync + Send) -> Vec<T> {
    use rayon::prelude::*;
    (0..n).into_par_iter().with_min_len(512).map(row).collect()
}

/// A fluid neighbour b of a fluid particle a: r_ab, W_ab and F_ab.
#[derive(Clone, Copy)]
struct FluidPair<const D: usize> {
    b: usize,
    r: [f64; D],
    w: f64,
    fab: f64,
}

/// The weights e_b of a particle's pressure gradient g_a = sum_b e_b (p_b - p_a) from its
/// fluid neighbours: the kernel-weighted least-squares quadratic through p_a (5 terms in the
/// plane, 9 in space), exact for quadratic pressures however one-sided the neighbourhood.
/// Where the neighbours cannot fix a quadratic (a particle alone in a one-particle slot), the
/// linear fit; where not even that, no gradient (the plain pair difference).
fn quadratic_gradient<const D: usize>(pairs: &[FluidPair<D>], h: f64) -> Vec<[f64; D]> {
    if D == 2 {
        fit_gradient::<D, 5>(pairs, h)
    } else {
        fit_gradient::<D, 9>(pairs, h)
    }
}

/// [`quadratic_gradient`] with Q = D + D (D + 1) / 2 terms: x_i, then x_i x_j / (1 + [i = j])
/// for i <= j.
fn fit_gradient<const D: usize, const Q: usize>(pairs: &[FluidPair<D>], h: f64) -> Vec<[f64; D]> {
    use nalgebra::{SMatrix, SVector};
    // offsets r_b - r_a in units of h, so that the moments are of order one
    let basis = |r: [f64; D]| {
        let x: [f64; D] = std::array::from_fn(|k| -r[k] / h);
        let mut e = SVector::<f64, Q>::zeros();
        e.as_mut_slice()[..D].copy_from_slice(&x);
        let mut k = D;
        for i in 0..D {
            for j in i..D {
                e[k] = if i == j {
                    0.5 * x[i] * x[i]
                } else {
                    x[i] * x[j]
                };
                k += 1;
            }
        }
        e
    };
    let mut moments = SMatrix::<f64, Q, Q>::zeros();
    for &FluidPair { r, w, .. } in pairs {
        let e = basis(r);
        moments += w * e * e.transpose();
    }
    // relative to the largest moment, a pivot this small means the fit is not determined
    let determined = |m: f64, min: f64| min > 1e-10 * m;
    // (the eigenvalues through a dynamic matrix: nalgebra's fixed-size ones need a typenum
    // dimension, which a const generic is not)
    let extent = |m: &[f64], n: usize| {
        let e = nalgebra::DMatrix::from_column_slice(n, n, m).symmetric_eigenvalues();
        (e.max(), e.min())
    };
    let (max, min) = extent(moments.as_slice(), Q);
    if determined(max, min) {
        if let Some(inv) = moments.try_inverse() {
            return pairs
                .iter()
                .map(|&FluidPair { r, w, .. }| {
                    let e = inv * basis(r) * w;
                    std::array::from_fn(|k| e[k] / h)
                })
                .collect();
        }
    }
    let linear = moments.fixed_view::<D, D>(0, 0).into_owned();
    let (max, min) = extent(linear.as_slice(), D);
    match linear.try_inverse() {
        Some(inv) if determined(max, min) => pairs
            .iter()
            .map(|&FluidPair { r, w, .. }| {
                let x = SVector::<f64, D>::from_fn(|k, _| -r[k] / h);
                let e = inv * x * w;
                std::array::from_fn(|k| e[k] / h)
            })
            .collect(),
        _ => vec![[0.0; D]; pairs.len()],
    }
}

impl<const D: usize> StokesProblem<D> {
    /// S q = rhs by faer's BiCGSTAB: q, iterations, relative residual.
    fn pressure(
        &self,
        rhs: MatRef<'_, f64>,
        progress: &Progress,
    ) -> Result<(Mat<f64>, usize, f64), StokesError> {
        let precond = IdentityPrecond { dim: self.nf };
        solve_bicgstab(
            SchurOperator(self),
            precond,
            rhs,
            PRESSURE_TOLERANCE,
            MAX_ITERATIONS,
            progress,
        )
        .map_err(|residual| StokesError::NoConvergence {
            iterations: MAX_ITERATIONS,
            residual,
        })
    }
}

/// Where one load's iterations report: the listener and the load's name.
struct Progress<'a> {
    status: &'a Status,
    what: String,
}

/// Iterations between two progress lines (each costs one product more: a few percent).
const PROGRESS_EVERY: usize = 8;

/// op x = rhs by faer's BiCGSTAB from x = 0, right-preconditioned by `right`, to a relative
/// residual `tolerance`: x, iterations, relative residual; Err the residual reached when
/// `max_iters` did not get there. With a listener, every [`PROGRESS_EVERY`] iterations the
/// true residual of the current x (faer's callback sees x only) and the time left.
fn solve_bicgstab(
    op: impl LinOp<f64>,
    right: impl faer::matrix_free::Precond<f64>,
    rhs: MatRef<'_, f64>,
    tolerance: f64,
    max_iters: usize,
    progress: &Progress,
) -> Result<(Mat<f64>, usize, f64), f64> {
    let start = std::time::Instant::now();
    let mut iteration = 0usize;
    let rhs_norm = rhs.norm_l2().max(f64::MIN_POSITIVE);
    let mut product = Mat::<f64>::zeros(op.nrows(), rhs.ncols());
    let mut product_buf = MemBuffer::new(op.apply_scratch(rhs.ncols(), Par::Seq));
    let report = |x: MatRef<'_, f64>| {
        iteration += 1;
        if !progress.status.is_on() || !iteration.is_multiple_of(PROGRESS_EVERY) {
            return;
        }
        op.apply(
            product.as_mut(),
            x,
            Par::Seq,
            MemStack::new(&mut product_buf),
        );
        let residual = (&product - rhs).norm_l2() / rhs_norm;
        progress.status.say(|| {
            crate::solver::progress_line(
                &progress.what,
                &format!("iteration {iteration}"),
                residual,
                tolerance,
                start.elapsed().as_secs_f64(),
            )
        });
    };
    let left = IdentityPrecond { dim: op.nrows() };
    let mut x = Mat::<f64>::zeros(op.nrows(), rhs.ncols());
    // (MaybeNonZero with x = 0: faer 0.24's Zero branch leaves its first residual unset)
    let params = BicgParams {
        initial_guess: faer::matrix_free::InitialGuessStatus::MaybeNonZero,
        abs_tolerance: 0.0,
        rel_tolerance: tolerance,
        max_iters,
        ..Default::default()
    };
    let mut buf = MemBuffer::new(bicgstab_scratch(left, &right, &op, rhs.ncols(), Par::Seq));
    match bicgstab(
        x.as_mut(),
        left,
        &right,
        &op,
        rhs,
        params,
        report,
        Par::Seq,
        MemStack::new(&mut buf),
    ) {
        Ok(i) => Ok((x, i.iter_count, i.rel_residual)),
        Err(faer::matrix_free::bicgstab::BicgError::NoConvergence { rel_residual, .. }) => {
            Err(rel_residual)
        }
    }
}

impl<const D: usize> StokesProblem<D> {
    /// [A G; D C + H R] [u; q] = [momentum; w] by faer's BiCGSTAB, right-preconditioned by
    /// [Ã G; 0 sigma I]: u, q, iterations, relative residual.
    #[allow(clippy::type_complexity)]
    fn coupled(
        &self,
        momentum: &[Vec<f64>; D],
        progress: &Progress,
    ) -> Result<([Vec<f64>; D], Vec<f64>, usize, f64), StokesError> {
        let nf = self.nf;
        let rhs = Mat::<f64>::from_fn((D + 1) * nf, 1, |i, _| {
            if i < D * nf {
                momentum[i / nf][i % nf]
            } else {
                self.wall_continuity[i - D * nf]
            }
        });
        let (x, iterations, residual) = solve_bicgstab(
            CoupledOperator(self),
            CoupledPreconditioner(self),
            rhs.as_ref(),
            COUPLED_TOLERANCE,
            COUPLED_MAX_ITERATIONS,
            progress,
        )
        .map_err(|residual| StokesError::CoupledNoConvergence {
            iterations: COUPLED_MAX_ITERATIONS,
            residual,
        })?;
        let col = x.col(0);
        let velocity = std::array::from_fn(|c| (0..nf).map(|i| col[c * nf + i]).collect());
        let q = (0..nf).map(|i| col[D * nf + i]).collect();
        Ok((velocity, q, iterations, residual))
    }

    /// [out_u; out_q] = [A u + G q; D u + (C + H R) q + the pin] for one column [u; q].
    fn coupled_apply(&self, x: &[f64], out: &mut [f64]) {
        let VelocityBlock::Coupled { rows, .. } = &self.viscous else {
            unreachable!("the coupled product needs the velocity block by rows")
        };
        let nf = self.nf;
        let u: [&[f64]; D] = std::array::from_fn(|c| &x[c * nf..(c + 1) * nf]);
        let q = &x[D * nf..];
        let gq = self.gradient_of(q);
        // A u, every component from one pass over A's rows
        let au = by_rows(nf, |a| {
            let mut s = [0.0; D];
            for (b, v) in rows.row(a) {
                for c in 0..D {
                    s[c] += v[0] * u[c][b];
                }
            }
            s
        });
        let (out_u, out_q) = out.split_at_mut(D * nf);
        for (c, o) in out_u.chunks_mut(nf).enumerate() {
            for (a, o) in o.iter_mut().enumerate() {
                *o = au[a][c] + gq[c][a];
            }
        }
        let minus_u: [Vec<f64>; D] = std::array::from_fn(|c| u[c].iter().map(|v| -v).collect());
        self.continuity_less(q, &minus_u, out_q);
    }

    /// [u; q] = [Ã G; 0 sigma I]^-1 [r_u; r_q]: q = r_q / sigma, u = Ã^-1 (r_u - G q).
    fn coupled_precondition(&self, r: &[f64], out: &mut [f64]) {
        let VelocityBlock::Coupled { sigma, .. } = &self.viscous else {
            unreachable!("the coupled preconditioner needs the near pairs' factor")
        };
        let nf = self.nf;
        let q: Vec<f64> = r[D * nf..].iter().map(|v| v / sigma).collect();
        let gq = self.gradient_of(&q);
        let rest: [Vec<f64>; D] =
            std::array::from_fn(|c| (0..nf).map(|i| r[c * nf + i] - gq[c][i]).collect());
        let u = self.velocity_of(&rest);
        for c in 0..D {
            out[c * nf..(c + 1) * nf].copy_from_slice(&u[c]);
        }
        out[D * nf..].copy_from_slice(&q);
    }

    /// `f` on each column of `rhs` into `out` (faer's operators take several at once).
    fn by_columns(
        &self,
        mut out: MatMut<'_, f64>,
        rhs: MatRef<'_, f64>,
        f: impl Fn(&[f64], &mut [f64]),
    ) {
        let n = rhs.nrows();
        let mut result = vec![0.0; n];
        for j in 0..rhs.ncols() {
            let column: Vec<f64> = rhs.col(j).iter().copied().collect();
            f(&column, &mut result);
            for (i, r) in result.iter().enumerate() {
                out[(i, j)] = *r;
            }
        }
    }
}

/// An operator of the steady problem as faer's iterative solvers see it: `$method` applied
/// column by column to vectors of `$size` unknowns.
macro_rules! stokes_lin_op {
    ($name:ident, $method:ident, $size:ident, $what:literal) => {
        #[derive(Clone, Copy)]
        struct $name<'a, const D: usize>(&'a StokesProblem<D>);

        impl<const D: usize> std::fmt::Debug for $name<'_, D> {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{}({} unknowns)", $what, self.0.$size())
            }
        }

        impl<const D: usize> LinOp<f64> for $name<'_, D> {
            fn apply_scratch(&self, _rhs_ncols: usize, _par: Par) -> StackReq {
                StackReq::EMPTY
            }
            fn nrows(&self) -> usize {
                self.0.$size()
            }
            fn ncols(&self) -> usize {
                self.0.$size()
            }
            fn apply(
                &self,
                out: MatMut<'_, f64>,
                rhs: MatRef<'_, f64>,
                _par: Par,
                _stack: &mut MemStack,
            ) {
                self.0.by_columns(out, rhs, |x, o| self.0.$method(x, o))
            }
            fn conj_apply(
                &self,
                out: MatMut<'_, f64>,
                rhs: MatRef<'_, f64>,
                _par: Par,
                _stack: &mut MemStack,
            ) {
                self.apply(out, rhs, _par, _stack)
            }
        }
    };
}
// the pressure Schur complement (the direct path), the coupled system and its preconditioner
stokes_lin_op!(
    SchurOperator,
    schur_column,
    fluid_particles,
    "SchurOperator"
);
stokes_lin_op!(
    CoupledOperator,
    coupled_apply,
    coupled_size,
    "CoupledOperator"
);
stokes_lin_op!(
    CoupledPreconditioner,
    coupled_precondition,
    coupled_size,
    "CoupledPreconditioner"
);

impl<const D: usize> faer::matrix_free::Precond<f64> for CoupledPreconditioner<'_, D> {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::flow::Simulation;

    /// On a small square-array cell: the pressure Schur complement has the constants as its
    /// null space (a constant pressure exerts nothing and the stabilisation ignores it, so S 1
    /// is the pin alone), every other mode has a positive real part (the pressure is
    /// determined), and BiCGSTAB's pressure satisfies the dense system.
    #[test]
    fn schur_complement_is_pinned_and_well_posed() {
        let o: Vec<String> = vec![
            "resolution.length=\"cell\"".into(),
            "resolution.across=26".into(),
        ];
        let sim = Simulation::new(crate::load_scene("square-lattice", &o).unwrap());
        let pr = StokesProblem::new(sim.fixed_particles()).unwrap();
        let n = pr.nf;
        let id = Mat::<f64>::identity(n, n);
        let mut s = Mat::<f64>::zeros(n, n);
        pr.schur(s.as_mut(), id.as_ref());
        let ones = Mat::<f64>::from_fn(n, 1, |_, _| 1.0);
        let s1 = &s * &ones;
        let off = (0..n)
            .map(|i| (s1[(i, 0)] - pr.pin).abs())
            .fold(0.0, f64::max);
        assert!(
            off < 1e-9 * pr.pin,
            "S 1 departs from the pin by {off:e} (pin {:e})",
            pr.pin
        );
        let ev = s.eigenvalues().unwrap();
        let min_re = ev.iter().map(|c| c.re).fold(f64::INFINITY, f64::min);
        assert!(min_re > 0.0, "an eigenvalue of S has real part {min_re:e}");
        let f = sim.scene.force_magnitude();
        let sol = pr.solve(&[[f, 0.0]], &Status::default()).unwrap();
        assert!(sol.residual < PRESSURE_TOLERANCE, "{}", sol.residual);
        assert!(sol.fields[0].darcy_velocity[0] > 0.0);
    }
}
