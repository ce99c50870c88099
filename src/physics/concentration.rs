//! Concentration carried by moving fluid particles over a domain of several unit cells
//! (hydrodynamic dispersion, section 5.2): eq 4.2 between fluid particles, each holding one
//! value per cell of the concentration domain. A neighbour's image across the cell edge
//! takes its value from the neighbouring cell (figure 5.5); the domain is periodic.

use crate::kernels::Kernel;
use crate::neighbors::{Domain, NeighborList};
use rayon::prelude::*;

/// Per-particle values, particle-major: the value of particle a in cell (i, j) is at
/// a * (I J) + i + I j.
#[derive(Debug, Clone)]
pub struct CellValues {
    pub cells: [usize; 2],
    pub values: Vec<f64>,
}

impl CellValues {
    pub fn per_particle(&self) -> usize {
        self.cells[0] * self.cells[1]
    }
    /// A particle crossed the cell edge by (sx, sy): its value for cell (i, j) becomes its old
    /// value for cell (i - sx, j - sy) (figure 5.5).
    pub fn shift_row(&mut self, a: usize, sx: i32, sy: i32) {
        let [ni, nj] = self.cells;
        let nc = ni * nj;
        let row = &mut self.values[a * nc..(a + 1) * nc];
        let old = row.to_vec();
        for j in 0..nj {
            for i in 0..ni {
                let si = (i as i64 - sx as i64).rem_euclid(ni as i64) as usize;
                let sj = (j as i64 - sy as i64).rem_euclid(nj as i64) as usize;
                row[i + ni * j] = old[si + ni * sj];
            }
        }
    }
    /// Reorders rows: new row i is old row perm[i] (rows beyond `perm` stay).
    pub fn permute(&mut self, perm: &[u32], n_fluid: usize) {
        let nc = self.per_particle();
        let mut out = vec![0.0; self.values.len()];
        for (i, &p) in perm.iter().enumerate().take(n_fluid) {
            let p = p as usize;
            out[i * nc..(i + 1) * nc].copy_from_slice(&self.values[p * nc..(p + 1) * nc]);
        }
        self.values = out;
    }
}

/// The renormalisation factor of a carrier near a wall: 1 / (the larger eigenvalue of its
/// second-moment tensor T = [[txx, txy], [txy, tyy]], the identity in the bulk), kept in
/// [1, 4].
pub fn wall_factor(txx: f64, txy: f64, tyy: f64) -> f64 {
    let lmax = 0.5 * (txx + tyy) + (0.25 * (txx - tyy).powi(2) + txy * txy).sqrt();
    (1.0 / lmax).clamp(1.0, 4.0)
}

/// [`wall_factor`] in D dimensions, from the upper triangle of T (row i from column i): the
/// plane's closed form, or the largest eigenvalue of the symmetric 3 x 3 T.
pub fn wall_factor_in<const D: usize>(t: [[f64; D]; D]) -> f64 {
    if D == 2 {
        return wall_factor(t[0][0], t[0][1], t[1][1]);
    }
    let m = nalgebra::Matrix3::from_fn(|i, j| t[i.min(j)][i.max(j)]);
    let lmax = m.symmetric_eigenvalues().max();
    (1.0 / lmax).clamp(1.0, 4.0)
}

