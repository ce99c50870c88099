//! Offline analysis: pure functions from recorded messages to polars DataFrames, and from
//! DataFrames to results. Nothing here reads files or knows the solver.

use crate::data::Diagnostics;
use crate::data::TracerRecord;
use crate::data::{
    Directional, FlowSetup, ParticleCounts, ParticleKind, ParticlesMsg, PlumeScales, PlumeSetup,
    Porosity, RunSummary,
};
use crate::exact::{channel_profile_error, Channel};
use polars::prelude::*;
use serde::Serialize;

/// The /diagnostics series as a DataFrame (one row per record).
pub fn diagnostics_frame(d: &[Diagnostics]) -> PolarsResult<DataFrame> {
    let col = |f: &dyn Fn(&Diagnostics) -> f64| d.iter().map(f).collect::<Vec<f64>>();
    df!(
        "time" => col(&|x| x.time),
        "step" => d.iter().map(|x| x.step).collect::<Vec<u64>>(),
        "tau" => col(&|x| x.tau),
        "v_x" => col(&|x| x.darcy_velocity[0]),
        "v_y" => col(&|x| x.darcy_velocity[1]),
        "u_max" => col(&|x| x.u_max),
        "drag_dimensionless" => col(&|x| x.drag_dimensionless.unwrap_or(f64::NAN)),
        "reynolds" => col(&|x| x.reynolds),
        "mach" => col(&|x| x.mach),
        "max_density_deviation" => col(&|x| x.max_density_deviation),
        "kinetic_energy" => col(&|x| x.kinetic_energy),
        "mass" => col(&|x| x.mass),
        "porosity_represented" => col(&|x| x.porosity_represented),
        "velocity_noise" => col(&|x| x.velocity_noise),
        "min_separation" => col(&|x| x.min_separation),
    )
}

/// Tracer moments over time (eqs 5.2-5.5, 5.16) in the directions L (along the drive) and T
/// (L turned by +90 degrees), one row per /tracers record. Time is also given since tagging
/// (`t_rel`).
pub fn moments_frame(tracers: &[TracerRecord]) -> PolarsResult<DataFrame> {
    let m: Vec<_> = tracers.iter().map(|r| &r.moments).collect();
    df!(
        "time" => tracers.iter().map(|r| r.time).collect::<Vec<f64>>(),
        "t_rel" => tracers.iter().map(|r| r.time - r.tag_time).collect::<Vec<f64>>(),
        "count" => m.iter().map(|x| x.count as u64).collect::<Vec<u64>>(),
        "m0" => m.iter().map(|x| x.m0).collect::<Vec<f64>>(),
        "m1_L" => m.iter().map(|x| x.m1[0]).collect::<Vec<f64>>(),
        "m1_T" => m.iter().map(|x| x.m1[1]).collect::<Vec<f64>>(),
        "m2_L" => m.iter().map(|x| x.m2[0]).collect::<Vec<f64>>(),
        "m2_T" => m.iter().map(|x| x.m2[1]).collect::<Vec<f64>>(),
        "tortuosity" => m.iter().map(|x| x.tortuosity.unwrap_or(f64::NAN)).collect::<Vec<f64>>(),
        // growth of the spread since the first record (tagging): 2 D t for Fickian spreading
        "dm2_L" => m.iter().map(|x| x.m2[0] - m.first().map_or(0.0, |f| f.m2[0])).collect::<Vec<f64>>(),
        "dm2_T" => m.iter().map(|x| x.m2[1] - m.first().map_or(0.0, |f| f.m2[1])).collect::<Vec<f64>>(),
    )
}

/// Rows with `from <= time <= to`.
pub fn window(df: &DataFrame, from: Option<f64>, to: Option<f64>) -> PolarsResult<DataFrame> {
    let t = df.column("time")?.f64()?;
    let mask: BooleanChunked = t
        .iter()
        .map(|v| v.map(|v| from.is_none_or(|f| v >= f) && to.is_none_or(|e| v <= e)))
        .collect();
    df.filter(&mask)
}

/// A column as a plain vector.
pub fn values(df: &DataFrame, name: &str) -> PolarsResult<Vec<f64>> {
    Ok(df
        .column(name)?
        .f64()?
        .iter()
        .map(|v| v.unwrap_or(f64::NAN))
        .collect())
}

/// Flow results from the diagnostics, the same numbers `run --json` prints: the final record,
/// with steady state found by the same test as the live run.
pub fn flow(
    diag: &[Diagnostics],
    scene: &FlowSetup,
    particles: (usize, usize),
    profile_error: Option<f64>,
    steady_at: Option<f64>,
) -> Option<RunSummary> {
    let e = scene.drive_direction();
    // the run's own word (its `steady` event: the steady solve has one record, the explicit
    // run declares it by this same test), else the test over the records
    let within = |t: f64| {
        diag.first().is_some_and(|f| t >= f.time) && diag.last().is_some_and(|l| t <= l.time)
    };
    let steady_time = steady_at.filter(|&t| within(t)).or_else(|| {
        scene.steady_tol.and_then(|tol| {
            (1..=diag.len())
                .find(|&n| is_steady(&diag[..n], e, scene.steady_window, tol))
                .map(|n| diag[n - 1].time)
        })
    });
    let mut s = flow_summary(
        scene,
        particles,
        flow_record(diag, steady_time)?,
        steady_time,
        profile_error,
    );
    (s.steps, s.time) = (diag.last()?.step, diag.last()?.time);
    add_plume_results(&mut s, diag, scene);
    Some(s)
}

