use super::pair::{pressure_coefficient, viscous_coefficient, NoSlip};
use super::shifting::{AntiClumping, ShiftSums};
use super::Eos;
use crate::geometry::Surfaces;
use crate::kernels::Kernel;
use crate::neighbors::{Domain, NeighborList};
use crate::vector::{dot, norm2, sub};
use rayon::prelude::*;

/// What the pair loop reads, in D = 2 or 3 dimensions.
pub struct RateInputs<'a, const D: usize = 2> {
    /// Positions by axis.
    pub pos: [&'a [f64]; D],
    /// Velocities by axis.
    pub vel: [&'a [f64]; D],
    pub rho: &'a [f64],
    pub mass: &'a [f64],
    pub surface: &'a [u32],
    pub n_fluid: usize,
    pub neighbors: &'a NeighborList<D>,
    pub domain: Domain<D>,
    pub surfaces: &'a Surfaces,
    pub h: f64,
    pub nu: f64,
    pub eos: Eos,
    pub force: [f64; D],
    /// Lower bound on d_a (eq 3.41): sqrt(3)/4 dx.
    pub da_min: f64,
    /// Particle spacing (the anti-clumping term of particle shifting).
    pub dx: f64,
    /// Whether any wall moves (else boundary-boundary pairs are skipped outright).
    pub walls_move: bool,
}

impl<const D: usize> RateInputs<'_, D> {
    #[inline(always)]
    fn position(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|k| self.pos[k][i])
    }
    #[inline(always)]
    fn velocity(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|k| self.vel[k][i])
    }
}

/// What the pair loop writes: accelerations of fluid particles (zero for boundary
/// particles), density rates of all, and when asked the force the fluid exerts on each
/// boundary particle (for the drag, eq 3.67).
#[derive(Debug, Clone)]
pub struct Rates<const D: usize = 2> {
    /// Accelerations.
    pub acc: Vec<[f64; D]>,
    pub drho: Vec<f64>,
    /// The fluid's force on each boundary particle.
    pub fb: Vec<[f64; D]>,
    /// With particle shifting, the sums it needs for each fluid particle (see
    /// [`super::shifting::ShiftSums`]), at the same midpoint as the rates.
    pub shift: Vec<ShiftSums<D>>,
    /// What the pair loop reads of each neighbour, packed together (one cache line in 2D).
    pack: Vec<Packed<D>>,
}

impl<const D: usize> Default for Rates<D> {
    fn default() -> Self {
        Rates {
            acc: Vec::new(),
            drho: Vec::new(),
            fb: Vec::new(),
            shift: Vec::new(),
            pack: Vec::new(),
        }
    }
}

/// One neighbour's state as the pair loop reads it.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Packed<const D: usize> {
    pos: [f64; D],
    vel: [f64; D],
    mass: f64,
    inv_rho: f64,
    p: f64,
    rho: f64,
}

impl<const D: usize> Default for Packed<D> {
    fn default() -> Self {
        Packed {
            pos: [0.0; D],
            vel: [0.0; D],
            mass: 0.0,
            inv_rho: 0.0,
            p: 0.0,
            rho: 0.0,
        }
    }
}

impl<const D: usize> Rates<D> {
    pub fn resize(&mut self, n: usize) {
        self.acc.resize(n, [0.0; D]);
        self.drho.resize(n, 0.0);
        self.fb.resize(n, [0.0; D]);
    }
    pub fn permute(&mut self, perm: &[u32]) {
        fn by<T: Copy>(v: &[T], perm: &[u32]) -> Vec<T> {
            perm.iter().map(|&i| v[i as usize]).collect()
        }
        self.acc = by(&self.acc, perm);
        self.drho = by(&self.drho, perm);
        self.fb = by(&self.fb, perm);
    }
}

/// Evaluates eqs 3.23 and 3.35 for every particle, and with `shifting` the sums particle
/// shifting needs (same pairs, same midpoint). Each particle sums its own interactions in
/// neighbour-list order, so the result does not depend on the thread count.
pub fn compute_rates<K: Kernel, const D: usize>(
    inp: &RateInputs<D>,
    out: &mut Rates<D>,
    want_drag: bool,
    shifting: bool,
) {
    if shifting {
        compute_rates_with::<K, D, true>(inp, out, want_drag)
    } else {
        compute_rates_with::<K, D, false>(inp, out, want_drag)
    }
}

