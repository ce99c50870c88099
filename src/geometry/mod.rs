//! Geometry of the unit cell: solid surfaces with their periodic images, the
//! tangent-plane construction of the no-slip boundary (eqs 3.40-3.41), and particle
//! placement (section 3.3.1).

mod placement;
pub mod raster;
mod shapes;
pub mod volume;

use crate::vector::{add, dot, norm, scale, sub};
pub use placement::{
    place_lattice_tiling, place_particles, place_plates, place_sphere_array, place_volume,
    sphere_surfaces, volume_surfaces, Placement, PlacementSpec, PlatesSpec, SphereArraySpec,
};
pub use raster::{DistanceField, Raster};
pub use shapes::{Inclusion, Shape};
use std::sync::Arc;
pub use volume::Volume;

/// Is `p` (relative to the centre) strictly inside the shape?
pub fn shape_inside(shape: &Shape, p: [f64; 2]) -> bool {
    match *shape {
        Shape::Circle { r } => p[0] * p[0] + p[1] * p[1] < r * r,
        Shape::Ellipse { a, b, angle } => {
            let (s, c) = angle.sin_cos();
            let (x, y) = (c * p[0] + s * p[1], -s * p[0] + c * p[1]);
            (x / a).powi(2) + (y / b).powi(2) < 1.0
        }
    }
}

/// Closest surface point to `p` (relative to the centre) and the outward unit normal there.
pub fn closest_on_shape(shape: &Shape, p: [f64; 2]) -> ([f64; 2], [f64; 2]) {
    match *shape {
        Shape::Circle { r } => {
            let d = p[0].hypot(p[1]);
            let n = if d > 0.0 {
                [p[0] / d, p[1] / d]
            } else {
                [1.0, 0.0]
            };
            ([r * n[0], r * n[1]], n)
        }
        Shape::Ellipse { a, b, angle } => {
            let (s, c) = angle.sin_cos();
            let (x, y) = (c * p[0] + s * p[1], -s * p[0] + c * p[1]);
            let (qx, qy) = closest_on_ellipse(a, b, x, y);
            let (nx, ny) = (qx / (a * a), qy / (b * b));
            let nn = nx.hypot(ny);
            let (nx, ny) = (nx / nn, ny / nn);
            (
                [c * qx - s * qy, s * qx + c * qy],
                [c * nx - s * ny, s * nx + c * ny],
            )
        }
    }
}

/// Closest point on the axis-aligned ellipse x^2/a^2 + y^2/b^2 = 1 to (px, py), for points
/// inside or outside, by the curvature-centre iteration (converges in a few steps).
fn closest_on_ellipse(a: f64, b: f64, px: f64, py: f64) -> (f64, f64) {
    let (ax, ay) = (px.abs(), py.abs());
    let (mut tx, mut ty) = (
        std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
    );
    for _ in 0..6 {
        let (x, y) = (a * tx, b * ty);
        let ex = (a * a - b * b) * tx * tx * tx / a;
        let ey = (b * b - a * a) * ty * ty * ty / b;
        let (rx, ry) = (x - ex, y - ey);
        let (qx, qy) = (ax - ex, ay - ey);
        let r = rx.hypot(ry);
        let q = qx.hypot(qy).max(1e-300);
        tx = ((qx * r / q + ex) / a).clamp(0.0, 1.0);
        ty = ((qy * r / q + ey) / b).clamp(0.0, 1.0);
        let t = tx.hypot(ty);
        tx /= t;
        ty /= t;
    }
    ((a * tx).copysign(px), (b * ty).copysign(py))
}

/// The tangent line (plane in 3D) through the foot of the normal from a fluid particle to a
/// surface.
#[derive(Debug, Clone, Copy)]
pub struct TangentFrame<const D: usize = 2> {
    pub foot: [f64; D],
    /// Outward unit normal (into the fluid).
    pub n: [f64; D],
    /// Normal distance of the fluid particle from the surface.
    pub da: f64,
}

impl<const D: usize> TangentFrame<D> {
    /// Distance d_B of a point behind the tangent line (positive inside the solid).
    #[inline(always)]
    pub fn depth(&self, pb: [f64; D]) -> f64 {
        dot(sub(self.foot, pb), self.n)
    }
}