/// When the run declared its flow steady: the time of its recorded `steady` event.
pub fn steady_event(events: &[crate::data::EventMsg]) -> Option<f64> {
    events
        .iter()
        .find(|e| e.kind == crate::data::EventKind::Steady)
        .map(|e| e.time)
}

/// The diagnostics record the flow results belong to: the one at which steady state was
/// declared, else the last. A tracer or dispersion run goes on after steady state (the flow
/// frozen or still stepping), and its later records describe the tracer phase, not the steady
/// flow the run announced.
pub fn flow_record(diag: &[Diagnostics], steady_time: Option<f64>) -> Option<&Diagnostics> {
    match steady_time {
        Some(t) => diag.iter().rev().find(|d| d.time <= t).or(diag.last()),
        None => diag.last(),
    }
}

/// g for the hydraulic gradient i = F / g (eq 3.59).
pub const G: f64 = 9.81;

/// Relative change of the Darcy velocity along `e` over the trailing window below `tol`.
pub fn is_steady(history: &[Diagnostics], e: [f64; 2], window: f64, tol: f64) -> bool {
    let along = |d: &Diagnostics| d.darcy_velocity[0] * e[0] + d.darcy_velocity[1] * e[1];
    let Some(last) = history.last() else {
        return false;
    };
    let (t, v) = (last.time, along(last));
    if t < window || v == 0.0 {
        return false;
    }
    // every record of the trailing window (back to the latest one at least a window older)
    // within tol of the last: comparing the two ends alone passes an oscillating transient
    // where it crosses its own earlier value (the square lattice at 60 across stopped on an
    // undershoot 1% below its plateau that way)
    let Some(start) = history.iter().rposition(|d| d.time <= t - window) else {
        return false;
    };
    history[start..]
        .iter()
        .all(|d| ((v - along(d)) / v).abs() < tol)
}

/// The final flow results from the last diagnostics record: shared by `run` and by the replay
/// (`analyze flow`), so the two agree by construction.
pub fn flow_summary(
    s: &FlowSetup,
    particles: (usize, usize),
    d: &Diagnostics,
    steady_time: Option<f64>,
    profile_error: Option<f64>,
) -> RunSummary {
    let e = s.drive_direction();
    let v_along = d.darcy_velocity[0] * e[0] + d.darcy_velocity[1] * e[1];
    let f = s.force[0].hypot(s.force[1]);
    let permeability = (f > 0.0).then(|| s.nu * v_along / f);
    let hydraulic_conductivity = permeability.map(|k| k * G / s.nu);
    let darcy_check_error = match (permeability, d.drag_dimensionless) {
        (Some(k), Some(fd)) => {
            let a = s.cell_area;
            Some((s.inclusions as f64 * k * fd - a) / a)
        }
        _ => None,
    };
    RunSummary {
        scene: s.name.clone(),
        particles: ParticleCounts {
            fluid: particles.0,
            boundary: particles.1,
        },
        steps: d.step,
        time: d.time,
        wall_seconds: f64::NAN,
        darcy_velocity: d.darcy_velocity,
        u_max: d.u_max,
        permeability,
        hydraulic_conductivity,
        drag_dimensionless: d.drag_dimensionless,
        reynolds: d.reynolds,
        mach: d.mach,
        max_density_deviation: d.max_density_deviation,
        velocity_noise: d.velocity_noise,
        min_separation: d.min_separation,
        porosity: Porosity {
            nominal: s.nominal_porosity,
            represented: d.porosity_represented,
        },
        darcy_check_error,
        steady: steady_time.is_some(),
        steady_time,
        profile_error,
        sound_speed: s.sound_speed,
        sound_speed_source: s.sound_speed_source,
        dx: s.dx,
        h: s.h,
        kernel: s.kernel.clone(),
        d_l: None,
        d_t: None,
        seepage_velocity: None,
        tortuosity: None,
        effective_porosity: None,
        plume_m0: None,
        plume_scales: None,
        dispersion_tensor: None,
        cell_problem: None,
        permeability_tensor: None,
        medium: s.medium.clone(),
        notes: Vec::new(),
        recording: None,
    }
}

/// D_L, D_T, v_s and M0 of a dispersion run (same function for the run and the replay).
pub fn add_plume_results(s: &mut RunSummary, history: &[Diagnostics], setup: &FlowSetup) {
    if let Some((d, v)) = plume_results(history, setup.drive_direction()) {
        s.d_l = Some(d.d_l);
        s.d_t = measured_d_t(&d, setup.plume.as_ref());
        s.seepage_velocity = Some(v.seepage_velocity.clone());
        s.plume_m0 = Some(d.m0);
        if let Some(p) = setup.plume {
            s.plume_scales = plume_scales(&d, &v, &p);
            s.notes.extend(dispersion_notes(&d, Some(&p)));
        }
    }
}

/// Pe, D/d0 and the dispersivity of a plume; none while it has not moved down the drive.
pub fn plume_scales(d: &Dispersion, v: &Seepage, p: &PlumeSetup) -> Option<PlumeScales> {
    let v_s = v.seepage_velocity.l;
    if !(v_s > 0.0 && v_s.is_finite()) {
        return None;
    }
    Some(PlumeScales {
        peclet: v_s * p.peclet_length / p.d0,
        peclet_length: p.peclet_length,
        d_l_over_d0: d.d_l / p.d0,
        d_t_over_d0: measured_d_t(d, Some(p)).map(|d_t| d_t / p.d0),
        dispersivity: d.d_l / v_s,
    })
}

/// D_T where the source can measure it: not for a slab, which is uniform across the flow.
pub fn measured_d_t(d: &Dispersion, plume: Option<&PlumeSetup>) -> Option<f64> {
    (!plume.is_some_and(|p| p.problem == crate::data::TransportProblem::Slab)).then_some(d.d_t)
}

