//! Frozen flow: once the flow is steady, carriers of tracer or concentration can move through
//! the steady velocity field instead of the live SPH flow. The time step is then set by the
//! transport (eq 4.4 and an advection limit), not by the viscosity or the sound speed
//! (eqs 3.45-3.47), which is what makes liquids (Sc = nu / d0 ~ 1000) affordable.
//!
//! Uniform translation costs no accuracy, so the advection limit is set by the velocity
//! gradient, tau <= advection_coeff / max |grad u|: in one step neighbours separate by at
//! most that share of their distance and streamlines turn by at most that many radians.
//!
//! The field is the SPH velocity at the moment of freezing, held on its particles (nodes).
//! At a point, the velocity is that of the nearest node, extended linearly with the node's
//! weighted least-squares gradient: exact at every node (a carrier that starts on a node
//! starts with its own SPH velocity), first-order consistent in between, so a channel flow
//! is carried along its rows with the profile it has, without the O(h^2 u'') loss a
//! kernel-smoothed interpolation would add. A point nearer to a boundary particle than to
//! any fluid node is in the wall layer and gets the wall's velocity, zero.

use crate::neighbors::{Domain, GridLayout, PointGrid};

/// The steady velocity field of a flow, frozen on its particles.
#[derive(Debug, Clone)]
pub struct FrozenField {
    x: Vec<f64>,
    y: Vec<f64>,
    /// Velocity and gradient [du/dx, du/dy, dv/dx, dv/dy] of each node; zero for wall nodes.
    u: Vec<[f64; 2]>,
    grad: Vec<[f64; 4]>,
    domain: Domain,
    /// The nodes filed by cell, cells about one spacing wide.
    grid: PointGrid,
    /// Largest node speed.
    pub u_max: f64,
    /// Largest velocity-gradient norm |grad u| over the nodes, 1/s: the advection limit of
    /// the time step (how fast neighbours separate, how fast streamlines turn).
    pub grad_max: f64,
}

impl FrozenField {
    /// Freezes the field of `n_fluid` fluid particles (first) and the wall particles after
    /// them. `spacing` is the particle spacing dx; gradients use the fluid nodes within
    /// `2 spacing`.
    pub fn new(
        x: &[f64],
        y: &[f64],
        vx: &[f64],
        vy: &[f64],
        n_fluid: usize,
        domain: Domain,
        spacing: f64,
    ) -> Self {
        let n = x.len();
        let grid = PointGrid::new(GridLayout::over_domain(&domain, spacing), [x, y]);
        let mut field = FrozenField {
            x: x.to_vec(),
            y: y.to_vec(),
            u: (0..n)
                .map(|i| {
                    if i < n_fluid {
                        [vx[i], vy[i]]
                    } else {
                        [0.0, 0.0]
                    }
                })
                .collect(),
            grad: vec![[0.0; 4]; n],
            domain,
            grid,
            u_max: (0..n_fluid).map(|i| vx[i].hypot(vy[i])).fold(0.0, f64::max),
            grad_max: 0.0,
        };
        let radius = 2.0 * spacing;
        let grads: Vec<[f64; 4]> = (0..n_fluid)
            .map(|a| field.least_squares_gradient(a, n_fluid, radius))
            .collect();
        field.grad[..n_fluid].copy_from_slice(&grads);
        field.grad_max = grads
            .iter()
            .map(|g| g.iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max);
        field
    }

