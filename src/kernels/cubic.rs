use super::Kernel;

/// Cubic spline of eq 3.42 (Monaghan and Lattanzio 1985), support 2h.
#[derive(Debug, Clone, Copy, Default)]
pub struct CubicSpline;

impl Kernel for CubicSpline {
    const SUPPORT: f64 = 2.0;
    const SIGMA: f64 = 10.0 / (7.0 * std::f64::consts::PI);
    /// 1/pi (Monaghan 1992)
    const SIGMA_3D: f64 = 1.0 / std::f64::consts::PI;

    #[inline(always)]
    fn f(q: f64) -> f64 {
        if q < 1.0 {
            1.0 - 1.5 * q * q + 0.75 * q * q * q
        } else if q < 2.0 {
            let t = 2.0 - q;
            0.25 * t * t * t
        } else {
            0.0
        }
    }

    #[inline(always)]
    fn df(q: f64) -> f64 {
        if q < 1.0 {
            -3.0 * q + 2.25 * q * q
        } else if q < 2.0 {
            let t = 2.0 - q;
            -0.75 * t * t
        } else {
            0.0
        }
    }
}
