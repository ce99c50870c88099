//! The momentum pair terms of eqs 3.35-3.36 and the no-slip boundary velocity of eqs
//! 3.40-3.41, written once: the explicit rates (and the drag on the walls, their reaction)
//! and the steady Stokes solve both assemble from these.

use crate::geometry::{Surfaces, TangentFrame};

/// The pressure term's coefficient of r_ab in du_a/dt (eq 3.35):
/// -m_b (p_a + p_b) / (rho_a rho_b) F_ab, with grad_a W_ab = F_ab r_ab.
#[inline(always)]
pub fn pressure_coefficient(mb: f64, pa: f64, pb: f64, inv_ra: f64, inv_rb: f64, fab: f64) -> f64 {
    -mb * (pa + pb) * inv_ra * inv_rb * fab
}

/// The Morris viscous term's coefficient of (u_a - v_b) in du_a/dt (eq 3.36):
/// m_b (mu_a + mu_b) / (rho_a rho_b) F_ab with mu = rho nu.
#[inline(always)]
pub fn viscous_coefficient(mb: f64, nu: f64, inv_ra: f64, inv_rb: f64, fab: f64) -> f64 {
    mb * nu * (inv_ra + inv_rb) * fab
}

/// The velocity a boundary particle takes for one fluid particle (eq 3.40):
/// v_b = u_w - ratio (u_a - u_w), ratio = d_B / max(d_a, da_min) (eq 3.41). Linear in u_a,
/// which the steady solve assembles as a matrix.
#[derive(Debug, Clone, Copy)]
pub struct WallImage<const D: usize = 2> {
    pub ratio: f64,
    /// The surface's own velocity u_w.
    pub wall: [f64; D],
}

impl<const D: usize> WallImage<D> {
    #[inline(always)]
    pub fn velocity(&self, ua: [f64; D]) -> [f64; D] {
        let (r, uw) = (self.ratio, self.wall);
        std::array::from_fn(|k| uw[k] - r * (ua[k] - uw[k]))
    }
}

/// The eq 3.40 boundary velocities seen by one fluid particle. The tangent line depends only
/// on the surface image, so it is computed once per run of boundary neighbours on the same
/// image (they come in runs: index order).
pub struct NoSlip<'a, const D: usize = 2> {
    surfaces: &'a Surfaces,
    da_min: f64,
    frame: Option<(u32, [i32; D], TangentFrame<D>)>,
}

impl<'a, const D: usize> NoSlip<'a, D> {
    /// `da_min` bounds d_a below (eq 3.41: sqrt(3)/4 dx).
    pub fn new(surfaces: &'a Surfaces, da_min: f64) -> Self {
        NoSlip {
            surfaces,
            da_min,
            frame: None,
        }
    }

    /// Eq 3.40 for the fluid particle at `pa` and a boundary particle of surface `s` at `pb`
    /// (minimum-imaged into the fluid particle's frame).
    #[inline]
    pub fn image(&mut self, s: u32, pa: [f64; D], pb: [f64; D]) -> WallImage<D> {
        let surfaces = self.surfaces;
        let image = surfaces.image_of(s as usize, pb);
        let f = match self.frame {
            Some((fs, fi, f)) if fs == s && fi == image => f,
            _ => {
                let f = surfaces.tangent_frame(s as usize, image, pa);
                self.frame = Some((s, image, f));
                f
            }
        };
        let (da, db) = surfaces.pair_distances(s as usize, &f, pa, pb, self.da_min);
        WallImage {
            ratio: db / da.max(self.da_min),
            wall: surfaces.velocity(s as usize),
        }
    }
}