/// Why a dispersion result cannot be taken at face value, in words (none when it can): a
/// negative coefficient (M2 shrinking over the window: too short a window, or a plume or
/// tracers that have not yet sampled the cell), or D_T of a slab source, which is uniform across
/// the flow and so has no transverse spread to measure.
pub fn dispersion_notes(d: &Dispersion, plume: Option<&PlumeSetup>) -> Vec<String> {
    let mut notes = Vec::new();
    let slab = plume.is_some_and(|p| p.problem == crate::data::TransportProblem::Slab);
    let window = format!("the window {:.4} to {:.4} s", d.from, d.to);
    if d.d_l < 0.0 {
        notes.push(format!("D_L is negative, which is not physical: M2_L shrank over {window}; it is too short, or the spread has not yet sampled the cell (widen it with --from / --to)"));
    }
    if slab {
        notes.push("D_T is not measured by a slab source: the source is uniform across the flow, so M2_T holds the cell's own spread; use transport.problem = \"disk\" for D_T".to_string());
    } else if d.d_t < 0.0 {
        notes.push(format!("D_T is negative, which is not physical: M2_T shrank over {window}; it is too short, or the spread has not yet sampled the cell (widen it with --from / --to)"));
    }
    notes
}

/// The channel profile error (eqs 3.64, 3.66) of a recorded particle snapshot, if it was taken
/// at `time` (the time of the diagnostics record it belongs to).
pub fn snapshot_profile_error(p: &ParticlesMsg, channel: Channel, time: f64) -> Option<f64> {
    if (p.time - time).abs() > 1e-12 * time.abs().max(1.0) {
        return None;
    }
    let fluid: Vec<usize> = (0..p.id.len())
        .filter(|&i| ParticleKind::from_code(p.kind[i]) != Some(ParticleKind::Boundary))
        .collect();
    let y: Vec<f64> = fluid.iter().map(|&i| p.y[i]).collect();
    let u: Vec<f64> = fluid.iter().map(|&i| p.vx[i]).collect();
    Some(channel_profile_error(channel, p.time, &y, &u))
}

/// The force per unit length that the fluid exerts on one cylinder, from the stress of a
/// recorded snapshot on a circle of radius `contour` around the cylinder's centre, and the
/// momentum balance of the fluid annulus between that circle and the wall (`cylinder` is its
/// radius): F = integral of (-p I + mu (grad u + grad u^T)) . n dl + rho0 f pi (contour^2 -
/// cylinder^2), with f the driving force per unit mass. The circle lies in the fluid, at least
/// `reach` from every wall, so p and grad u are smooth there; they come from a linear weighted
/// least-squares fit of the fluid particles within `reach` of each of `points` points on the
/// circle (periodic images included). The background pressure integrates to zero. This is a
/// measurement of the computed pressure and velocity fields, independent of the boundary
/// particles' forces that the recorded drag sums.
pub fn drag_from_stress(
    p: &ParticlesMsg,
    centre: [f64; 2],
    cylinder: f64,
    contour: f64,
    reach: f64,
    points: usize,
    rho0: f64,
    nu: f64,
    force: [f64; 2],
) -> Option<[f64; 2]> {
    let fluid: Vec<usize> = (0..p.id.len())
        .filter(|&i| ParticleKind::from_code(p.kind[i]) == Some(ParticleKind::Fluid))
        .collect();
    let mu = rho0 * nu;
    let image = |d: f64, l: f64| d - l * (d / l).round();
    let dl = 2.0 * std::f64::consts::PI * contour / points as f64;
    let mut total = [0.0; 2];
    for j in 0..points {
        let theta = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / points as f64;
        let n = [theta.cos(), theta.sin()];
        let x0 = [centre[0] + contour * n[0], centre[1] + contour * n[1]];
        // weighted linear fits a + b dx + c dy of p, vx, vy (weights (1 - r/reach)^4 (1 + 4 r/reach))
        let mut m = nalgebra::Matrix3::<f64>::zeros();
        let mut rhs = nalgebra::Matrix3::<f64>::zeros();
        for &i in &fluid {
            let (dx, dy) = (image(p.x[i] - x0[0], p.lx), image(p.y[i] - x0[1], p.ly));
            let q = dx.hypot(dy) / reach;
            if q >= 1.0 {
                continue;
            }
            let w = (1.0 - q).powi(4) * (1.0 + 4.0 * q);
            let b = nalgebra::Vector3::new(1.0, dx / reach, dy / reach);
            m += w * b * b.transpose();
            rhs += w * b * nalgebra::RowVector3::new(p.pressure[i], p.vx[i], p.vy[i]);
        }
        let c = m.cholesky()?.solve(&rhs);
        let pressure = c[(0, 0)];
        // gradient entries g[a][b] = d u_a / d x_b
        let g = [
            [c[(1, 1)] / reach, c[(2, 1)] / reach],
            [c[(1, 2)] / reach, c[(2, 2)] / reach],
        ];
        for a in 0..2 {
            let viscous = (0..2).map(|b| mu * (g[a][b] + g[b][a]) * n[b]).sum::<f64>();
            total[a] += (-pressure * n[a] + viscous) * dl;
        }
    }
    let annulus = std::f64::consts::PI * (contour * contour - cylinder * cylinder);
    Some([
        total[0] + rho0 * force[0] * annulus,
        total[1] + rho0 * force[1] * annulus,
    ])
}

#[derive(Debug, Clone, Serialize)]
pub struct Tortuosity {
    /// eq 5.16 at the last record of the window
    pub tortuosity: f64,
    pub time: f64,
    pub tracers: u64,
}

