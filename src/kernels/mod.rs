//! Smoothing kernels (section 3.2.6), normalised in two and in three dimensions.
//!
//! Each kernel is written as `W(r, h) = sigma_D / h^D * f(q)` with `q = r / h` (eq 3.3) in
//! D dimensions: one shape function per kernel, one normalisation per dimension, so one small
//! trait covers all of them and the hot loops are monomorphised per kernel and dimension.

mod cubic;
mod quintic;
mod wendland;

pub use cubic::CubicSpline;
pub use quintic::QuinticSpline;
pub use wendland::WendlandC2;

use serde::{Deserialize, Serialize};

/// A radially symmetric smoothing kernel.
pub trait Kernel: Copy + Send + Sync + 'static {
    /// Support radius in units of h (W = 0 for q >= this).
    const SUPPORT: f64;
    /// 2D normalisation constant (W = sigma / h^2 f(q)).
    const SIGMA: f64;
    /// 3D normalisation constant (W = sigma / h^3 f(q)).
    const SIGMA_3D: f64;
    /// Shape function f(q).
    fn f(q: f64) -> f64;
    /// Derivative df/dq.
    fn df(q: f64) -> f64;
    /// f(q) and df/dq together (a kernel can share the work of the two).
    #[inline(always)]
    fn f_df(q: f64) -> (f64, f64) {
        (Self::f(q), Self::df(q))
    }

    /// sigma_D / h^D: W = norm f(q) in D dimensions (D = 2 or 3).
    #[inline(always)]
    fn norm<const D: usize>(h: f64) -> f64 {
        match D {
            2 => Self::SIGMA / (h * h),
            3 => Self::SIGMA_3D / (h * h * h),
            _ => unreachable!("kernels are normalised in two and three dimensions"),
        }
    }
    /// W(r, h) in two dimensions.
    #[inline(always)]
    fn w(r: f64, h: f64) -> f64 {
        Self::w_in::<2>(r, h)
    }
    /// dW/dr in two dimensions.
    #[inline(always)]
    fn dw_dr(r: f64, h: f64) -> f64 {
        Self::dw_dr_in::<2>(r, h)
    }
    /// W(r, h) in D dimensions.
    #[inline(always)]
    fn w_in<const D: usize>(r: f64, h: f64) -> f64 {
        Self::norm::<D>(h) * Self::f(r / h)
    }
    /// dW/dr in D dimensions.
    #[inline(always)]
    fn dw_dr_in<const D: usize>(r: f64, h: f64) -> f64 {
        let norm = match D {
            2 => Self::SIGMA / (h * h * h),
            3 => Self::SIGMA_3D / (h * h * h * h),
            _ => unreachable!("kernels are normalised in two and three dimensions"),
        };
        norm * Self::df(r / h)
    }
}

/// The kernel a scene asks for.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum KernelKind {
    /// Quintic spline, eq 3.44 (the report's choice, support 3h).
    #[default]
    Quintic,
    /// Cubic spline, eq 3.42 (support 2h).
    Cubic,
    /// Wendland C2 (support 2h).
    Wendland,
}

impl KernelKind {
    pub fn support(self) -> f64 {
        match self {
            KernelKind::Quintic => QuinticSpline::SUPPORT,
            KernelKind::Cubic => CubicSpline::SUPPORT,
            KernelKind::Wendland => WendlandC2::SUPPORT,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Quintic => "quintic",
            KernelKind::Cubic => "cubic",
            KernelKind::Wendland => "wendland",
        }
    }
    pub fn w(self, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::Quintic => QuinticSpline::w(r, h),
            KernelKind::Cubic => CubicSpline::w(r, h),
            KernelKind::Wendland => WendlandC2::w(r, h),
        }
    }
    pub fn dw_dr(self, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::Quintic => QuinticSpline::dw_dr(r, h),
            KernelKind::Cubic => CubicSpline::dw_dr(r, h),
            KernelKind::Wendland => WendlandC2::dw_dr(r, h),
        }
    }
    /// W(r, h) in D dimensions.
    pub fn w_in<const D: usize>(self, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::Quintic => QuinticSpline::w_in::<D>(r, h),
            KernelKind::Cubic => CubicSpline::w_in::<D>(r, h),
            KernelKind::Wendland => WendlandC2::w_in::<D>(r, h),
        }
    }
    /// dW/dr in D dimensions.
    pub fn dw_dr_in<const D: usize>(self, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::Quintic => QuinticSpline::dw_dr_in::<D>(r, h),
            KernelKind::Cubic => CubicSpline::dw_dr_in::<D>(r, h),
            KernelKind::Wendland => WendlandC2::dw_dr_in::<D>(r, h),
        }
    }
}

