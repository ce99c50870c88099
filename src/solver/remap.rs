//! Conservative remapping of a carried concentration onto evenly spread carriers.
//!
//! In a frozen flow the carriers follow an interpolated velocity field that is not exactly
//! divergence-free, and over many cell transits they cluster: in the section 5.7 cell after
//! 800 s, two carriers in three have a neighbour closer than dx / 2, and eq 4.2 on such a
//! cloud no longer diffuses at d0 (docs/numerics.md, Remapping). Remapping puts the carriers
//! back where the frozen field's nodes are and gives each node the normalised kernel average
//! (h = dx) of the carriers around it, scaled to keep the total solute: the smoothing added
//! is of the order dx^2 per remap.

use crate::kernels::KernelKind;
use crate::neighbors::{Domain, GridLayout, PointGrid};
use rayon::prelude::*;

/// The targets of a remap: where the carriers go, with their density and velocity there.
#[derive(Debug, Clone)]
pub struct Targets {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub rho: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
}

/// The new values, target-major (target t, domain cell c at t * nc + c), of carriers at
/// (x, y) with masses `m` and values `values` (carrier-major, `cells` = [I, J]) remapped onto
/// `targets` of masses `m_t`: the concentration at each target is the Shepard (normalised
/// kernel) average of the carriers within the support of h = `spacing` (a uniform field stays
/// uniform however the carriers cluster), and the whole is scaled so that the total solute
/// sum m C is kept exactly.
#[allow(clippy::too_many_arguments)]
pub fn remap(
    kernel: KernelKind,
    spacing: f64,
    domain: &Domain,
    x: &[f64],
    y: &[f64],
    m: &[f64],
    values: &[f64],
    cells: [usize; 2],
    targets: &Targets,
    m_t: &[f64],
) -> Vec<f64> {
    let h = spacing;
    let reach = kernel.support() * h;
    let nc = cells[0] * cells[1];
    let source_grid = PointGrid::new(GridLayout::over_domain(domain, reach), [x, y]);
    let (lx, ly) = (domain.length[0], domain.length[1]);
    let mut out = vec![0.0; targets.x.len() * nc];
    out.par_chunks_mut(nc)
        .enumerate()
        .with_min_len(64)
        .for_each(|(t, row)| {
            let (tx, ty) = (targets.x[t], targets.y[t]);
            let mut norm = 0.0;
            let mut nearest = (f64::INFINITY, usize::MAX, [0i64; 2]);
            source_grid.for_each_near([tx, ty], [1, 1], |b| {
                let (raw_x, raw_y) = (x[b] - tx, y[b] - ty);
                let (dx, dy) = domain.delta(raw_x, raw_y);
                let r = dx.hypot(dy);
                // the image of b next to t lies s cells over: its values for cell c + s
                let s = [
                    ((dx - raw_x) / lx).round() as i64,
                    if domain.periodic[1] {
                        ((dy - raw_y) / ly).round() as i64
                    } else {
                        0
                    },
                ];
                if r < nearest.0 {
                    nearest = (r, b, s);
                }
                let w = kernel.w(r, h);
                if w == 0.0 {
                    return;
                }
                norm += w;
                add(row, w, values, b, s, cells);
            });
            if norm > 0.0 {
                row.iter_mut().for_each(|v| *v /= norm);
            } else if nearest.1 != usize::MAX {
                // no carrier within the support: the nearest one's values
                add(row, 1.0, values, nearest.1, nearest.2, cells);
            }
        });
    let before: f64 = values.iter().enumerate().map(|(q, c)| m[q / nc] * c).sum();
    let after: f64 = out.iter().enumerate().map(|(q, c)| m_t[q / nc] * c).sum();
    if after != 0.0 && before.is_finite() {
        let k = before / after;
        out.iter_mut().for_each(|v| *v *= k);
    }
    out
}

/// row[c] += w C_b[c + s] over the domain cells c.
fn add(row: &mut [f64], w: f64, values: &[f64], b: usize, s: [i64; 2], cells: [usize; 2]) {
    let nc = cells[0] * cells[1];
    for (c, v) in row.iter_mut().enumerate() {
        let (i, j) = ((c % cells[0]) as i64, (c / cells[0]) as i64);
        let (si, sj) = (
            (i + s[0]).rem_euclid(cells[0] as i64) as usize,
            (j + s[1]).rem_euclid(cells[1] as i64) as usize,
        );
        *v += w * values[b * nc + si + cells[0] * sj];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A clustered cloud remapped onto a lattice keeps its total solute exactly, a uniform
    /// concentration stays uniform, and a smooth one moves by little.
    #[test]
    fn remapping_keeps_solute_and_a_uniform_field() {
        let domain = Domain::plane(1.0, 1.0, true);
        let n = 24;
        let dx = 1.0 / n as f64;
        let (mut tx, mut ty) = (vec![], vec![]);
        for j in 0..n {
            for i in 0..n {
                tx.push((i as f64 + 0.5) * dx);
                ty.push((j as f64 + 0.5) * dx);
            }
        }
        // the carriers: the lattice moved by a smooth, clustering displacement
        let x: Vec<f64> = tx
            .iter()
            .zip(&ty)
            .map(|(x, y)| (x + 0.3 * dx * (std::f64::consts::TAU * y).sin()).rem_euclid(1.0))
            .collect();
        let y: Vec<f64> = tx
            .iter()
            .zip(&ty)
            .map(|(x, y)| (y + 0.3 * dx * (std::f64::consts::TAU * x).cos()).rem_euclid(1.0))
            .collect();
        let cells = [3, 1];
        let m = vec![1.0 / (n * n) as f64; x.len()];
        // a smooth field over the domain of three cells (X = x + i), and a uniform one
        let g = |x: f64, c: usize| 1.0 + 0.5 * (std::f64::consts::TAU * (x + c as f64) / 3.0).sin();
        let smooth: Vec<f64> = (0..x.len() * 3).map(|q| g(x[q / 3], q % 3)).collect();
        let targets = Targets {
            x: tx.clone(),
            y: ty.clone(),
            rho: vec![1.0; tx.len()],
            vx: vec![0.0; tx.len()],
            vy: vec![0.0; tx.len()],
        };
        let total = |v: &[f64]| v.iter().enumerate().map(|(q, c)| m[q / 3] * c).sum::<f64>();
        let out = remap(
            KernelKind::Quintic,
            dx,
            &domain,
            &x,
            &y,
            &m,
            &smooth,
            cells,
            &targets,
            &m,
        );
        assert!(
            (total(&out) - total(&smooth)).abs() < 1e-13 * total(&smooth),
            "{} vs {}",
            total(&out),
            total(&smooth)
        );
        let err = (0..tx.len() * 3)
            .map(|q| (out[q] - g(tx[q / 3], q % 3)).abs())
            .fold(0.0, f64::max);
        let uniform = remap(
            KernelKind::Quintic,
            dx,
            &domain,
            &x,
            &y,
            &m,
            &vec![2.0; x.len() * 3],
            cells,
            &targets,
            &m,
        );
        let off = uniform.iter().map(|v| (v - 2.0).abs()).fold(0.0, f64::max);
        eprintln!("uniform field off by {off:.2e}, smooth field by {err:.2e}");
        assert!(off < 1e-12 && err < 0.01, "{off} {err}");
    }
}
