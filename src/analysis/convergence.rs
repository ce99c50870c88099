//! Convergence with resolution: Richardson extrapolation, least-squares fits and resolution
//! ladders.

use super::*;

/// A limit estimated by Richardson extrapolation from runs at rising resolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Extrapolation {
    pub limit: f64,
    /// The order of convergence used: observed from three runs, or assumed.
    pub order: f64,
    pub observed: bool,
}

/// The limit of f(N) = f_inf + C N^-p from runs at two resolutions (particles across,
/// `n_coarse` < `n_fine`) at an assumed order p.
pub fn richardson_at_order(
    n_coarse: f64,
    f_coarse: f64,
    n_fine: f64,
    f_fine: f64,
    order: f64,
) -> f64 {
    f_fine + (f_fine - f_coarse) / ((n_fine / n_coarse).powf(order) - 1.0)
}

/// Richardson extrapolation of f(N) = f_inf + C N^-p from three runs at rising resolutions
/// `n` (particles across; the ratios need not be equal). The order p is the one the three
/// values imply when their differences keep one sign and shrink (solved by bisection in
/// [0.5, 6]); otherwise `assumed` is used with the two finest runs.
pub fn richardson(n: [f64; 3], f: [f64; 3], assumed: f64) -> Extrapolation {
    let (d1, d2) = (f[1] - f[0], f[2] - f[1]);
    // d1/d2 = (N0^-p - N1^-p) / (N1^-p - N2^-p), which rises with p
    let ratio = |p: f64| (n[0].powf(-p) - n[1].powf(-p)) / (n[1].powf(-p) - n[2].powf(-p));
    let target = d1 / d2;
    let (mut lo, mut hi) = (0.5, 6.0);
    let observed = d1 != 0.0
        && d2 != 0.0
        && target > 0.0
        && target.is_finite()
        && ratio(lo) < target
        && target < ratio(hi);
    let order = if observed {
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if ratio(mid) < target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    } else {
        assumed
    };
    Extrapolation {
        limit: richardson_at_order(n[1], f[1], n[2], f[2], order),
        order,
        observed,
    }
}

/// Least-squares slope and correlation coefficient of y against x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64)> {
    let n = x.len();
    if n < 2 || y.len() != n {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx).powi(2)).sum();
    let syy: f64 = y.iter().map(|v| (v - my).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let r = if syy > 0.0 {
        sxy / (sxx * syy).sqrt()
    } else {
        1.0
    };
    Some((slope, my - slope * mx, r))
}

/// Safety factor of a ladder's error estimate (Roache 1998: 3 for a cautious estimate; the
/// 1.25 he allows for three grids with an observed order put d* of the sample picture's
/// estimate at half its error).
pub const LADDER_SAFETY: f64 = 3.0;

/// One rung of a resolution ladder: particles across the scene's resolution length and the
/// results there, named as `run --json` names them (nested keys joined by dots).
#[derive(Debug, Clone, Serialize)]
pub struct LadderRung {
    pub across: f64,
    pub dx: f64,
    pub particles: usize,
    pub wall_seconds: f64,
    pub values: std::collections::BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<String>,
}

/// A result extrapolated from the three finest rungs, with its error estimate.
#[derive(Debug, Clone, Serialize)]
pub struct LadderEstimate {
    pub limit: f64,
    /// Estimated |limit - exact|: 3 |limit - finest| with an observed order (Roache's grid
    /// convergence index with his cautious safety factor: pixel media converge unevenly while the
    /// spacing passes the pixel size), 3 max(|f1 - f0|, |f2 - f1|) / (q^2 - 1) at the assumed
    /// order 2 when the rungs do not converge monotonically.
    pub error: f64,
    /// `error` over the scale of the result (for a tensor entry, its largest diagonal entry).
    pub relative_error: f64,
    pub order: f64,
    pub observed: bool,
    /// The three finest values change in one direction and by less each time.
    pub monotone: bool,
    pub finest: f64,
}

/// Extrapolation of every result of a ladder and whether all of them meet `target` (relative).
#[derive(Debug, Clone, Serialize)]
pub struct LadderResult {
    pub target: f64,
    pub estimates: std::collections::BTreeMap<String, LadderEstimate>,
    pub met: bool,
    pub notes: Vec<String>,
}

/// The scale a result's error is judged against: a tensor entry's largest diagonal entry (an
/// off-diagonal entry of a symmetric array is zero), else the value itself.
fn ladder_scale(name: &str, values: &std::collections::BTreeMap<String, f64>) -> f64 {
    match name.rsplit_once('.') {
        Some((tensor, _)) if values.contains_key(&format!("{tensor}.xx")) => {
            values[&format!("{tensor}.xx")].abs().max(
                values
                    .get(&format!("{tensor}.yy"))
                    .copied()
                    .unwrap_or(0.0)
                    .abs(),
            )
        }
        _ => values[name].abs(),
    }
}

