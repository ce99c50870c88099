//! Cheap health measures of a particle field, evaluated with the diagnostics: the detectors
//! of `poresph study stability` that also run in every `run`.

use crate::kernels::Kernel;
use crate::neighbors::{Domain, NeighborList};
use rayon::prelude::*;

/// Velocity noise and particle clumping of the fluid.
#[derive(Debug, Clone, Copy, Default)]
pub struct Health {
    /// rms over fluid particles of |u_a - q_a(x_a)| / u_max, q_a the kernel-weighted
    /// least-squares quadratic through a's fluid neighbours: a smooth field (a parabola, a
    /// flow near a wall) leaves O((h / L)^3); particle noise (section 3.2.6) is what remains.
    pub velocity_noise: f64,
    /// Smallest fluid-fluid separation over dx. Tensile instability and kernel pairing pull
    /// particles together (section 3.2.1); a lattice starts at 1.
    pub min_separation: f64,
}

impl Health {
    /// From the sums over the fluid: the squared fit residuals, the largest squared speed and
    /// the smallest squared separation.
    fn from_sums(sum2: f64, umax2: f64, dmin2: f64, n_fluid: usize, dx: f64) -> Self {
        let rms = (sum2 / n_fluid.max(1) as f64).sqrt();
        Health {
            velocity_noise: if umax2 > 0.0 { rms / umax2.sqrt() } else { 0.0 },
            min_separation: if dmin2.is_finite() {
                dmin2.sqrt() / dx
            } else {
                f64::INFINITY
            },
        }
    }
}

/// The sums of [`Health::from_sums`] from each particle's squared residuals (none where the
/// fit failed), squared speed and smallest squared separation, added in particle order: the
/// particles are fitted in parallel, the sums are the same at any thread count.
fn fold_in_order<const N: usize>(per_particle: &[(Option<[f64; N]>, f64, f64)]) -> (f64, f64, f64) {
    let (mut sum2, mut umax2, mut dmin2) = (0.0f64, 0.0f64, f64::INFINITY);
    for (residual, u2, d2) in per_particle {
        if let Some(e2) = residual {
            for e in e2 {
                sum2 += e;
            }
        }
        umax2 = umax2.max(*u2);
        dmin2 = dmin2.min(*d2);
    }
    (sum2, umax2, dmin2)
}

pub fn health<K: Kernel>(
    x: &[f64],
    y: &[f64],
    vx: &[f64],
    vy: &[f64],
    n_fluid: usize,
    neighbors: &NeighborList,
    domain: Domain,
    h: f64,
    dx: f64,
) -> Health {
    use nalgebra::{Matrix6, Vector6};
    let support = K::SUPPORT * h;
    let per_particle = (0..n_fluid)
        .into_par_iter()
        .with_min_len(64)
        .map(|a| {
            // weighted least-squares quadratic through the fluid neighbours (and a itself)
            let mut m = Matrix6::<f64>::zeros();
            let (mut bx, mut by) = (Vector6::<f64>::zeros(), Vector6::<f64>::zeros());
            let mut add = |rx: f64, ry: f64, w: f64, u: f64, v: f64| {
                let (sx, sy) = (rx / h, ry / h);
                let p = Vector6::new(1.0, sx, sy, sx * sx, sx * sy, sy * sy);
                m += w * p * p.transpose();
                bx += (w * u) * p;
                by += (w * v) * p;
            };
            add(0.0, 0.0, K::w(0.0, h), vx[a], vy[a]);
            let mut dmin2 = f64::INFINITY;
            for &b in neighbors.fluid_of(a, n_fluid) {
                let b = b as usize;
                let (rx, ry) = domain.delta(x[b] - x[a], y[b] - y[a]);
                let r2 = rx * rx + ry * ry;
                dmin2 = dmin2.min(r2);
                if r2 < support * support {
                    add(rx, ry, K::w(r2.sqrt(), h), vx[b], vy[b]);
                }
            }
            let u2 = vx[a] * vx[a] + vy[a] * vy[a];
            // too few neighbours to fit (an isolated particle): no estimate
            let residual = m.cholesky().map(|c| {
                let (fx, fy) = (c.solve(&bx)[0], c.solve(&by)[0]);
                let (ex, ey) = (vx[a] - fx, vy[a] - fy);
                [ex * ex + ey * ey]
            });
            (residual, u2, dmin2)
        })
        .collect::<Vec<_>>();
    let (sum2, umax2, dmin2) = fold_in_order(&per_particle);
    Health::from_sums(sum2, umax2, dmin2, n_fluid, dx)
}

/// [`health`] in three dimensions: the same measures, the least-squares fit a quadratic in
/// x, y and z (ten terms).
pub fn health_3d<K: Kernel>(
    pos: [&[f64]; 3],
    vel: [&[f64]; 3],
    n_fluid: usize,
    neighbors: &NeighborList<3>,
    domain: Domain<3>,
    h: f64,
    dx: f64,
) -> Health {
    use nalgebra::{SMatrix, SVector};
    type V10 = SVector<f64, 10>;
    let support = K::SUPPORT * h;
    let per_particle = (0..n_fluid)
        .into_par_iter()
        .with_min_len(64)
        .map(|a| {
            let mut m = SMatrix::<f64, 10, 10>::zeros();
            let mut rhs = [V10::zeros(); 3];
            let mut add = |r: [f64; 3], w: f64, u: [f64; 3]| {
                let s = r.map(|c| c / h);
                let p = V10::from([
                    1.0,
                    s[0],
                    s[1],
                    s[2],
                    s[0] * s[0],
                    s[0] * s[1],
                    s[0] * s[2],
                    s[1] * s[1],
                    s[1] * s[2],
                    s[2] * s[2],
                ]);
                m += w * p * p.transpose();
                for k in 0..3 {
                    rhs[k] += (w * u[k]) * p;
                }
            };
            let u_of = |i: usize| [vel[0][i], vel[1][i], vel[2][i]];
            add([0.0; 3], K::w(0.0, h), u_of(a));
            let mut dmin2 = f64::INFINITY;
            for &b in neighbors.fluid_of(a, n_fluid) {
                let b = b as usize;
                let r = domain.minimum_image(std::array::from_fn(|k| pos[k][b] - pos[k][a]));
                let r2 = crate::vector::norm2(r);
                dmin2 = dmin2.min(r2);
                if r2 < support * support {
                    add(r, K::w(r2.sqrt(), h), u_of(b));
                }
            }
            let ua = u_of(a);
            let residual = m.cholesky().map(|c| {
                std::array::from_fn::<f64, 3, _>(|k| {
                    let e = ua[k] - c.solve(&rhs[k])[0];
                    e * e
                })
            });
            (residual, crate::vector::norm2(ua), dmin2)
        })
        .collect::<Vec<_>>();
    let (sum2, umax2, dmin2) = fold_in_order(&per_particle);
    Health::from_sums(sum2, umax2, dmin2, n_fluid, dx)
}
