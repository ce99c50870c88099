use super::pair::{pressure_coefficient, viscous_coefficient, NoSlip};
use super::Eos;
use crate::geometry::Surfaces;
use crate::kernels::Kernel;
use crate::neighbors::{Domain, NeighborList};
use rayon::prelude::*;

/// What the pair loop reads.
pub struct RateInputs<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub rho: &'a [f64],
    pub mass: &'a [f64],
    pub surface: &'a [u32],
    pub n_fluid: usize,
    pub neighbors: &'a NeighborList,
    pub domain: Domain,
    pub surfaces: &'a Surfaces,
    pub h: f64,
    pub nu: f64,
    pub eos: Eos,
    pub force: [f64; 2],
    /// Lower bound on d_a (eq 3.41): sqrt(3)/4 dx.
    pub da_min: f64,
    /// Particle spacing (the anti-clumping term of particle shifting).
    pub dx: f64,
    /// Whether any wall moves (else boundary-boundary pairs are skipped outright).
    pub walls_move: bool,
}

/// What the pair loop writes: accelerations of fluid particles (zero for boundary
/// particles), density rates of all, and when asked the force the fluid exerts on each
/// boundary particle (for the drag, eq 3.67).
#[derive(Debug, Clone, Default)]
pub struct Rates {
    pub ax: Vec<f64>,
    pub ay: Vec<f64>,
    pub drho: Vec<f64>,
    pub fbx: Vec<f64>,
    pub fby: Vec<f64>,
    /// With particle shifting, the sums it needs for each fluid particle (see
    /// [`super::shifting::ShiftSums`]), at the same midpoint as the rates.
    pub shift: Vec<super::shifting::ShiftSums>,
    /// What the pair loop reads of each neighbour, packed into one cache line:
    /// x, y, vx, vy, mass, 1/rho, p, rho.
    pack: Vec<[f64; 8]>,
}

impl Rates {
    pub fn resize(&mut self, n: usize) {
        for v in [
            &mut self.ax,
            &mut self.ay,
            &mut self.drho,
            &mut self.fbx,
            &mut self.fby,
        ] {
            v.resize(n, 0.0);
        }
    }
    pub fn permute(&mut self, perm: &[u32]) {
        for v in [
            &mut self.ax,
            &mut self.ay,
            &mut self.drho,
            &mut self.fbx,
            &mut self.fby,
        ] {
            let out: Vec<f64> = perm.iter().map(|&i| v[i as usize]).collect();
            *v = out;
        }
    }
}

/// Evaluates eqs 3.23 and 3.35 for every particle, and with `shifting` the sums particle
/// shifting needs (same pairs, same midpoint). Each particle sums its own interactions in
/// neighbour-list order, so the result does not depend on the thread count.
pub fn compute_rates<K: Kernel>(
    inp: &RateInputs,
    out: &mut Rates,
    want_drag: bool,
    shifting: bool,
) {
    if shifting {
        compute_rates_with::<K, true>(inp, out, want_drag)
    } else {
        compute_rates_with::<K, false>(inp, out, want_drag)
    }
}

