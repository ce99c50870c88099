use super::Kernel;

/// Wendland C2 kernel in 2D, support 2h: f(q) = (1 - q/2)^4 (2q + 1).
#[derive(Debug, Clone, Copy, Default)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    const SUPPORT: f64 = 2.0;
    const SIGMA: f64 = 7.0 / (4.0 * std::f64::consts::PI);
    /// 21/(16 pi) (Wendland 1995, support 2h)
    const SIGMA_3D: f64 = 21.0 / (16.0 * std::f64::consts::PI);

    #[inline(always)]
    fn f(q: f64) -> f64 {
        let t = (1.0 - 0.5 * q).max(0.0);
        let t2 = t * t;
        t2 * t2 * (2.0 * q + 1.0)
    }

    #[inline(always)]
    fn df(q: f64) -> f64 {
        // d/dq [(1-q/2)^4 (2q+1)] = -5 q (1 - q/2)^3
        let t = (1.0 - 0.5 * q).max(0.0);
        -5.0 * q * t * t * t
    }
}