pub fn tortuosity(mom: &DataFrame) -> PolarsResult<Option<Tortuosity>> {
    let t = values(mom, "time")?;
    let tau = values(mom, "tortuosity")?;
    let n = mom
        .column("count")?
        .u64()?
        .iter()
        .last()
        .flatten()
        .unwrap_or(0);
    Ok(t.iter()
        .zip(&tau)
        .rev()
        .find(|(_, v)| v.is_finite())
        .map(|(&time, &tortuosity)| Tortuosity {
            tortuosity,
            time,
            tracers: n,
        }))
}

#[derive(Debug, Clone, Serialize)]
pub struct Seepage {
    /// v_s = dM1/dt by least squares over the window (eq 5.4), m/s
    pub seepage_velocity: Directional,
    /// mean Darcy velocity over the window along L and T (eqs 3.62-3.63), m/s
    pub darcy_velocity: Directional,
    /// n_eff = v / v_s along L (eq 5.17)
    pub effective_porosity: f64,
    pub from: f64,
    pub to: f64,
}

pub fn seepage(mom: &DataFrame, diag: &DataFrame, e: [f64; 2]) -> PolarsResult<Option<Seepage>> {
    let t = values(mom, "time")?;
    if t.len() < 2 {
        return Ok(None);
    }
    let (Some((vl, _, _)), Some((vt, _, _))) = (
        linear_fit(&t, &values(mom, "m1_L")?),
        linear_fit(&t, &values(mom, "m1_T")?),
    ) else {
        return Ok(None);
    };
    let (from, to) = (t[0], t[t.len() - 1]);
    let d = window(diag, Some(from), Some(to))?;
    let (vx, vy) = (values(&d, "v_x")?, values(&d, "v_y")?);
    let n = vx.len().max(1) as f64;
    let (mx, my) = (vx.iter().sum::<f64>() / n, vy.iter().sum::<f64>() / n);
    let darcy = Directional {
        l: mx * e[0] + my * e[1],
        t: -mx * e[1] + my * e[0],
    };
    Ok(Some(Seepage {
        effective_porosity: darcy.l / vl,
        seepage_velocity: Directional { l: vl, t: vt },
        darcy_velocity: darcy,
        from,
        to,
    }))
}

/// The dispersion (or diffusion) coefficient of eq 5.6, D = (1/2) dM2/dt, as half the
/// least-squares slope of M2 against t over the records given, with the correlation
/// coefficient of the fit. The one estimator of eq 5.6 for tracers, plumes and diffusing
/// sources: it uses every record of the window, where an end-point difference rests on two and
/// follows the oscillation of M2 as the plume samples the cell.
pub fn d_from_m2(t: &[f64], m2: &[f64]) -> Option<(f64, f64)> {
    linear_fit(t, m2).map(|(slope, _, r)| (0.5 * slope, r))
}