    /// Weighted least-squares fit of u_b - u_a = G (r_b - r_a) over fluid nodes b within
    /// `radius` (weights (1 - r/radius)^2); zero when the neighbours do not span the plane.
    fn least_squares_gradient(&self, a: usize, n_fluid: usize, radius: f64) -> [f64; 4] {
        let (mut mxx, mut mxy, mut myy) = (0.0, 0.0, 0.0);
        let mut b = [0.0; 4];
        self.for_nodes_near(self.x[a], self.y[a], radius, |j, dx, dy| {
            if j == a || j >= n_fluid {
                return;
            }
            let r = dx.hypot(dy);
            if r >= radius {
                return;
            }
            let w = (1.0 - r / radius).powi(2);
            let (du, dv) = (self.u[j][0] - self.u[a][0], self.u[j][1] - self.u[a][1]);
            mxx += w * dx * dx;
            mxy += w * dx * dy;
            myy += w * dy * dy;
            b[0] += w * du * dx;
            b[1] += w * du * dy;
            b[2] += w * dv * dx;
            b[3] += w * dv * dy;
        });
        let det = mxx * myy - mxy * mxy;
        if !(det > 1e-6 * (mxx * myy).max(1e-300)) {
            return [0.0; 4];
        }
        // G = B M^-1 with M symmetric
        let (ixx, ixy, iyy) = (myy / det, -mxy / det, mxx / det);
        [
            b[0] * ixx + b[1] * ixy,
            b[0] * ixy + b[1] * iyy,
            b[2] * ixx + b[3] * ixy,
            b[2] * ixy + b[3] * iyy,
        ]
    }

    /// Calls `f(node, dx, dy)` (minimum-image separation from the point to the node) for the
    /// nodes in the grid cells within `radius` of (px, py), in a fixed order.
    fn for_nodes_near(&self, px: f64, py: f64, radius: f64, mut f: impl FnMut(usize, f64, f64)) {
        let w = self.grid.layout.width;
        let reach = [
            (radius / w[0]).ceil() as usize,
            (radius / w[1]).ceil() as usize,
        ];
        self.grid.for_each_near([px, py], reach, |k| {
            let (dx, dy) = self.domain.delta(self.x[k] - px, self.y[k] - py);
            f(k, dx, dy);
        });
    }

    /// The frozen velocity at (px, py) (a point of the cell [0, lx) x [0, ly)).
    pub fn velocity(&self, px: f64, py: f64) -> [f64; 2] {
        let mut best = (f64::INFINITY, usize::MAX, 0.0, 0.0);
        let w = self.grid.layout.width;
        let radius = 2.0 * w[0].max(w[1]);
        self.for_nodes_near(px, py, radius, |k, dx, dy| {
            let d2 = dx * dx + dy * dy;
            if d2 < best.0 {
                best = (d2, k, dx, dy);
            }
        });
        let (_, k, dx, dy) = best;
        if k == usize::MAX {
            return [0.0, 0.0];
        }
        // the point sits at -d from the node
        let (g, u) = (self.grad[k], self.u[k]);
        [u[0] - g[0] * dx - g[1] * dy, u[1] - g[2] * dx - g[3] * dy]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear shear field on a jittered lattice is reproduced exactly between the nodes.
    #[test]
    fn linear_fields_are_exact_between_nodes() {
        let domain = Domain::plane(1.0, 1.0, false);
        let n = 20;
        let (mut x, mut y) = (vec![], vec![]);
        for j in 0..n {
            for i in 0..n {
                let jitter = 0.1 * (((i * 7 + j * 13) % 10) as f64 / 10.0 - 0.5);
                x.push((i as f64 + 0.5 + jitter) / n as f64);
                y.push((j as f64 + 0.5 - jitter) / n as f64);
            }
        }
        let vx: Vec<f64> = y.iter().map(|&y| 2.0 * y).collect();
        let vy: Vec<f64> = x.iter().map(|_| 0.0).collect();
        let f = FrozenField::new(&x, &y, &vx, &vy, x.len(), domain, 1.0 / n as f64);
        for (px, py) in [(0.5, 0.5), (0.33, 0.71), (0.12, 0.27)] {
            let u = f.velocity(px, py);
            assert!(
                (u[0] - 2.0 * py).abs() < 1e-12 && u[1].abs() < 1e-12,
                "{u:?} at ({px}, {py})"
            );
        }
        // and node values are kept
        assert!((f.velocity(x[57], y[57])[0] - vx[57]).abs() < 1e-12);
    }
}