/// A sphere of a 3D periodic array (images implied).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sphere {
    pub centre: [f64; 3],
    pub r: f64,
}

/// A solid surface that boundary particles belong to. In 3D a plane shape (an inclusion, a
/// pixel medium) is the prism it sweeps along z, a plate the plane y = const.
#[derive(Debug, Clone, Copy)]
pub enum Surface {
    /// An inclusion of the periodic array (images implied).
    Inclusion(Inclusion),
    /// A sphere of a 3D array (images implied).
    Sphere(Sphere),
    /// A plate normal to `axis` (y = 1, z = 2) at `at`; `up` is true when the fluid lies on
    /// its positive side; moving at `u` in +x.
    Wall {
        axis: usize,
        at: f64,
        up: bool,
        u: f64,
    },
    /// All the solid of a pixel medium, its surface the zero level of [`Surfaces::field`].
    Raster,
}

/// The solids of a cell with the periodic lengths needed to pick the right image.
#[derive(Debug, Clone)]
pub struct Surfaces {
    pub list: Vec<Surface>,
    pub lx: f64,
    pub ly: f64,
    /// The period along z (3D cells; unused in the plane).
    pub lz: f64,
    pub periodic_y: bool,
    /// The signed distance of a pixel medium (for [`Surface::Raster`]).
    pub field: Option<Arc<DistanceField>>,
    /// The signed distance of a voxel medium (for [`Surface::Raster`] in 3D; the plane's
    /// picture swept along z reads `field`).
    pub volume: Option<Arc<DistanceField<3>>>,
}

impl Surfaces {
    /// Velocity of the surface itself (only plates move).
    #[inline]
    pub fn velocity<const D: usize>(&self, s: usize) -> [f64; D] {
        let mut v = [0.0; D];
        if let Surface::Wall { u, .. } = self.list[s] {
            v[0] = u;
        }
        v
    }

    /// Which periodic image of surface `s` a boundary particle at `pb` (in the fluid
    /// particle's frame) belongs to.
    #[inline]
    pub fn image_of<const D: usize>(&self, s: usize, pb: [f64; D]) -> [i32; D] {
        let mut image = [0; D];
        match self.list[s] {
            Surface::Wall { .. } | Surface::Raster => {}
            Surface::Inclusion(inc) => {
                image[0] = ((pb[0] - inc.centre[0]) / self.lx).round() as i32;
                if self.periodic_y {
                    image[1] = ((pb[1] - inc.centre[1]) / self.ly).round() as i32;
                }
            }
            Surface::Sphere(sp) => {
                let l = [self.lx, self.ly, self.lz];
                for k in 0..D {
                    image[k] = ((pb[k] - sp.centre[k]) / l[k]).round() as i32;
                }
            }
        }
        image
    }

    /// The tangent line of eq 3.40 for a fluid particle at `pa` and one image of surface `s`:
    /// the foot of the normal from `pa`, the outward normal there, and the normal distance d_a.
    #[inline]
    pub fn tangent_frame<const D: usize>(
        &self,
        s: usize,
        image: [i32; D],
        pa: [f64; D],
    ) -> TangentFrame<D> {
        match self.list[s] {
            Surface::Wall { axis, at, up, .. } => {
                let mut n = [0.0; D];
                n[axis] = if up { 1.0 } else { -1.0 };
                let mut foot = pa;
                foot[axis] = at;
                TangentFrame {
                    foot,
                    n,
                    da: (pa[axis] - at) * n[axis],
                }
            }
            Surface::Inclusion(inc) => {
                let c = [
                    inc.centre[0] + image[0] as f64 * self.lx,
                    inc.centre[1] + image[1] as f64 * self.ly,
                ];
                let rel = [pa[0] - c[0], pa[1] - c[1]];
                let (q, n2) = closest_on_shape(&inc.shape, rel);
                let da = (rel[0] - q[0]) * n2[0] + (rel[1] - q[1]) * n2[1];
                // the prism's foot keeps the particle's z
                let mut foot = pa;
                let mut n = [0.0; D];
                for k in 0..2 {
                    foot[k] = c[k] + q[k];
                    n[k] = n2[k];
                }
                TangentFrame { foot, n, da }
            }
            Surface::Sphere(sp) => {
                let l = [self.lx, self.ly, self.lz];
                let c: [f64; D] = std::array::from_fn(|k| sp.centre[k] + image[k] as f64 * l[k]);
                let rel = sub(pa, c);
                let d = norm(rel);
                let n = if d > 0.0 {
                    scale(1.0 / d, rel)
                } else {
                    std::array::from_fn(|k| if k == 0 { 1.0 } else { 0.0 })
                };
                TangentFrame {
                    foot: add(c, scale(sp.r, n)),
                    n,
                    da: d - sp.r,
                }
            }
            Surface::Raster => {
                // a picture swept along z has no z in its normal: the foot keeps the particle's z
                let (da, n) = self.raster_sample(pa);
                TangentFrame {
                    foot: std::array::from_fn(|k| pa[k] - da * n[k]),
                    n,
                    da,
                }
            }
        }
    }