/// Calls `$body` with the type alias `$K` bound to the concrete kernel of `$kind`,
/// so that hot loops are compiled once per kernel without dynamic dispatch.
#[macro_export]
macro_rules! with_kernel {
    ($kind:expr, $K:ident => $body:expr) => {
        match $kind {
            $crate::kernels::KernelKind::Quintic => {
                type $K = $crate::kernels::QuinticSpline;
                $body
            }
            $crate::kernels::KernelKind::Cubic => {
                type $K = $crate::kernels::CubicSpline;
                $body
            }
            $crate::kernels::KernelKind::Wendland => {
                type $K = $crate::kernels::WendlandC2;
                $body
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integrates g(r) over the disc of radius support*h with the midpoint rule in r.
    fn radial_integral(kind: KernelKind, h: f64, g: impl Fn(f64) -> f64) -> f64 {
        let n = 20_000;
        let rmax = kind.support() * h;
        let dr = rmax / n as f64;
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                g(r) * 2.0 * std::f64::consts::PI * r * dr
            })
            .sum()
    }

    const ALL: [KernelKind; 3] = [KernelKind::Quintic, KernelKind::Cubic, KernelKind::Wendland];

    #[test]
    fn kernels_are_normalised() {
        for kind in ALL {
            let h = 1.7e-5;
            let integral = radial_integral(kind, h, |r| kind.w(r, h));
            assert!(
                (integral - 1.0).abs() < 1e-6,
                "{kind:?}: integral of W = {integral}"
            );
        }
    }

    #[test]
    fn second_moment_and_gradient_identity() {
        // Integral of r dW/dr over the plane equals -2 (the 2D form of the first-moment
        // identity  int x d/dx W dA = -1 per axis), which fixes the derivative's scale.
        for kind in ALL {
            let h = 0.3;
            let i = radial_integral(kind, h, |r| r * kind.dw_dr(r, h));
            assert!((i + 2.0).abs() < 1e-5, "{kind:?}: int r W' dA = {i}");
        }
    }

    /// Integrates g(r) over the ball of radius support*h with the midpoint rule in r.
    fn spherical_integral<K: Kernel>(h: f64, g: impl Fn(f64) -> f64) -> f64 {
        let n = 20_000;
        let dr = K::SUPPORT * h / n as f64;
        (0..n)
            .map(|i| {
                let r = (i as f64 + 0.5) * dr;
                g(r) * 4.0 * std::f64::consts::PI * r * r * dr
            })
            .sum()
    }

    /// In 3D: int W dV = 1, int r dW/dr dV = -3 (the first-moment identity per axis), and a
    /// cubic lattice at h = 1.3 dx sums m/rho W to 1 with a vanishing first moment around an
    /// off-lattice point.
    #[test]
    fn kernels_are_normalised_in_three_dimensions() {
        fn check<K: Kernel>(name: &str) {
            let h = 2.3e-4;
            let i0 = spherical_integral::<K>(h, |r| K::w_in::<3>(r, h));
            assert!((i0 - 1.0).abs() < 1e-6, "{name}: int W dV = {i0}");
            let i1 = spherical_integral::<K>(h, |r| r * K::dw_dr_in::<3>(r, h));
            assert!((i1 + 3.0).abs() < 1e-5, "{name}: int r W' dV = {i1}");
            let (dx, h) = (1.0, 1.3);
            let p = [0.31, 0.17, 0.23];
            let (mut s0, mut s1) = (0.0, [0.0f64; 3]);
            for i in -8..=8 {
                for j in -8..=8 {
                    for k in -8..=8 {
                        let d = [i as f64 - p[0], j as f64 - p[1], k as f64 - p[2]];
                        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        let w = K::w_in::<3>(r, h) * dx * dx * dx;
                        s0 += w;
                        for a in 0..3 {
                            s1[a] += w * d[a];
                        }
                    }
                }
            }
            assert!((s0 - 1.0).abs() < 5e-3, "{name}: partition of unity {s0}");
            assert!(
                s1.iter().all(|m| m.abs() < 5e-3),
                "{name}: first moment {s1:?}"
            );
        }
        check::<QuinticSpline>("quintic");
        check::<CubicSpline>("cubic");
        check::<WendlandC2>("wendland");
    }

    #[test]
    fn first_moment_vanishes_on_a_lattice() {
        // Sum of r_ab W_ab over a symmetric lattice is zero; sum of m/rho W approximates 1.
        for kind in ALL {
            let dx = 1.0;
            let h = 2.0 * dx;
            let (mut s0, mut sx, mut sy) = (0.0, 0.0, 0.0);
            let n = 12;
            for i in -n..=n {
                for j in -n..=n {
                    let x = i as f64 * dx + 0.5 * dx * ((j as i64).rem_euclid(2) as f64);
                    let y = j as f64 * dx * 3f64.sqrt() / 2.0;
                    // a particle offset from the lattice origin, so the test is not trivially symmetric
                    let (px, py) = (0.3, 0.2);
                    let r = ((x - px).powi(2) + (y - py).powi(2)).sqrt();
                    let w = kind.w(r, h) * dx * dx * 3f64.sqrt() / 2.0;
                    s0 += w;
                    sx += w * (x - px);
                    sy += w * (y - py);
                }
            }
            assert!((s0 - 1.0).abs() < 2e-3, "{kind:?}: partition of unity {s0}");
            assert!(
                sx.abs() < 2e-3 && sy.abs() < 2e-3,
                "{kind:?}: first moment ({sx}, {sy})"
            );
        }
    }

    #[test]
    fn derivative_matches_finite_difference_and_support_is_compact() {
        for kind in ALL {
            let h = 1.0;
            for k in 1..60 {
                let r = k as f64 * kind.support() / 60.0;
                let e = 1e-6;
                let fd = (kind.w(r + e, h) - kind.w(r - e, h)) / (2.0 * e);
                assert!((fd - kind.dw_dr(r, h)).abs() < 1e-6, "{kind:?} at r={r}");
            }
            assert_eq!(kind.w(kind.support() * h, h), 0.0);
            assert_eq!(kind.w(kind.support() * h * 1.01, h), 0.0);
            assert_eq!(kind.dw_dr(kind.support() * h * 1.01, h), 0.0);
        }
    }

    #[test]
    fn joint_evaluation_matches_the_separate_ones() {
        fn check<K: Kernel>() {
            for k in 0..=130 {
                let q = k as f64 * K::SUPPORT / 120.0;
                let (f, df) = K::f_df(q);
                assert!(
                    (f - K::f(q)).abs() <= 1e-12 * K::f(0.0)
                        && (df - K::df(q)).abs() <= 1e-12 * K::f(0.0),
                    "q = {q}"
                );
            }
        }
        check::<QuinticSpline>();
        check::<CubicSpline>();
        check::<WendlandC2>();
    }
}
