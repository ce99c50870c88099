//! Flow results: steady state, Darcy velocity, permeability and drag (chapter 3), and the
//! channel profiles and cylinder stress of a recorded snapshot.

use super::*;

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
                .find(|&n| is_steady(&diag[..n], &e, scene.steady_window, tol))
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

/// The component of `v` along the unit vector `e` (summed from the first axis, as the plane
/// always did).
pub fn along(v: &[f64], e: &[f64]) -> f64 {
    v.iter()
        .zip(e)
        .map(|(a, b)| a * b)
        .reduce(|s, t| s + t)
        .unwrap_or(0.0)
}

/// Relative change of the Darcy velocity along `e` over the trailing window below `tol`.
pub fn is_steady(history: &[Diagnostics], e: &[f64], window: f64, tol: f64) -> bool {
    let along_e = |d: &Diagnostics| along(&d.darcy_velocity, e);
    let Some(last) = history.last() else {
        return false;
    };
    let (t, v) = (last.time, along_e(last));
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
        .all(|d| ((v - along_e(d)) / v).abs() < tol)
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
    let v_along = along(&d.darcy_velocity, &e);
    let f = s.force_magnitude();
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
        darcy_velocity: d.darcy_velocity.clone(),
        u_max: d.u_max,
        permeability,
        hydraulic_conductivity,
        drag_dimensionless: d.drag_dimensionless,
        // F / (6 pi mu a U) with F the drag per sphere by the cell's momentum balance
        // (N F = rho F_body V at steady state: K = V / (6 pi a k N)); the boundary particles'
        // drag sum is the same force through a noisier route (+-4% from record to record in
        // 3D), which `darcy_check_error` compares with it
        drag_k: s
            .sphere_radius
            .zip(permeability)
            .filter(|_| s.inclusions > 0)
            .map(|(a, k)| s.cell_area / (6.0 * std::f64::consts::PI * a * k * s.inclusions as f64)),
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
        transport: Default::default(),
        permeability_tensor: None,
        medium: s.medium.clone(),
        notes: Vec::new(),
        recording: None,
    }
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
    let z: Option<Vec<f64>> = p.z.as_ref().map(|z| fluid.iter().map(|&i| z[i]).collect());
    let u: Vec<f64> = fluid.iter().map(|&i| p.vx[i]).collect();
    Some(channel_profile_error(channel, p.time, &y, z.as_deref(), &u))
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

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(!is_steady(&osc, &[1.0, 0.0], 0.02, 1e-3));
        let flat = series(&[1.0, 1.3, 1.36, 1.3600, 1.3601]);
        assert!(is_steady(&flat, &[1.0, 0.0], 0.02, 1e-3));
    }
}
