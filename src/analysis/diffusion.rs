//! Diffusion runs (chapter 4): the diffusivity tensor and what the /transport records say
//! against the exact sources.

use super::*;

/// What a diffusion run's /transport records say beyond d*: the comparisons with the exact
/// source (eqs 4.22, 4.24: the records that carry a profile error), the largest of them, D
/// from the growth of the plume's M2 over the second half of the records (eq 5.6), and the
/// change of the total solute from the first record to the last. The run computes its
/// summary from the records it keeps with this, and the replay of a recording from the
/// records it holds: one function, one answer.
#[derive(Debug, Clone)]
pub struct DiffusionRecords {
    pub profile_checks: Vec<crate::data::ProfileCheck>,
    pub max_profile_error: Option<f64>,
    pub moments: Option<crate::data::MomentsFit>,
    pub m0_change: f64,
}

pub fn diffusion_records(
    history: &[crate::data::DiffusionDiagnostics],
    d0: f64,
) -> DiffusionRecords {
    let profile_checks: Vec<crate::data::ProfileCheck> = history
        .iter()
        .filter_map(|d| {
            d.profile_error.map(|e| crate::data::ProfileCheck {
                time: d.time,
                error: e,
            })
        })
        .collect();
    let moments = (|| {
        let end = history.last()?.time;
        let rows: Vec<_> = history
            .iter()
            .filter(|d| d.time >= 0.5 * end)
            .filter_map(|d| d.moments.map(|m| (d.time, m)))
            .collect();
        let t: Vec<f64> = rows.iter().map(|r| r.0).collect();
        let fit = |k: usize| d_from_m2(&t, &rows.iter().map(|r| r.1.m2[k]).collect::<Vec<_>>());
        let (dx, r) = fit(0)?;
        let (dy, _) = fit(1)?;
        Some(crate::data::MomentsFit {
            d: [dx, dy],
            d_star: [dx / d0, dy / d0],
            r,
            from: t[0],
            to: *t.last()?,
        })
    })();
    let m0_change = match (history.first(), history.last()) {
        (Some(a), Some(b)) if a.m0 != 0.0 => (b.m0 - a.m0) / a.m0,
        _ => 0.0,
    };
    DiffusionRecords {
        max_profile_error: profile_checks.iter().map(|c| c.error).reduce(f64::max),
        profile_checks,
        moments,
        m0_change,
    }
}

/// The /transport series of a diffusion run as a DataFrame (one row per record).
pub fn transport_frame(d: &[crate::data::DiffusionDiagnostics]) -> PolarsResult<DataFrame> {
    let col = |f: &dyn Fn(&crate::data::DiffusionDiagnostics) -> f64| {
        d.iter().map(f).collect::<Vec<f64>>()
    };
    let ds =
        |f: &dyn Fn(&crate::data::DStar) -> f64| col(&|x| x.d_star.as_ref().map_or(f64::NAN, f));
    let mut frame = df!(
        "time" => col(&|x| x.time),
        "step" => d.iter().map(|x| x.step).collect::<Vec<u64>>(),
        "tau" => col(&|x| x.tau),
        "m0" => col(&|x| x.m0),
        "d_xx" => ds(&|s| s.xx),
        "d_yy" => ds(&|s| s.yy),
        "d_xy" => ds(&|s| s.xy),
        "d_yx" => ds(&|s| s.yx),
        "profile_error" => col(&|x| x.profile_error.unwrap_or(f64::NAN)),
    )?;
    // a 3D run's five more components (a plane's frame keeps its nine columns)
    if d.iter().any(|x| x.d_star.is_some_and(|s| s.z.is_some())) {
        let zs = |f: &dyn Fn(&crate::data::ZComponents) -> f64| {
            ds(&|s| s.z.as_ref().map_or(f64::NAN, f))
        };
        for (name, v) in [
            ("d_xz", zs(&|z| z.xz)),
            ("d_yz", zs(&|z| z.yz)),
            ("d_zx", zs(&|z| z.zx)),
            ("d_zy", zs(&|z| z.zy)),
            ("d_zz", zs(&|z| z.zz)),
        ] {
            frame.with_column(Column::new(name.into(), v))?;
        }
    }
    Ok(frame)
}

const Z_COLUMNS: [&str; 5] = ["d_xz", "d_yz", "d_zx", "d_zy", "d_zz"];

/// The diffusivity tensor of a recording: its last record in the window, principal values
/// and angle (eqs 2.49-2.50), and how much d* still changed over the window's last
/// `window` seconds.
#[derive(Debug, Clone, Serialize)]
pub struct Diffusivity {
    pub d_star: crate::data::DStar,
    /// d1 >= d2 (>= d3 in 3D).
    pub principal: Vec<f64>,
    /// d1's angle from +x (the plane); the axes in 3D.
    pub theta_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub axes: Option<Vec<[f64; 3]>>,
    pub time: f64,
    pub step: u64,
    /// The run reported convergence (a steady event, or a direct solve that finished).
    pub converged: bool,
    /// Largest change of any component over the last `window` seconds of the records,
    /// relative to the largest diagonal entry (null with fewer than two records).
    pub last_change: Option<f64>,
    pub records: usize,
}

pub fn diffusivity(
    frame: &DataFrame,
    converged: bool,
    window: f64,
) -> PolarsResult<Option<Diffusivity>> {
    let t = values(frame, "time")?;
    let step = frame.column("step")?.u64()?;
    let mut cols = vec![
        values(frame, "d_xx")?,
        values(frame, "d_yy")?,
        values(frame, "d_xy")?,
        values(frame, "d_yx")?,
    ];
    let three_d = frame.column(Z_COLUMNS[0]).is_ok();
    if three_d {
        for name in Z_COLUMNS {
            cols.push(values(frame, name)?);
        }
    }
    let Some(last) = (0..t.len()).rev().find(|&i| cols[0][i].is_finite()) else {
        return Ok(None);
    };
    let d = crate::data::DStar {
        xx: cols[0][last],
        yy: cols[1][last],
        xy: cols[2][last],
        yx: cols[3][last],
        z: three_d.then(|| crate::data::ZComponents {
            xz: cols[4][last],
            yz: cols[5][last],
            zx: cols[6][last],
            zy: cols[7][last],
            zz: cols[8][last],
        }),
    };
    let last_change = (0..last)
        .rev()
        .find(|&i| t[i] <= t[last] - window && cols[0][i].is_finite())
        .or((last > 0).then_some(0))
        .map(|i| {
            cols.iter()
                .map(|c| (c[last] - c[i]).abs())
                .fold(0.0, f64::max)
                / d.scale()
        });
    let frame = d.principal_frame();
    Ok(Some(Diffusivity {
        d_star: d,
        principal: frame.values,
        theta_deg: frame.theta_deg,
        axes: frame.axes,
        time: t[last],
        step: step.get(last).unwrap_or(0),
        converged,
        last_change,
        records: t.len(),
    }))
}