/// sigma_D / h^D and sigma_D / h^(D+1), as products of 1/h taken in the order the plane code
/// always took them.
#[inline(always)]
fn kernel_norms<K: Kernel, const D: usize>(h: f64) -> (f64, f64) {
    let inv_h = 1.0 / h;
    let mut w_norm = if D == 2 { K::SIGMA } else { K::SIGMA_3D };
    for _ in 0..D {
        w_norm *= inv_h;
    }
    (w_norm, w_norm * inv_h)
}

// One function of ~150 lines on purpose: a single pass over the neighbour lists computes the
// continuity and momentum sums, the wall velocities of eqs 3.40-3.41 and the shifting sums;
// split into passes it walks the pairs again (a separate shifting pass cost +180% per step).
fn compute_rates_with<K: Kernel, const D: usize, const SHIFT: bool>(
    inp: &RateInputs<D>,
    out: &mut Rates<D>,
    want_drag: bool,
) {
    let n = inp.rho.len();
    out.resize(n);
    let eos = inp.eos;
    out.pack.resize(n, Packed::default());
    out.pack
        .par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(i, q)| {
            *q = Packed {
                pos: inp.position(i),
                vel: inp.velocity(i),
                mass: inp.mass[i],
                inv_rho: 1.0 / inp.rho[i],
                p: eos.pressure(inp.rho[i]),
                rho: inp.rho[i],
            };
        });
    // (sized also without shifting, so that one zipped loop serves both; left untouched then)
    out.shift.resize(inp.n_fluid, ShiftSums::default());
    let clump = AntiClumping::new::<K, D>(inp.h, inp.dx);
    let pack = &out.pack;
    let h = inp.h;
    let inv_h = 1.0 / h;
    // W = sigma / h^D f(q); dW/dr / r = sigma / h^(D+1) f'(r / h) / r
    let (w_norm, c3) = kernel_norms::<K, D>(h);
    let support2 = (K::SUPPORT * h).powi(2);
    let nf = inp.n_fluid;

    // Fluid particles: density rate and acceleration, one row of every axis per particle.
    let (drho_f, drho_b) = out.drho.split_at_mut(nf);
    let (acc_f, acc_b) = out.acc.split_at_mut(nf);
    acc_f
        .par_iter_mut()
        .zip(drho_f.par_iter_mut())
        .zip(out.shift.par_iter_mut())
        .enumerate()
        .with_min_len(128)
        .for_each(|(a, ((acc_out, dro), sho))| {
            let mut sh = ShiftSums::default();
            let qa = &pack[a];
            let (xa, ua, ra, inv_ra, pa) = (qa.pos, qa.vel, qa.rho, qa.inv_rho, qa.p);
            let mut acc = [0.0; D];
            let mut dr = 0.0;
            let mut no_slip = NoSlip::new(inp.surfaces, inp.da_min);
            for &b in inp.neighbors.of(a) {
                let b = b as usize;
                let q = &pack[b];
                let d = inp.domain.minimum_image(sub(xa, q.pos));
                let r2 = norm2(d);
                if r2 >= support2 {
                    continue;
                }
                let r = r2.sqrt().max(1e-12 * h);
                // f(q) serves only shifting's anti-clumping weight (dropped without shifting)
                let (fq, dfq) = K::f_df(r * inv_h);
                let fab = c3 * dfq / r;
                let (ub, mb, inv_rb, pb) = (q.vel, q.mass, q.inv_rho, q.p);
                dr += mb * dot(sub(ua, ub), d) * fab;
                let pc = pressure_coefficient(mb, pa, pb, inv_ra, inv_rb, fab);
                let vb = if b < nf {
                    ub
                } else {
                    no_slip.image(inp.surface[b], xa, sub(xa, d)).velocity(ua)
                };
                let vc = viscous_coefficient(mb, inp.nu, inv_ra, inv_rb, fab);
                for k in 0..D {
                    acc[k] += pc * d[k] + vc * (ua[k] - vb[k]);
                }
                if SHIFT {
                    sh.add(
                        &clump,
                        w_norm * fq,
                        mb * inv_rb * fab,
                        d,
                        sub(vb, ua),
                        q.rho - ra,
                    );
                }
            }
            for k in 0..D {
                acc_out[k] = acc[k] + inp.force[k];
            }
            *dro = dr;
            if SHIFT {
                *sho = sh;
            }
        });
    // boundary particles do not move with the fluid
    acc_b.fill([0.0; D]);

    // Boundary particles: density rate from their actual velocity; optionally the force
    // the fluid exerts on them (the reaction of the pair terms in the fluid's momentum).
    drho_b
        .par_iter_mut()
        .zip(out.fb[nf..].par_iter_mut())
        .enumerate()
        .with_min_len(128)
        .for_each(|(k, (dro, fo))| {
            let bi = nf + k;
            let qb = &pack[bi];
            let (xb, ub, pb) = (qb.pos, qb.vel, qb.p);
            let s = inp.surface[bi] as usize;
            let mut dr = 0.0;
            let mut f = [0.0; D];
            let all = inp.neighbors.of(bi);
            let n_fl = inp.neighbors.fluid_of(bi, nf).len();
            let upto = if inp.walls_move { all.len() } else { n_fl };
            for (k, &a) in all[..upto].iter().enumerate() {
                let a = a as usize;
                let qa = &pack[a];
                // Boundary neighbours moving with this particle contribute nothing; past the
                // fluid prefix only pairs of particles on differently moving walls count.
                if k >= n_fl && qa.vel == ub {
                    continue;
                }
                let d = inp.domain.minimum_image(sub(xb, qa.pos));
                let r2 = norm2(d);
                if r2 >= support2 {
                    continue;
                }
                let r = r2.sqrt().max(1e-12 * h);
                let fab = K::dw_dr_in::<D>(r, h) / r;
                let (ma, ua) = (qa.mass, qa.vel);
                dr += ma * dot(sub(ub, ua), d) * fab;
                if want_drag && a < nf {
                    let vb = NoSlip::new(inp.surfaces, inp.da_min)
                        .image(s as u32, sub(xb, d), xb)
                        .velocity(ua);
                    // Acceleration of a due to b, with r_ab = -d.
                    let pc = pressure_coefficient(qb.mass, qa.p, pb, qa.inv_rho, qb.inv_rho, fab);
                    let vc = viscous_coefficient(qb.mass, inp.nu, qa.inv_rho, qb.inv_rho, fab);
                    for k in 0..D {
                        f[k] -= ma * (pc * (-d[k]) + vc * (ua[k] - vb[k]));
                    }
                }
            }
            *dro = dr;
            *fo = f;
        });
}