#[derive(Debug, Clone, Serialize)]
pub struct Dispersion {
    /// D = (1/2) dM2/dt over the window (eq 5.6, [`d_from_m2`]), m^2/s
    #[serde(rename = "D_L")]
    pub d_l: f64,
    #[serde(rename = "D_T")]
    pub d_t: f64,
    /// eq 5.18 on the growth of the spread: the log-log slope of M2_L(t) - M2_L(t_tag) against
    /// t - t_tag over the window (1 Fickian, 2 ballistic), and its correlation coefficient
    pub slope: f64,
    pub r: f64,
    #[serde(rename = "slope_T")]
    pub slope_t: f64,
    #[serde(rename = "r_T")]
    pub r_t: f64,
    /// eq 5.18 on M2_L itself, which includes the spread of the tracers at tagging
    pub slope_m2: f64,
    pub r_m2: f64,
    pub m0: f64,
    pub from: f64,
    pub to: f64,
    /// [`dispersion_notes`]: why a coefficient cannot be taken at face value
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

pub fn dispersion(mom: &DataFrame) -> PolarsResult<Option<Dispersion>> {
    let t = values(mom, "time")?;
    let tr = values(mom, "t_rel")?;
    let (ml, mt) = (values(mom, "m2_L")?, values(mom, "m2_T")?);
    let n = t.len();
    if n < 2 {
        return Ok(None);
    }
    let loglog = |m: &[f64]| {
        let (x, y): (Vec<f64>, Vec<f64>) = tr
            .iter()
            .zip(m)
            .filter(|(a, b)| **a > 0.0 && **b > 0.0)
            .map(|(a, b)| (a.ln(), b.ln()))
            .unzip();
        linear_fit(&x, &y)
            .map(|(s, _, r)| (s, r))
            .unwrap_or((f64::NAN, f64::NAN))
    };
    let (slope, r) = loglog(&values(mom, "dm2_L")?);
    let (slope_t, r_t) = loglog(&values(mom, "dm2_T")?);
    let (slope_m2, r_m2) = loglog(&ml);
    let (Some((d_l, _)), Some((d_t, _))) = (d_from_m2(&t, &ml), d_from_m2(&t, &mt)) else {
        return Ok(None);
    };
    Ok(Some(Dispersion {
        d_l,
        d_t,
        slope,
        r,
        slope_t,
        r_t,
        slope_m2,
        r_m2,
        m0: values(mom, "m0")?[n - 1],
        from: t[0],
        to: t[n - 1],
        notes: Vec::new(),
    }))
}

/// D_L and D_T over one window of time since release or tagging (eq 5.6 on that window).
#[derive(Debug, Clone, Serialize)]
pub struct RunningWindow {
    /// s since release (or tagging)
    pub from: f64,
    pub to: f64,
    #[serde(rename = "D_L")]
    pub d_l: f64,
    #[serde(rename = "D_T")]
    pub d_t: f64,
}

/// The running coefficient: eq 5.6 over `n` consecutive equal windows of the time since
/// release (or tagging), each with at least three records.
pub fn running_dispersion(mom: &DataFrame, n: usize) -> PolarsResult<Vec<RunningWindow>> {
    let (t, tr) = (values(mom, "time")?, values(mom, "t_rel")?);
    let (ml, mt) = (values(mom, "m2_L")?, values(mom, "m2_T")?);
    let Some(&end) = tr.last() else {
        return Ok(vec![]);
    };
    let n = n.max(1);
    let mut out = vec![];
    for k in 0..n {
        let (a, b) = (end * k as f64 / n as f64, end * (k + 1) as f64 / n as f64);
        let idx: Vec<usize> = (0..t.len()).filter(|&i| tr[i] >= a && tr[i] <= b).collect();
        if idx.len() < 3 {
            continue;
        }
        let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        let tt = pick(&t);
        if let (Some((d_l, _)), Some((d_t, _))) =
            (d_from_m2(&tt, &pick(&ml)), d_from_m2(&tt, &pick(&mt)))
        {
            out.push(RunningWindow {
                from: a,
                to: b,
                d_l,
                d_t,
            });
        }
    }
    Ok(out)
}

/// How the running D_L approaches its long-time value.
#[derive(Debug, Clone, Serialize)]
pub struct Approach {
    /// (max - min) / mean of D_L over the last three windows
    pub last_change: f64,
    /// `last_change` below the tolerance over three windows at least
    pub levelled_off: bool,
    /// windows with enough records
    pub windows: usize,
    /// The cell problem's long-time D_L, m^2/s, when the recording carries it
    #[serde(rename = "D_L_cell", skip_serializing_if = "Option::is_none")]
    pub d_l_cell: Option<f64>,
    /// The last window's D_L over the cell problem's
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_over_cell: Option<f64>,
}

/// Whether the running coefficient has levelled off (its last three windows within `tol` of
/// one another), and where its last window stands against the cell problem's value.
pub fn approach(running: &[RunningWindow], d_l_cell: Option<f64>, tol: f64) -> Option<Approach> {
    let last = running.last()?;
    let tail = &running[running.len().saturating_sub(3)..];
    let (lo, hi) = tail
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), w| {
            (a.min(w.d_l), b.max(w.d_l))
        });
    let mean = tail.iter().map(|w| w.d_l).sum::<f64>() / tail.len() as f64;
    let last_change = (hi - lo) / mean.abs().max(1e-300);
    Some(Approach {
        last_change,
        levelled_off: tail.len() == 3 && last_change < tol,
        windows: running.len(),
        d_l_cell,
        last_over_cell: d_l_cell.map(|c| last.d_l / c),
    })
}

/// What the approach says in words, for the notes.
pub fn approach_note(a: &Approach, tol: f64) -> String {
    let cell = a.last_over_cell.map_or(String::new(), |r| {
        format!(
            "; its last window is {:+.2}% from the cell problem's long-time value",
            100.0 * (r - 1.0)
        )
    });
    if a.windows < 3 {
        format!("the running D_L cannot be judged: {} window(s) hold three records or more (need 3; record more often, or lower --windows){cell}", a.windows)
    } else if a.levelled_off {
        format!("the running D_L has levelled off: its last three windows agree within {:.2}% (tolerance {:.0}%){cell}", 100.0 * a.last_change, 100.0 * tol)
    } else {
        format!("the running D_L has NOT levelled off: its last three windows differ by {:.2}% (tolerance {:.0}%), so D_L is not yet the long-time coefficient: run the plume longer{cell}", 100.0 * a.last_change, 100.0 * tol)
    }
}

/// How evenly the fluid particles (carriers) of a snapshot are spread: the nearest-neighbour
/// distance of each over the lattice spacing, and the share of carriers standing still (in
/// the wall layer of a frozen flow, where the velocity is zero).
#[derive(Debug, Clone, Serialize)]
pub struct CarrierSpacing {
    pub time: f64,
    pub step: u64,
    pub carriers: usize,
    /// mean, 1st and 5th percentile of the nearest-neighbour distance over dx
    pub mean: f64,
    pub p01: f64,
    pub p05: f64,
    /// share of carriers closer than dx / 2 to another
    pub below_half: f64,
    /// share of carriers with |u| below 1e-6 of the largest speed
    pub still: f64,
}

pub fn carrier_spacing(p: &ParticlesMsg, dx: f64) -> CarrierSpacing {
    use rayon::prelude::*;
    let fluid: Vec<usize> = (0..p.x.len())
        .filter(|&i| p.kind[i] != crate::data::ParticleKind::Boundary.code())
        .collect();
    let (lx, ly) = (p.lx, p.ly);
    let mut nn: Vec<f64> = fluid
        .par_iter()
        .map(|&a| {
            fluid
                .iter()
                .filter(|&&b| b != a)
                .fold(f64::INFINITY, |m, &b| {
                    let (mut dx_, mut dy_) = (p.x[a] - p.x[b], p.y[a] - p.y[b]);
                    dx_ -= lx * (dx_ / lx).round();
                    dy_ -= ly * (dy_ / ly).round();
                    m.min(dx_.hypot(dy_))
                })
                / dx
        })
        .collect();
    nn.sort_by(f64::total_cmp);
    let n = nn.len().max(1);
    let q = |f: f64| {
        nn.get(((f * n as f64) as usize).min(n - 1))
            .copied()
            .unwrap_or(f64::NAN)
    };
    let speed: Vec<f64> = fluid.iter().map(|&i| p.vx[i].hypot(p.vy[i])).collect();
    let top = speed.iter().cloned().fold(0.0, f64::max);
    CarrierSpacing {
        time: p.time,
        step: p.step,
        carriers: fluid.len(),
        mean: nn.iter().sum::<f64>() / n as f64,
        p01: q(0.01),
        p05: q(0.05),
        below_half: nn.iter().filter(|&&d| d < 0.5).count() as f64 / n as f64,
        still: speed.iter().filter(|&&s| s <= 1e-6 * top).count() as f64 / n as f64,
    }
}