    /// A pixel or voxel medium's signed distance and unit normal at `p`: the volume's (D = 3),
    /// else the picture's in the plane (its normal's z zero when D = 3).
    #[inline]
    fn raster_sample<const D: usize>(&self, p: [f64; D]) -> (f64, [f64; D]) {
        if let Some(volume) = self.volume.as_deref() {
            let (d, n) = volume.sample(std::array::from_fn(|k| p[k]));
            return (d, std::array::from_fn(|k| n[k]));
        }
        let (d, n) = self.raster_field().sample([p[0], p[1]]);
        (d, std::array::from_fn(|k| if k < 2 { n[k] } else { 0.0 }))
    }

    /// [`Surfaces::raster_sample`]'s distance alone.
    #[inline]
    fn raster_distance<const D: usize>(&self, p: [f64; D]) -> f64 {
        match self.volume.as_deref() {
            Some(volume) => volume.sample(std::array::from_fn(|k| p[k])).0,
            None => self.raster_field().distance([p[0], p[1]]),
        }
    }

    fn raster_field(&self) -> &DistanceField {
        self.field
            .as_deref()
            .expect("a pixel medium's surfaces carry its distance field")
    }

    /// (d_a, d_B) of eq 3.40 for the boundary particle at `pb` of surface `s`, given the fluid
    /// particle's own frame `f`. The solid of a pixel medium is one surface with many sides: a
    /// boundary particle farther in front of the fluid particle's tangent line than the fluid
    /// particle itself lies behind another wall (the far side of a throat), and the tangent line
    /// through the foot of its own normal serves instead.
    #[inline(always)]
    pub fn pair_distances<const D: usize>(
        &self,
        s: usize,
        f: &TangentFrame<D>,
        pa: [f64; D],
        pb: [f64; D],
        da_min: f64,
    ) -> (f64, f64) {
        let db = f.depth(pb);
        if matches!(self.list[s], Surface::Raster) && db < -f.da.max(da_min) {
            let (phi_b, n) = self.raster_sample(pb);
            let depth_a = (0..D)
                .map(|k| (pa[k] - (pb[k] - phi_b * n[k])) * n[k])
                .sum();
            (depth_a, -phi_b)
        } else {
            (f.da, db)
        }
    }

    /// Tangent-line distances for the extrapolated boundary velocity (eq 3.40): for a fluid
    /// particle at `pa` and a boundary particle of surface `s` at `pb` (in the fluid particle's
    /// frame, i.e. minimum-imaged), (d_a, d_B): the normal distance of the fluid particle to the
    /// surface, and of the boundary particle to the tangent line at the foot of that normal.
    #[inline]
    pub fn tangent_distances<const D: usize>(
        &self,
        s: usize,
        pa: [f64; D],
        pb: [f64; D],
        da_min: f64,
    ) -> (f64, f64) {
        let f = self.tangent_frame(s, self.image_of(s, pb), pa);
        self.pair_distances(s, &f, pa, pb, da_min)
    }

