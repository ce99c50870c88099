use super::Kernel;

/// Quintic spline of eq 3.44 (Schoenberg 1946), support 3h.
#[derive(Debug, Clone, Copy, Default)]
pub struct QuinticSpline;

impl Kernel for QuinticSpline {
    const SUPPORT: f64 = 3.0;
    const SIGMA: f64 = 7.0 / (478.0 * std::f64::consts::PI);
    /// 1/(120 pi) (Morris, Fox and Zhu 1997)
    const SIGMA_3D: f64 = 1.0 / (120.0 * std::f64::consts::PI);

    #[inline(always)]
    fn f(q: f64) -> f64 {
        Self::f_df(q).0
    }

    #[inline(always)]
    fn df(q: f64) -> f64 {
        Self::f_df(q).1
    }

    /// Both from the same fourth powers (the unused half is dropped by the compiler).
    #[inline(always)]
    fn f_df(q: f64) -> (f64, f64) {
        let a = (3.0 - q).max(0.0);
        let b = (2.0 - q).max(0.0);
        let c = (1.0 - q).max(0.0);
        let p4 = |x: f64| {
            let x2 = x * x;
            x2 * x2
        };
        let (a4, b4, c4) = (p4(a), p4(b), p4(c));
        (
            a4 * a - 6.0 * b4 * b + 15.0 * c4 * c,
            -5.0 * (a4 - 6.0 * b4 + 15.0 * c4),
        )
    }
}