/// The closure fields of a recorded cell problem, one row per carrier: x, y (m), vx, vy
/// (m/s), volume (m^2), b_x, b_y (m).
pub fn cell_problem_frame(m: &crate::data::CellProblemMsg) -> PolarsResult<DataFrame> {
    df!(
        "x" => m.x.clone(),
        "y" => m.y.clone(),
        "vx" => m.vx.clone(),
        "vy" => m.vy.clone(),
        "volume" => m.volume.clone(),
        "b_x" => m.b_x.clone(),
        "b_y" => m.b_y.clone(),
    )
}

/// Grid Peclet number max |u| dx / d0 above which a cell problem's coefficients are
/// resolution-limited (the section 5.7 cell at 30 and 54 across agree within 1% up to 24 and
/// 5% at 56, docs/numerics.md) and above which the central scheme is not to be trusted (at 130
/// they differ by 50%; at 300 D_L comes out negative).
pub const GRID_PECLET_LIMITED: f64 = 20.0;
pub const GRID_PECLET_UNRELIABLE: f64 = 100.0;

/// A cell problem whose concentration boundary layers are thinner than the particle spacing.
pub fn grid_peclet_warning(grid_peclet: f64) -> Option<String> {
    if grid_peclet > GRID_PECLET_UNRELIABLE {
        Some(format!("UNRELIABLE: grid Peclet number max |u| dx / d0 = {grid_peclet:.1} > {GRID_PECLET_UNRELIABLE}: the concentration boundary layers are far thinner than the particle spacing and the dispersion coefficients can be wrong by tens of percent or of the wrong sign; raise resolution.across (or d0), or use numerics.cell_advection = \"positive\" for a bounded but over-diffusive value"))
    } else if grid_peclet > GRID_PECLET_LIMITED {
        Some(format!("grid Peclet number max |u| dx / d0 = {grid_peclet:.1} > {GRID_PECLET_LIMITED}: the concentration boundary layers are a few particle spacings thin and the dispersion coefficients are resolution-limited (several percent); check with a second resolution.across"))
    } else {
        None
    }
}

/// A run's summary with its cell problem: under `cell_problem`, and for a cell-problem run
/// (`cell_only`) as the run's D_L, D_T and tensor too; for a plume, a note comparing the
/// plume's D_L with the long-time value; warnings on the grid Peclet number and on a
/// coefficient that is not physical. `run` and the replay of a recording both call this.
pub fn add_cell_problem(
    s: &mut RunSummary,
    c: crate::data::CellDispersion,
    cell_only: bool,
    channel: bool,
) {
    if cell_only {
        s.d_l = Some(c.d_l);
        s.d_t = Some(c.d_t);
        s.dispersion_tensor = Some(c.dispersion_tensor);
        if channel {
            s.notes.push("a channel: D_T is the coefficient along the plates normal to the flow, d0 (Taylor-Aris; nothing varies along it); across the gap the plates bound the spread, and the tensor's yy, 0, says so".into());
        }
    } else if let Some(d_l) = s.d_l {
        s.notes.push(format!(
            "the plume's D_L over its last half is {:+.2}% from the cell problem's long-time value {:.4e} m^2/s ({:.4} d0); `analyze dispersion` shows the running coefficient's approach",
            100.0 * (d_l / c.d_l - 1.0),
            c.d_l,
            c.d_l_over_d0
        ));
    }
    if let Some(w) = grid_peclet_warning(c.grid_peclet) {
        s.notes.push(w);
    }
    if c.d_l <= 0.0 || c.d_t <= 0.0 {
        s.notes.push(format!("not physical: the cell problem gives D_L = {:.4e}, D_T = {:.4e} m^2/s (a long-time coefficient is positive); the discretisation failed at this grid Peclet number ({:.1})", c.d_l, c.d_t, c.grid_peclet));
    }
    s.cell_problem = Some(c);
}

/// A tracer run's summary with its tracers' results over the whole tracer phase: the
/// tortuosity (eq 5.16), the seepage velocity (eq 5.4) and the effective porosity (eq 5.17).
/// `run` (from the recording it just wrote) and the replay both call this.
pub fn add_tracer_results(
    s: &mut RunSummary,
    tracers: &[TracerRecord],
    diagnostics: &[Diagnostics],
    e: [f64; 2],
) -> PolarsResult<()> {
    if tracers.is_empty() {
        return Ok(());
    }
    let mom = moments_frame(tracers)?;
    if let Some(t) = tortuosity(&mom)? {
        s.tortuosity = Some(t.tortuosity);
    }
    if let Some(sp) = seepage(&mom, &diagnostics_frame(diagnostics)?, e)? {
        s.seepage_velocity = Some(sp.seepage_velocity);
        s.effective_porosity = Some(sp.effective_porosity);
    }
    Ok(())
}