/// Density by summation (eq 3.7) for every particle, self-contribution included.
pub fn density_summation<K: Kernel, const D: usize>(
    pos: [&[f64]; D],
    mass: &[f64],
    neighbors: &NeighborList<D>,
    domain: Domain<D>,
    h: f64,
    rho: &mut [f64],
) {
    let w0 = K::w_in::<D>(0.0, h);
    let at = |i: usize| -> [f64; D] { std::array::from_fn(|k| pos[k][i]) };
    rho.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(a, ro)| {
            let mut s = mass[a] * w0;
            let xa = at(a);
            for &b in neighbors.of(a) {
                let b = b as usize;
                let r = norm2(domain.minimum_image(sub(xa, at(b)))).sqrt();
                s += mass[b] * K::w_in::<D>(r, h);
            }
            *ro = s;
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels::QuinticSpline;
    use crate::particles::{Particles, FLUID};
    use crate::scene::EosKind;

    /// Fluid-fluid pair terms are antisymmetric: the total momentum rate vanishes to round-off
    /// for disordered particles with unequal masses, densities and velocities.
    #[test]
    fn fluid_fluid_interactions_conserve_momentum() {
        let mut p = Particles::default();
        let mut s = 987654321u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 1_000_000) as f64 / 1e6
        };
        let n = 30;
        let dx = 1.0 / n as f64;
        for j in 0..n {
            for i in 0..n {
                let x = (i as f64 + 0.3 * rnd()) * dx;
                let y = (j as f64 + 0.3 * rnd()) * dx;
                p.push(
                    [x, y],
                    dx * dx * (1.0 + 0.2 * rnd()),
                    1.0 + 0.05 * rnd(),
                    FLUID,
                );
            }
        }
        p.n_fluid = p.len();
        for i in 0..p.len() {
            p.vel[0][i] = rnd() - 0.5;
            p.vel[1][i] = rnd() - 0.5;
        }
        let domain = Domain::plane(1.0, 1.0, true);
        let h = 2.0 * dx;
        let mut nl = NeighborList::default();
        nl.rebuild(&mut p, &domain, 3.0 * h * 1.1);
        let surfaces = Surfaces {
            list: vec![],
            lx: 1.0,
            ly: 1.0,
            lz: 0.0,
            periodic_y: true,
            field: None,
            volume: None,
        };
        let inp = RateInputs {
            pos: [&p.pos[0], &p.pos[1]],
            vel: [&p.vel[0], &p.vel[1]],
            rho: &p.rho,
            mass: &p.mass,
            surface: &p.surface,
            n_fluid: p.n_fluid,
            neighbors: &nl,
            domain,
            surfaces: &surfaces,
            h,
            nu: 0.01,
            eos: Eos {
                kind: EosKind::Linear,
                c2: 1.0,
                rho0: 1.0,
                gamma: 7.0,
                p_zero_density: 0.0,
            },
            force: [0.0, 0.0],
            da_min: 0.1 * dx,
            dx,
            walls_move: false,
        };
        let mut r = Rates::default();
        compute_rates::<QuinticSpline, 2>(&inp, &mut r, false, true);
        let (mut sx, mut sy, mut scale) = (0.0, 0.0, 0.0);
        for i in 0..p.len() {
            sx += p.mass[i] * r.acc[i][0];
            sy += p.mass[i] * r.acc[i][1];
            scale += p.mass[i] * r.acc[i][0].hypot(r.acc[i][1]);
        }
        assert!(scale > 0.0);
        assert!(
            sx.abs() < 1e-12 * scale && sy.abs() < 1e-12 * scale,
            "momentum rate ({sx}, {sy}) vs {scale}"
        );
    }

    fn empty_surfaces() -> Surfaces {
        Surfaces {
            list: vec![],
            lx: 1.0,
            ly: 1.0,
            lz: 1.0,
            periodic_y: true,
            field: None,
            volume: None,
        }
    }

    fn linear_eos() -> Eos {
        Eos {
            kind: EosKind::Linear,
            c2: 1.0,
            rho0: 1.0,
            gamma: 7.0,
            p_zero_density: 0.0,
        }
    }

    fn cube_inputs<'a>(
        p: &'a Particles<3>,
        nl: &'a NeighborList<3>,
        surfaces: &'a Surfaces,
        h: f64,
        nu: f64,
        dx: f64,
    ) -> RateInputs<'a, 3> {
        RateInputs {
            pos: [&p.pos[0], &p.pos[1], &p.pos[2]],
            vel: [&p.vel[0], &p.vel[1], &p.vel[2]],
            rho: &p.rho,
            mass: &p.mass,
            surface: &p.surface,
            n_fluid: p.n_fluid,
            neighbors: nl,
            domain: Domain {
                length: [1.0; 3],
                periodic: [true; 3],
            },
            surfaces,
            h,
            nu,
            eos: linear_eos(),
            force: [0.0; 3],
            da_min: 0.1 * dx,
            dx,
            walls_move: false,
        }
    }

    /// The same antisymmetry in three dimensions: no net momentum rate on any axis.
    #[test]
    fn fluid_fluid_interactions_conserve_momentum_in_three_dimensions() {
        let mut p = Particles::<3>::default();
        let mut s = 123456789u64;
        let mut rnd = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % 1_000_000) as f64 / 1e6
        };
        let n = 10;
        let dx = 1.0 / n as f64;
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let at = [i, j, k].map(|c| (c as f64 + 0.3 * rnd()) * dx);
                    let (m, rho) = (dx.powi(3) * (1.0 + 0.2 * rnd()), 1.0 + 0.05 * rnd());
                    p.push(at, m, rho, FLUID);
                }
            }
        }
        p.n_fluid = p.len();
        for i in 0..p.len() {
            for a in 0..3 {
                p.vel[a][i] = rnd() - 0.5;
            }
        }
        let h = 1.3 * dx;
        let domain = Domain {
            length: [1.0; 3],
            periodic: [true; 3],
        };
        let mut nl = NeighborList::<3>::default();
        nl.rebuild(&mut p, &domain, 3.0 * h * 1.1);
        let surfaces = empty_surfaces();
        let inp = cube_inputs(&p, &nl, &surfaces, h, 0.01, dx);
        let mut r = Rates::<3>::default();
        compute_rates::<QuinticSpline, 3>(&inp, &mut r, false, true);
        let (mut total, mut scale) = ([0.0; 3], 0.0);
        for i in 0..p.len() {
            for a in 0..3 {
                total[a] += p.mass[i] * r.acc[i][a];
            }
            scale += p.mass[i] * crate::vector::norm(r.acc[i]);
        }
        assert!(scale > 0.0);
        assert!(
            total.iter().all(|t| t.abs() < 1e-12 * scale),
            "momentum rate {total:?} vs {scale}"
        );
    }

    /// The largest error of eq 3.36's viscous rate on u_x = sin(2 pi y) over a periodic cubic
    /// lattice of n per wavelength at rest density (no pressure), against -nu (2 pi)^2
    /// sin(2 pi y), over the peak; and the largest rate across the flow (y, z), over the peak.
    fn viscous_rate_error(n: usize, h_over_dx: f64) -> (f64, f64) {
        let dx = 1.0 / n as f64;
        let mut p = Particles::<3>::default();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let at = [i, j, k].map(|c| (c as f64 + 0.5) * dx);
                    p.push(at, dx.powi(3), 1.0, FLUID);
                }
            }
        }
        p.n_fluid = p.len();
        let k = 2.0 * std::f64::consts::PI;
        for i in 0..p.len() {
            p.vel[0][i] = (k * p.pos[1][i]).sin();
        }
        let (h, nu) = (h_over_dx * dx, 0.01);
        let domain = Domain {
            length: [1.0; 3],
            periodic: [true; 3],
        };
        let mut nl = NeighborList::<3>::default();
        nl.rebuild(&mut p, &domain, 3.0 * h * 1.05);
        let surfaces = empty_surfaces();
        let inp = cube_inputs(&p, &nl, &surfaces, h, nu, dx);
        let mut r = Rates::<3>::default();
        compute_rates::<QuinticSpline, 3>(&inp, &mut r, false, false);
        let (mut err, mut cross) = (0.0f64, 0.0f64);
        let peak = nu * k * k;
        for i in 0..p.len() {
            let exact = -nu * k * k * (k * p.pos[1][i]).sin();
            err = err.max((r.acc[i][0] - exact).abs());
            cross = cross.max(r.acc[i][1].abs().max(r.acc[i][2].abs()));
        }
        (err / peak, cross / peak)
    }

    /// The viscous term of eq 3.36 is nu times the Laplacian in three dimensions as in two:
    /// its error on a shear wave falls at second order with the resolution at a fixed h / dx
    /// (the kernel's smoothing, (k h)^2; measured 5.1% at 12 and 1.3% at 24 per wavelength,
    /// order 1.9, quintic at h = 1.3 dx), and nothing acts across the flow.
    #[test]
    fn the_viscous_term_is_the_laplacian_in_three_dimensions() {
        let (e12, c12) = viscous_rate_error(12, 1.3);
        let (e24, c24) = viscous_rate_error(24, 1.3);
        eprintln!("viscous rate error: {e12:.3e} at 12, {e24:.3e} at 24 per wavelength");
        assert!(
            e24 < 0.02,
            "Laplacian off by {e24:e} of its peak at 24 per wavelength"
        );
        let order = (e12 / e24).log2();
        assert!(order > 1.7, "observed order {order}");
        assert!(c12.max(c24) < 1e-12, "cross-axis rate {:e}", c12.max(c24));
    }
}