    /// Signed distance from `p` to the nearest solid (positive in the fluid).
    pub fn signed_distance<const D: usize>(&self, p: [f64; D]) -> f64 {
        let mut best = f64::INFINITY;
        for s in &self.list {
            let d = match *s {
                Surface::Wall { axis, at, up, .. } => {
                    if up {
                        p[axis] - at
                    } else {
                        at - p[axis]
                    }
                }
                Surface::Inclusion(inc) => {
                    let mut rel = [p[0] - inc.centre[0], p[1] - inc.centre[1]];
                    rel[0] -= (rel[0] / self.lx).round() * self.lx;
                    if self.periodic_y {
                        rel[1] -= (rel[1] / self.ly).round() * self.ly;
                    }
                    let (q, _) = closest_on_shape(&inc.shape, rel);
                    let dist = (rel[0] - q[0]).hypot(rel[1] - q[1]);
                    if shape_inside(&inc.shape, rel) {
                        -dist
                    } else {
                        dist
                    }
                }
                Surface::Sphere(sp) => {
                    let l = [self.lx, self.ly, self.lz];
                    let rel: [f64; D] = std::array::from_fn(|k| {
                        let r = p[k] - sp.centre[k];
                        r - (r / l[k]).round() * l[k]
                    });
                    norm(rel) - sp.r
                }
                Surface::Raster => self.raster_distance(p),
            };
            best = best.min(d);
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_point_on_ellipse_is_orthogonal_and_on_the_curve() {
        let shape = Shape::Ellipse {
            a: 2.0,
            b: 0.7,
            angle: 0.6,
        };
        for k in 0..50 {
            let t = k as f64 * 0.37;
            let p = [
                3.0 * t.cos() * (0.2 + (k % 5) as f64 * 0.3),
                2.0 * t.sin() * (0.1 + (k % 3) as f64 * 0.5),
            ];
            let (q, n) = closest_on_shape(&shape, p);
            // on the curve
            let (s, c) = 0.6f64.sin_cos();
            let (x, y) = (c * q[0] + s * q[1], -s * q[0] + c * q[1]);
            assert!(((x / 2.0).powi(2) + (y / 0.7).powi(2) - 1.0).abs() < 1e-9);
            // p - q parallel to the normal
            let d = [p[0] - q[0], p[1] - q[1]];
            let cross = d[0] * n[1] - d[1] * n[0];
            assert!(
                cross.abs() < 1e-7 * (1.0 + d[0].hypot(d[1])),
                "k={k} cross={cross}"
            );
        }
    }

    #[test]
    fn tangent_distances_for_circle_and_wall() {
        let inc = Inclusion {
            centre: [0.5, 0.5],
            shape: Shape::Circle { r: 0.2 },
        };
        let s = Surfaces {
            list: vec![
                Surface::Inclusion(inc),
                Surface::Wall {
                    axis: 1,
                    at: 0.0,
                    up: true,
                    u: 0.0,
                },
            ],
            lx: 1.0,
            ly: 1.0,
            lz: 0.0,
            periodic_y: true,
            field: None,
            volume: None,
        };
        // fluid particle right of the circle, boundary particle 0.05 inside on the axis
        let (da, db) = s.tangent_distances(0, [0.8, 0.5], [0.65, 0.5], 0.0);
        assert!((da - 0.1).abs() < 1e-12 && (db - 0.05).abs() < 1e-12);
        // through the periodic image: fluid at x = 0.05 sees the image centred at x = -0.5 ... not within reach;
        // a boundary particle given at x = 1.35 belongs to the image at x = 1.5
        let (da, db) = s.tangent_distances(0, [1.2, 0.5], [1.35, 0.5], 0.0);
        assert!((da - 0.1).abs() < 1e-12 && (db - 0.05).abs() < 1e-12);
        let (da, db) = s.tangent_distances(1, [0.3, 0.02], [0.3, -0.01], 0.0);
        assert!((da - 0.02).abs() < 1e-12 && (db - 0.01).abs() < 1e-12);
        assert!((s.signed_distance([0.5, 0.9]) - 0.2).abs() < 1e-12);
    }
}