/// A recorded cell problem: its long-time dispersion (D_L, D_T by the one rule of
/// `CellDispersion::new`), and the pore variance of b: what `analyze cell` prints.
#[derive(Debug, Clone, Serialize)]
pub struct CellSummary {
    #[serde(flatten)]
    pub dispersion: crate::data::CellDispersion,
    pub carriers: usize,
    /// rms of b_x and b_y over the pore (volume-weighted), m
    pub b_rms: [f64; 2],
}

/// The long-time dispersion of a recorded cell problem. `peclet_length` and `channel` come
/// from the recording's scene (`FlowSetup`); the solve time is not recorded (NaN).
pub fn cell_dispersion(
    m: &crate::data::CellProblemMsg,
    peclet_length: f64,
    channel: bool,
) -> crate::data::CellDispersion {
    crate::data::CellDispersion::new(
        m.dispersion_tensor,
        m.d0,
        m.mean_velocity,
        peclet_length,
        m.lx,
        channel,
        m.grid_peclet,
        m.advection,
        m.solvability,
        f64::NAN,
    )
}

pub fn cell_summary(
    m: &crate::data::CellProblemMsg,
    peclet_length: f64,
    channel: bool,
) -> CellSummary {
    let vol: f64 = m.volume.iter().sum();
    let rms =
        |b: &[f64]| (b.iter().zip(&m.volume).map(|(b, v)| v * b * b).sum::<f64>() / vol).sqrt();
    CellSummary {
        dispersion: cell_dispersion(m, peclet_length, channel),
        carriers: m.x.len(),
        b_rms: [rms(&m.b_x), rms(&m.b_y)],
    }
}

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
    df!(
        "time" => col(&|x| x.time),
        "step" => d.iter().map(|x| x.step).collect::<Vec<u64>>(),
        "tau" => col(&|x| x.tau),
        "m0" => col(&|x| x.m0),
        "d_xx" => ds(&|s| s.xx),
        "d_yy" => ds(&|s| s.yy),
        "d_xy" => ds(&|s| s.xy),
        "d_yx" => ds(&|s| s.yx),
        "profile_error" => col(&|x| x.profile_error.unwrap_or(f64::NAN)),
    )
}

/// The diffusivity tensor of a recording: its last record in the window, principal values
/// and angle (eqs 2.49-2.50), and how much d* still changed over the window's last
/// `window` seconds.
#[derive(Debug, Clone, Serialize)]
pub struct Diffusivity {
    pub d_star: crate::data::DStar,
    pub principal: [f64; 2],
    pub theta_deg: f64,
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
    let cols = [
        values(frame, "d_xx")?,
        values(frame, "d_yy")?,
        values(frame, "d_xy")?,
        values(frame, "d_yx")?,
    ];
    let Some(last) = (0..t.len()).rev().find(|&i| cols[0][i].is_finite()) else {
        return Ok(None);
    };
    let d = crate::data::DStar {
        xx: cols[0][last],
        yy: cols[1][last],
        xy: cols[2][last],
        yx: cols[3][last],
    };
    let last_change = (0..last)
        .rev()
        .find(|&i| t[i] <= t[last] - window && cols[0][i].is_finite())
        .or((last > 0).then_some(0))
        .map(|i| {
            let scale = d.xx.abs().max(d.yy.abs());
            cols.iter()
                .map(|c| (c[last] - c[i]).abs())
                .fold(0.0, f64::max)
                / scale
        });
    let (principal, theta_deg) = d.principal();
    Ok(Some(Diffusivity {
        d_star: d,
        principal,
        theta_deg,
        time: t[last],
        step: step.get(last).unwrap_or(0),
        converged,
        last_change,
        records: t.len(),
    }))
}

/// The plume moments of a dispersion run's /diagnostics (eqs 5.7-5.9) as a DataFrame with the
/// columns of [`moments_frame`], projected on L = `e` and T (L turned by +90 degrees).
pub fn plume_frame(diag: &[Diagnostics], e: [f64; 2]) -> PolarsResult<DataFrame> {
    let rows: Vec<(f64, crate::data::Plume)> = diag
        .iter()
        .filter_map(|d| d.plume.map(|p| (d.time, p)))
        .collect();
    let t = [-e[1], e[0]];
    let proj = |m: &[f64; 2], u: [f64; 2]| m[0] * u[0] + m[1] * u[1];
    // u.M2.u for the tensor [xx, yy, xy]
    let quad = |m: &[f64; 3], u: [f64; 2]| {
        m[0] * u[0] * u[0] + m[1] * u[1] * u[1] + 2.0 * m[2] * u[0] * u[1]
    };
    let m2l: Vec<f64> = rows.iter().map(|(_, p)| quad(&p.m2, e)).collect();
    let m2t: Vec<f64> = rows.iter().map(|(_, p)| quad(&p.m2, t)).collect();
    df!(
        "time" => rows.iter().map(|r| r.0).collect::<Vec<f64>>(),
        "t_rel" => rows.iter().map(|(time, p)| time - p.released_at).collect::<Vec<f64>>(),
        "count" => rows.iter().map(|_| 0u64).collect::<Vec<u64>>(),
        "m0" => rows.iter().map(|(_, p)| p.m0).collect::<Vec<f64>>(),
        "m1_L" => rows.iter().map(|(_, p)| proj(&p.m1, e)).collect::<Vec<f64>>(),
        "m1_T" => rows.iter().map(|(_, p)| proj(&p.m1, t)).collect::<Vec<f64>>(),
        "m2_L" => m2l.clone(),
        "m2_T" => m2t.clone(),
        "tortuosity" => rows.iter().map(|_| f64::NAN).collect::<Vec<f64>>(),
        "dm2_L" => m2l.iter().map(|v| v - m2l.first().copied().unwrap_or(0.0)).collect::<Vec<f64>>(),
        "dm2_T" => m2t.iter().map(|v| v - m2t.first().copied().unwrap_or(0.0)).collect::<Vec<f64>>(),
        "edge_share" => rows.iter().map(|(_, p)| p.edge_share).collect::<Vec<f64>>(),
    )
}