// One function of ~145 lines on purpose: a single pass over the neighbour lists computes the
// continuity and momentum sums, the wall velocities of eqs 3.40-3.41 and the shifting sums;
// split into passes it walks the pairs again (a separate shifting pass cost +180% per step).
fn compute_rates_with<K: Kernel, const SHIFT: bool>(
    inp: &RateInputs,
    out: &mut Rates,
    want_drag: bool,
) {
    use super::shifting::ShiftSums;
    let n = inp.x.len();
    out.resize(n);
    let eos = inp.eos;
    out.pack.resize(n, [0.0; 8]);
    out.pack
        .par_iter_mut()
        .enumerate()
        .with_min_len(1024)
        .for_each(|(i, q)| {
            *q = [
                inp.x[i],
                inp.y[i],
                inp.vx[i],
                inp.vy[i],
                inp.mass[i],
                1.0 / inp.rho[i],
                eos.pressure(inp.rho[i]),
                inp.rho[i],
            ];
        });
    // (sized also without shifting, so that one zipped loop serves both; left untouched then)
    out.shift.resize(inp.n_fluid, ShiftSums::default());
    let clump = super::shifting::AntiClumping::new::<K>(inp.h, inp.dx);
    let pack = &out.pack;
    let inv_h = 1.0 / inp.h;
    // dW/dr / r = sigma / h^3 f'(r / h) / r
    let c3 = K::SIGMA * inv_h * inv_h * inv_h;
    // W = sigma / h^2 f(q)
    let w_norm = K::SIGMA * inv_h * inv_h;
    let support2 = (K::SUPPORT * inp.h).powi(2);
    let h = inp.h;
    let nf = inp.n_fluid;

    // Fluid particles: density rate and acceleration.
    let (ax_f, ax_b) = out.ax.split_at_mut(nf);
    let (ay_f, ay_b) = out.ay.split_at_mut(nf);
    let (drho_f, drho_b) = out.drho.split_at_mut(nf);
    ax_f.par_iter_mut()
        .zip(ay_f.par_iter_mut())
        .zip(drho_f.par_iter_mut())
        .zip(out.shift.par_iter_mut())
        .enumerate()
        .with_min_len(128)
        .for_each(|(a, (((axo, ayo), dro), sho))| {
            let mut sh = ShiftSums::default();
            let ra = pack[a][7];
            let (xa, ya) = (inp.x[a], inp.y[a]);
            let ua = [inp.vx[a], inp.vy[a]];
            let (inv_ra, pa) = (pack[a][5], pack[a][6]);
            let (mut acx, mut acy, mut dr) = (0.0, 0.0, 0.0);
            let mut no_slip = NoSlip::new(inp.surfaces, inp.da_min);
            for &b in inp.neighbors.of(a) {
                let b = b as usize;
                let q = &pack[b];
                let (dx, dy) = inp.domain.delta(xa - q[0], ya - q[1]);
                let r2 = dx * dx + dy * dy;
                if r2 >= support2 {
                    continue;
                }
                let r = r2.sqrt().max(1e-12 * h);
                // f(q) serves only shifting's anti-clumping weight (dropped without shifting)
                let (fq, dfq) = K::f_df(r * inv_h);
                let fab = c3 * dfq / r;
                let (ubx, uby, mb, inv_rb, pb) = (q[2], q[3], q[4], q[5], q[6]);
                dr += mb * ((ua[0] - ubx) * dx + (ua[1] - uby) * dy) * fab;
                let pc = pressure_coefficient(mb, pa, pb, inv_ra, inv_rb, fab);
                let vb = if b < nf {
                    [ubx, uby]
                } else {
                    no_slip
                        .image(inp.surface[b], [xa, ya], [xa - dx, ya - dy])
                        .velocity(ua)
                };
                let vc = viscous_coefficient(mb, inp.nu, inv_ra, inv_rb, fab);
                acx += pc * dx + vc * (ua[0] - vb[0]);
                acy += pc * dy + vc * (ua[1] - vb[1]);
                if SHIFT {
                    sh.add(
                        &clump,
                        w_norm * fq,
                        mb * inv_rb * fab,
                        dx,
                        dy,
                        [vb[0] - ua[0], vb[1] - ua[1]],
                        q[7] - ra,
                    );
                }
            }
            *axo = acx + inp.force[0];
            *ayo = acy + inp.force[1];
            *dro = dr;
            if SHIFT {
                *sho = sh;
            }
        });

    // Boundary particles: density rate from their actual velocity; optionally the force
    // the fluid exerts on them (the reaction of the pair terms in the fluid's momentum).
    ax_b.fill(0.0);
    ay_b.fill(0.0);
    let (fbx, fby) = (&mut out.fbx[nf..], &mut out.fby[nf..]);
    drho_b
        .par_iter_mut()
        .zip(fbx.par_iter_mut())
        .zip(fby.par_iter_mut())
        .enumerate()
        .with_min_len(128)
        .for_each(|(k, ((dro, fxo), fyo))| {
            let bi = nf + k;
            let (xb, yb) = (inp.x[bi], inp.y[bi]);
            let ub = [inp.vx[bi], inp.vy[bi]];
            let pb = pack[bi][6];
            let s = inp.surface[bi] as usize;
            let (mut dr, mut fx, mut fy) = (0.0, 0.0, 0.0);
            let all = inp.neighbors.of(bi);
            let n_fl = inp.neighbors.fluid_of(bi, nf).len();
            let upto = if inp.walls_move { all.len() } else { n_fl };
            for (k, &a) in all[..upto].iter().enumerate() {
                let a = a as usize;
                // Boundary neighbours moving with this particle contribute nothing; past the
                // fluid prefix only pairs of particles on differently moving walls count.
                if k >= n_fl && inp.vx[a] == ub[0] && inp.vy[a] == ub[1] {
                    continue;
                }
                let (dx, dy) = inp.domain.delta(xb - inp.x[a], yb - inp.y[a]);
                let r2 = dx * dx + dy * dy;
                if r2 >= support2 {
                    continue;
                }
                let r = r2.sqrt().max(1e-12 * h);
                let fab = K::dw_dr(r, h) / r;
                let ma = inp.mass[a];
                let ua = [inp.vx[a], inp.vy[a]];
                dr += ma * ((ub[0] - ua[0]) * dx + (ub[1] - ua[1]) * dy) * fab;
                if want_drag && a < nf {
                    let pa_pos = [xb - dx, yb - dy];
                    let vb = NoSlip::new(inp.surfaces, inp.da_min)
                        .image(s as u32, pa_pos, [xb, yb])
                        .velocity(ua);
                    // Acceleration of a due to b, with r_ab = -(dx, dy).
                    let (inv_ra, inv_rb) = (pack[a][5], pack[bi][5]);
                    let pc =
                        pressure_coefficient(inp.mass[bi], pack[a][6], pb, inv_ra, inv_rb, fab);
                    let vc = viscous_coefficient(inp.mass[bi], inp.nu, inv_ra, inv_rb, fab);
                    let acc_x = pc * (-dx) + vc * (ua[0] - vb[0]);
                    let acc_y = pc * (-dy) + vc * (ua[1] - vb[1]);
                    fx -= ma * acc_x;
                    fy -= ma * acc_y;
                }
            }
            *dro = dr;
            *fxo = fx;
            *fyo = fy;
        });
}