/// Richardson extrapolation of each result over the three finest rungs (rungs in rising
/// resolution), the error estimate, and plain notes where the ladder does not converge
/// monotonically or the estimate stays above the target.
pub fn extrapolate_ladder(rungs: &[LadderRung], target: f64) -> LadderResult {
    let mut estimates = std::collections::BTreeMap::new();
    let mut notes = vec![];
    if rungs.len() < 3 {
        notes.push(format!(
            "{} rungs: three are needed to fit an order of convergence",
            rungs.len()
        ));
        return LadderResult {
            target,
            estimates,
            met: false,
            notes,
        };
    }
    let last = &rungs[rungs.len() - 3..];
    let n = [last[0].across, last[1].across, last[2].across];
    for name in last[2].values.keys() {
        let Some(f) = last
            .iter()
            .map(|r| r.values.get(name).copied())
            .collect::<Option<Vec<f64>>>()
        else {
            continue;
        };
        let f = [f[0], f[1], f[2]];
        let scale = ladder_scale(name, &last[2].values);
        if !(scale > 0.0) || f.iter().any(|v| !v.is_finite()) {
            continue;
        }
        let e = richardson(n, f, 2.0);
        let (d1, d2) = (f[1] - f[0], f[2] - f[1]);
        let monotone = d1 * d2 > 0.0 && d2.abs() < d1.abs();
        // differences below a part in 10^9 of the scale are converged to round-off
        let settled = (d1.abs().max(d2.abs())) <= 1e-9 * scale;
        let error = if settled {
            d2.abs()
        } else if e.observed && monotone {
            LADDER_SAFETY * (e.limit - f[2]).abs()
        } else {
            LADDER_SAFETY * d1.abs().max(d2.abs()) / ((n[2] / n[1]).powi(2) - 1.0)
        };
        let limit = if settled { f[2] } else { e.limit };
        let est = LadderEstimate {
            limit,
            error,
            relative_error: error / scale,
            order: e.order,
            observed: e.observed,
            monotone: monotone || settled,
            finest: f[2],
        };
        if !est.monotone {
            notes.push(format!("{name}: the three finest rungs do not converge monotonically ({:.6e}, {:.6e}, {:.6e}): the error estimate takes the larger step at order 2 with a safety factor of {LADDER_SAFETY}", f[0], f[1], f[2]));
        }
        estimates.insert(name.clone(), est);
    }
    let worst = estimates
        .iter()
        .max_by(|a, b| a.1.relative_error.total_cmp(&b.1.relative_error));
    let met = !estimates.is_empty() && estimates.values().all(|e| e.relative_error <= target);
    if let (false, Some((name, e))) = (met, worst) {
        notes.push(format!(
            "the estimated error stays above the target: {name} {:.2}% > {:.2}%",
            100.0 * e.relative_error,
            100.0 * target
        ));
    }
    LadderResult {
        target,
        estimates,
        met,
        notes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_fit_of_a_straight_line() {
        let (s, c, r) = linear_fit(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]).unwrap();
        assert!((s - 2.0).abs() < 1e-15 && (c - 1.0).abs() < 1e-15 && (r - 1.0).abs() < 1e-15);
    }

    #[test]
    fn richardson_recovers_the_limit_and_order_at_unequal_ratios() {
        // f = 1 + 0.3 N^-2 at N = 10, 14, 20 (ratios 1.4 and 1.43)
        let n = [10.0, 14.0, 20.0];
        let f = n.map(|x: f64| 1.0 + 0.3 * x.powi(-2));
        let e = richardson(n, f, 1.0);
        assert!(e.observed && (e.order - 2.0).abs() < 1e-9, "{e:?}");
        assert!((e.limit - 1.0).abs() < 1e-12, "{e:?}");
        // and at order 1.3 with equal ratios
        let n = [10.0, 20.0, 40.0];
        let f = n.map(|x: f64| 2.0 - 0.7 * x.powf(-1.3));
        let e = richardson(n, f, 2.0);
        assert!(
            e.observed && (e.order - 1.3).abs() < 1e-9 && (e.limit - 2.0).abs() < 1e-12,
            "{e:?}"
        );
    }

    #[test]
    fn richardson_falls_back_to_the_assumed_order_when_differences_do_not_shrink() {
        // non-monotone: the two finest at order 2
        let e = richardson([10.0, 20.0, 40.0], [1.0, 1.2, 1.1], 2.0);
        assert!(!e.observed && e.order == 2.0);
        assert!((e.limit - (1.1 - 0.1 / 3.0)).abs() < 1e-12, "{e:?}");
        // growing differences
        assert!(!richardson([10.0, 20.0, 40.0], [1.0, 1.1, 1.4], 2.0).observed);
    }
}