/// The default window of a plume's moments: its second half, after the plume has had time
/// to sample the cell (t > t_c, section 5.3).
pub fn plume_default_from(frame: &DataFrame) -> PolarsResult<Option<f64>> {
    let t = values(frame, "time")?;
    let tr = values(frame, "t_rel")?;
    Ok(t.last().zip(tr.last()).map(|(t1, r1)| t1 - 0.5 * r1))
}

/// D_L, D_T and the seepage velocity of a dispersion run from its diagnostics, over the
/// second half of the plume phase: what `run --json` reports and `analyze dispersion` /
/// `analyze seepage` give by default on its recording.
pub fn plume_results(diag: &[Diagnostics], e: [f64; 2]) -> Option<(Dispersion, Seepage)> {
    let frame = plume_frame(diag, e).ok()?;
    let from = plume_default_from(&frame).ok()??;
    let w = window(&frame, Some(from), None).ok()?;
    let d = dispersion(&w).ok()??;
    let s = seepage(&w, &diagnostics_frame(diag).ok()?, e).ok()??;
    Some((d, s))
}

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

#[cfg(test)]
mod tests {
    use super::*;

    /// M2 growing as 2 D(t) t with D rising to a plateau: the windows see the rise, the
    /// approach calls the plateau levelled and compares its last window with a given value.
    #[test]
    fn the_running_coefficient_finds_its_plateau() {
        let t: Vec<f64> = (0..=400).map(|k| k as f64).collect();
        // dM2/dt = 2 D(t), D(t) = 1 - exp(-t / 20): M2 = 2 (t - 20 (1 - exp(-t / 20)))
        let m2: Vec<f64> = t
            .iter()
            .map(|&t| 2.0 * (t - 20.0 * (1.0 - (-t / 20.0f64).exp())))
            .collect();
        let mom =
            df!("time" => t.clone(), "t_rel" => t.clone(), "m2_L" => m2.clone(), "m2_T" => m2)
                .unwrap();
        let w = running_dispersion(&mom, 8).unwrap();
        assert_eq!(w.len(), 8);
        assert!(w[0].d_l < 0.7 && (w[7].d_l - 1.0).abs() < 1e-6, "{w:?}");
        let a = approach(&w, Some(1.02), 0.02).unwrap();
        assert!(
            a.levelled_off && (a.last_over_cell.unwrap() - 1.0 / 1.02).abs() < 1e-6,
            "{a:?}"
        );
        // cut short while still rising: not levelled
        let early = running_dispersion(&window(&mom, None, Some(60.0)).unwrap(), 6).unwrap();
        let b = approach(&early, None, 0.02).unwrap();
        assert!(!b.levelled_off && b.last_change > 0.02, "{b:?}");
        assert!(approach_note(&b, 0.02).contains("NOT levelled off"));
    }

    fn series(v: &[f64]) -> Vec<Diagnostics> {
        v.iter()
            .enumerate()
            .map(|(i, &v)| {
                let mut d: Diagnostics = serde_json::from_str(&format!("{{\"time\":{},\"step\":{i},\"tau\":0,\"darcy_velocity\":[{v},0],\"u_max\":0,\"drag\":[],\"drag_dimensionless\":null,\"reynolds\":0,\"mach\":0,\"max_density_deviation\":0,\"kinetic_energy\":0,\"mass\":0,\"porosity_represented\":0,\"velocity_noise\":0,\"min_separation\":0,\"tracers\":null,\"plume\":null}}", i as f64 * 0.01)).unwrap();
                d.step = i as u64;
                d
            })
            .collect()
    }

    #[test]
    fn an_oscillation_crossing_its_earlier_value_is_not_steady() {
        // the two ends of the 0.02 s window agree, the middle does not
        let osc = series(&[1.0, 1.3, 1.36, 1.33, 1.36]);
        assert!(!is_steady(&osc, [1.0, 0.0], 0.02, 1e-3));
        let flat = series(&[1.0, 1.3, 1.36, 1.3600, 1.3601]);
        assert!(is_steady(&flat, [1.0, 0.0], 0.02, 1e-3));
    }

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

    #[test]
    fn non_physical_dispersion_results_are_flagged() {
        let d = |d_l: f64, d_t: f64| Dispersion {
            d_l,
            d_t,
            slope: 1.0,
            r: 1.0,
            slope_t: 1.0,
            r_t: 1.0,
            slope_m2: 1.0,
            r_m2: 1.0,
            m0: 1.0,
            from: 1.0,
            to: 2.0,
            notes: Vec::new(),
        };
        assert!(dispersion_notes(&d(1e-9, 1e-10), None).is_empty());
        let n = dispersion_notes(&d(1e-9, -1e-10), None);
        assert!(n.len() == 1 && n[0].starts_with("D_T is negative"), "{n:?}");
        let n = dispersion_notes(&d(-1e-9, 1e-10), None);
        assert!(n.len() == 1 && n[0].starts_with("D_L is negative"), "{n:?}");
        let slab = PlumeSetup {
            problem: crate::data::TransportProblem::Slab,
            d0: 1e-9,
            peclet_length: 1e-3,
        };
        let n = dispersion_notes(&d(1e-9, -1e-10), Some(&slab));
        assert!(n.len() == 1 && n[0].contains("slab"), "{n:?}");
        assert_eq!(measured_d_t(&d(1e-9, -1e-10), Some(&slab)), None);
    }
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