/// Density by summation (eq 3.7) for every particle, self-contribution included.
pub fn density_summation<K: Kernel>(
    x: &[f64],
    y: &[f64],
    mass: &[f64],
    neighbors: &NeighborList,
    domain: Domain,
    h: f64,
    rho: &mut [f64],
) {
    let w0 = K::w(0.0, h);
    rho.par_iter_mut()
        .enumerate()
        .with_min_len(256)
        .for_each(|(a, ro)| {
            let mut s = mass[a] * w0;
            for &b in neighbors.of(a) {
                let b = b as usize;
                let (dx, dy) = domain.delta(x[a] - x[b], y[a] - y[b]);
                let r = (dx * dx + dy * dy).sqrt();
                s += mass[b] * K::w(r, h);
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
            periodic_y: true,
            field: None,
        };
        let inp = RateInputs {
            x: &p.pos[0],
            y: &p.pos[1],
            vx: &p.vel[0],
            vy: &p.vel[1],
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
        compute_rates::<QuinticSpline>(&inp, &mut r, false, true);
        let (mut sx, mut sy, mut scale) = (0.0, 0.0, 0.0);
        for i in 0..p.len() {
            sx += p.mass[i] * r.ax[i];
            sy += p.mass[i] * r.ay[i];
            scale += p.mass[i] * r.ax[i].hypot(r.ay[i]);
        }
        assert!(scale > 0.0);
        assert!(
            sx.abs() < 1e-12 * scale && sy.abs() < 1e-12 * scale,
            "momentum rate ({sx}, {sy}) vs {scale}"
        );
    }
}