// About 85 lines on purpose: the pair loop of eq 4.2 over every cell of the domain in one
// pass over the neighbour lists (the hot loop of a dispersion run).
/// dC/dt of every fluid particle in every cell at concentrations `c` (eq 4.2; fluid pairs
/// only, so solids are impermeable), into `out` (same layout).
#[allow(clippy::too_many_arguments)]
pub fn concentration_rates<K: Kernel>(
    x: &[f64],
    y: &[f64],
    mass: &[f64],
    rho: &[f64],
    n_fluid: usize,
    neighbors: &NeighborList,
    domain: Domain,
    h: f64,
    d0: f64,
    renormalise: bool,
    c: &CellValues,
    out: &mut [f64],
) {
    let [ni, nj] = c.cells;
    let nc = ni * nj;
    let eta2 = 0.01 * h * h;
    let support2 = (K::SUPPORT * h).powi(2);
    let vals = &c.values;
    // k_ab = m_b (rho_a + rho_b) d0 r dW/dr / (rho_a rho_b (r^2 + eta^2)) < 0
    let pair = |a: usize, b: usize| -> Option<(f64, f64, f64, f64, f64)> {
        let (raw_x, raw_y) = (x[a] - x[b], y[a] - y[b]);
        let (dx, dy) = domain.delta(raw_x, raw_y);
        let r2 = dx * dx + dy * dy;
        if r2 >= support2 {
            return None;
        }
        let r = r2.sqrt();
        let k =
            mass[b] * (rho[a] + rho[b]) * d0 * r * K::dw_dr(r, h) / (rho[a] * rho[b] * (r2 + eta2));
        Some((k, dx, dy, raw_x, raw_y))
    };
    // Near a wall the solid cuts the kernel and eq 4.2 diffuses along the wall too slowly:
    // scale each pair by (f_a + f_b) / 2, f = 1 / (larger eigenvalue of
    // T_a = sum_b -k_ab r r / (2 d0)), the identity in the bulk (as for fixed particles).
    let f: Vec<f64> = if renormalise {
        (0..n_fluid)
            .into_par_iter()
            .with_min_len(256)
            .map(|a| {
                let (mut txx, mut txy, mut tyy) = (0.0, 0.0, 0.0);
                for &b in neighbors.fluid_of(a, n_fluid) {
                    if let Some((k, dx, dy, _, _)) = pair(a, b as usize) {
                        txx -= k * dx * dx;
                        txy -= k * dx * dy;
                        tyy -= k * dy * dy;
                    }
                }
                wall_factor(txx / (2.0 * d0), txy / (2.0 * d0), tyy / (2.0 * d0))
            })
            .collect()
    } else {
        vec![1.0; n_fluid]
    };
    // Only the cells the plume has reached, and their neighbours, have rates worth computing:
    // the pair loops run over that window of cells (the others get 0).
    let [(i0, i1), (j0, j1)] = reached_window(c);
    out.par_chunks_mut(nc)
        .enumerate()
        .with_min_len(64)
        .for_each(|(a, row)| {
            row.iter_mut().for_each(|v| *v = 0.0);
            let ca = &vals[a * nc..(a + 1) * nc];
            for &b in neighbors.fluid_of(a, n_fluid) {
                let b = b as usize;
                let Some((k, dx, dy, raw_x, raw_y)) = pair(a, b) else {
                    continue;
                };
                let k = k * 0.5 * (f[a] + f[b]);
                // the image of b lies in the cell offset (sx, sy) from a's
                let sx = ((raw_x - dx) / domain.length[0]).round() as i64;
                let sy = if domain.periodic[1] {
                    ((raw_y - dy) / domain.length[1]).round() as i64
                } else {
                    0
                };
                let cb = &vals[b * nc..(b + 1) * nc];
                if sx == 0 && sy == 0 {
                    for j in j0..j1 {
                        for q in ni * j + i0..ni * j + i1 {
                            row[q] += k * (ca[q] - cb[q]);
                        }
                    }
                } else {
                    for j in j0..j1 {
                        let jb = (j as i64 + sy).rem_euclid(nj as i64) as usize;
                        for i in i0..i1 {
                            let ib = (i as i64 + sx).rem_euclid(ni as i64) as usize;
                            row[i + ni * j] += k * (ca[i + ni * j] - cb[ib + ni * jb]);
                        }
                    }
                }
            }
        });
}

/// The cells [i0, i1) x [j0, j1) holding solute (see the floor below), widened by one cell each way (an
/// image pair reaches one cell over); the whole axis when that covers it or the plume wraps.
pub fn reached_window(c: &CellValues) -> [(usize, usize); 2] {
    let [ni, nj] = c.cells;
    let nc = ni * nj;
    // SPH diffusion spreads a compact support per step, so far-off cells hold values that
    // are tiny but not zero: a cell counts as reached above 1e-15 of the largest value (what
    // the cells left out could exchange is below that share of the solute)
    let vmax = c.values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let floor = 1e-15 * vmax;
    let mut occupied = vec![false; nc];
    for row in c.values.chunks(nc) {
        for (o, v) in occupied.iter_mut().zip(row) {
            *o |= v.abs() > floor;
        }
    }
    let axis = |n: usize, hit: &dyn Fn(usize) -> bool| -> (usize, usize) {
        let idx: Vec<usize> = (0..n).filter(|&k| hit(k)).collect();
        match (idx.first(), idx.last()) {
            (Some(&lo), Some(&hi)) if lo >= 1 && hi + 2 <= n => (lo - 1, hi + 2),
            (None, _) => (0, 0),
            _ => (0, n),
        }
    };
    let i = axis(ni, &|i| (0..nj).any(|j| occupied[i + ni * j]));
    let j = axis(nj, &|j| (0..ni).any(|i| occupied[i + ni * j]));
    [i, j]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shifting_a_row_moves_values_one_cell_downstream() {
        let mut c = CellValues {
            cells: [4, 1],
            values: vec![1.0, 2.0, 3.0, 4.0],
        };
        c.shift_row(0, 1, 0);
        assert_eq!(c.values, [4.0, 1.0, 2.0, 3.0]);
        c.shift_row(0, -1, 0);
        assert_eq!(c.values, [1.0, 2.0, 3.0, 4.0]);
    }

    #[test]
    fn the_reached_window_covers_the_plume_and_one_cell_around_it() {
        // two carriers, 8 x 1 cells, solute in cells 3 and 4
        let mut v = vec![0.0; 16];
        v[3] = 1.0;
        v[8 + 4] = 0.5;
        let c = CellValues {
            cells: [8, 1],
            values: v,
        };
        assert_eq!(reached_window(&c), [(2, 6), (0, 1)]);
        // a plume touching the first cell takes the whole axis
        let mut v = vec![0.0; 16];
        v[0] = 1.0;
        assert_eq!(
            reached_window(&CellValues {
                cells: [8, 1],
                values: v
            }),
            [(0, 8), (0, 1)]
        );
    }
}
