//! The flow sections: `[resolution]`, `[drive]`, the sound speed (eq 3.20), `[numerics]`
//! and `[time]`.

use super::*;

/// What the resolution section resolves to (a channel's period lx follows from dx).
pub(super) struct Spacing {
    pub(super) lx: f64,
    pub(super) dx: f64,
    pub(super) h: f64,
}

/// `[resolution]`: particle spacing and smoothing length, checked against the throat and the
/// cell.
pub(super) fn resolve_spacing(
    file: &SceneFile,
    lattice: Lattice,
    cell: f64,
    throat: f64,
    feature: f64,
    lx: f64,
    ly: f64,
    lz: Option<f64>,
) -> Result<Spacing, SceneError> {
    let g_lattice = lattice;
    // Resolution.
    let r = &file.resolution;
    let dx = match (r.across, r.dx) {
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                "resolution",
                "give either `across` or `dx`, not both",
            ))
        }
        (None, None) => {
            return Err(SceneError::invalid(
                "resolution",
                "missing `across` (particles across a length) or `dx` (m)",
            ))
        }
        (Some(n), None) => {
            if n < 4 {
                return Err(SceneError::invalid(
                    "resolution.across",
                    format!("must be >= 4; got {n}"),
                ));
            }
            let len = match r.length {
                AcrossLength::Cell => cell,
                AcrossLength::Throat => throat,
                AcrossLength::Feature => feature,
            };
            len / n as f64
        }
        (None, Some(dx)) => positive("resolution.dx", dx, "m")?,
    };
    let h_over_dx = in_range("resolution.h_over_dx", r.h_over_dx, 0.9, 4.0, "")?;
    let h = h_over_dx * dx;
    let support = r.kernel.support() * h;
    let across_throat = throat / dx;
    // (3D arrays: 4 across the throat of a simple cubic array at c = 0.216 gave K +2.9%)
    let min_across = if lattice.dimension() == 3 { 3.0 } else { 5.0 };
    if across_throat < min_across {
        return Err(SceneError::invalid(
            "resolution.across",
            format!(
                "the narrowest pore throat ({:.4e} m) is spanned by only {:.1} particles; at least {min_across} are needed (the report recommends 15-20 in the plane): raise resolution.across or lower resolution.dx",
                throat, across_throat
            ),
        ));
    }
    if !(file.numerics.skin.is_finite() && (0.0..=1.0).contains(&file.numerics.skin)) {
        return Err(SceneError::invalid(
            "numerics.skin",
            format!("must lie in [0, 1]; got {}", file.numerics.skin),
        ));
    }
    let min_period = 3.0 * support * (1.0 + file.numerics.skin);
    // A channel is periodic in x over the shortest whole number of spacings that
    // holds three cells of the neighbour grid.
    let lx = if g_lattice.is_channel() {
        ((min_period / dx).ceil() + 1.0) * dx
    } else {
        lx
    };
    if !g_lattice.is_channel()
        && (lx < min_period || ly < min_period || lz.is_some_and(|z| z < min_period))
    {
        let sides = match lz {
            Some(lz) => format!("{lx:.3e} x {ly:.3e} x {lz:.3e} m"),
            None => format!("{lx:.3e} x {ly:.3e} m"),
        };
        return Err(SceneError::invalid(
            "resolution",
            format!("the cell ({sides}) must be at least 3 kernel supports ({min_period:.3e} m) wide along every axis: refine the resolution (raise resolution.across or lower resolution.dx), or give a larger cell (a volume: a larger geometry.crop)"),
        ));
    }

    Ok(Spacing { lx, dx, h })
}

/// `[drive]`: the body force vector and the plate velocity.
pub(super) fn resolve_drive(
    d: &DriveSpec,
    lattice: Lattice,
    diffusion: bool,
) -> Result<([f64; 3], f64), SceneError> {
    // Drive.
    if !(d.force.is_finite() && d.force >= 0.0) {
        return Err(SceneError::invalid(
            "drive.force",
            format!("must be a finite number >= 0 m/s^2; got {}", d.force),
        ));
    }
    if !d.angle_deg.is_finite() {
        return Err(SceneError::invalid(
            "drive.angle_deg",
            "must be finite (degrees from +x)",
        ));
    }
    let force = match d.direction {
        Some(_) if lattice.dimension() == 2 => {
            return Err(SceneError::invalid(
                "drive.direction",
                "only for the 3D arrays (lattice = \"sc\", \"bcc\", \"fcc\"); in the plane give drive.angle_deg",
            ))
        }
        Some(_) if d.angle_deg != 0.0 => {
            return Err(SceneError::invalid(
                "drive.direction",
                "give either drive.direction or drive.angle_deg, not both",
            ))
        }
        Some(v) => {
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if !(len.is_finite() && len > 0.0) {
                return Err(SceneError::invalid(
                    "drive.direction",
                    format!("must be a finite vector [x, y, z] of length > 0; got {v:?}"),
                ));
            }
            v.map(|c| d.force * c / len)
        }
        None => {
            let gamma = d.angle_deg.to_radians();
            [d.force * gamma.cos(), d.force * gamma.sin(), 0.0]
        }
    };
    let wall_velocity = match d.wall_velocity {
        Some(_) if !matches!(lattice, Lattice::Channel | Lattice::Plates) => {
            return Err(SceneError::invalid(
                "drive.wall_velocity",
                "only a channel between plates (lattice = \"channel\" or \"plates\") has a moving wall",
            ))
        }
        Some(u) if !u.is_finite() => {
            return Err(SceneError::invalid(
                "drive.wall_velocity",
                "must be finite (m/s)",
            ))
        }
        Some(u) => u,
        None => 0.0,
    };
    if diffusion && (d.force != 0.0 || wall_velocity != 0.0) {
        return Err(SceneError::invalid(
            "drive",
            "a diffusion scene moves no particle: drop drive.force and drive.wall_velocity",
        ));
    }
    if !diffusion && d.force == 0.0 && wall_velocity == 0.0 {
        return Err(SceneError::invalid(
            "drive",
            "nothing drives the flow: set drive.force > 0 or drive.wall_velocity",
        ));
    }

    Ok((force, wall_velocity))
}

/// `[fluid]` sound speed: given, or eq 3.20 with lambda (eq 3.21); and the pre-run of eq 3.22.
pub(super) fn resolve_sound_speed(
    file: &SceneFile,
    fluid: &FluidSpec,
    diffusion: bool,
    nu: f64,
    throat: f64,
    wall_velocity: f64,
    length_scale: f64,
) -> Result<(f64, SoundSpeedSource, f64), SceneError> {
    let d = &file.drive;
    // Sound speed: given, or eq 3.20 with lambda (eq 3.21).
    let lambda = in_range("fluid.lambda", fluid.lambda.unwrap_or(0.01), 0.0, 0.1, "")?;
    if let Some(r) = fluid.initial_density {
        in_range(
            "fluid.initial_density",
            r,
            0.5 * fluid.rho0,
            1.5 * fluid.rho0,
            " kg/m^3 (half to 1.5 times rho0)",
        )?;
    }
    let u_scale = match fluid.velocity_scale {
        Some(u) => positive("fluid.velocity_scale", u, "m/s")?,
        None => {
            let pois = d.force * throat * throat / (8.0 * nu);
            pois.max(wall_velocity.abs())
        }
    };
    let (c, sound_speed_source) = match fluid.sound_speed {
        _ if diffusion => (0.0, SoundSpeedSource::Given),
        Some(c) => {
            if fluid.prerun_across.is_some() {
                return Err(SceneError::invalid("fluid.prerun_across", "refines a sound speed that is not given: drop fluid.sound_speed or fluid.prerun_across"));
            }
            (
                positive("fluid.sound_speed", c, "m/s")?,
                SoundSpeedSource::Given,
            )
        }
        None => (
            sound_speed_eq_3_20(u_scale, nu, length_scale, d.force * length_scale, lambda),
            SoundSpeedSource::Eq3_20,
        ),
    };
    if let Some(n) = fluid.prerun_across {
        if !(8..=400).contains(&n) {
            return Err(SceneError::invalid(
                "fluid.prerun_across",
                format!("must lie in [8, 400] particles across; got {n}"),
            ));
        }
        if let Err(e) = prerun_scene(file, n) {
            return Err(SceneError::invalid(
                "fluid.prerun_across",
                format!("the pre-run at {n} across is not a valid scene: {e}"),
            ));
        }
    }

    Ok((c, sound_speed_source, lambda))
}

/// `[numerics]`: every coefficient within its range.
pub(super) fn check_numerics(file: &SceneFile, dispersion: bool) -> Result<(), SceneError> {
    let n = &file.numerics;
    let (cfl_max, force_max, visc_max) = if n.unchecked_coefficients {
        (10.0, 10.0, 10.0)
    } else {
        (0.25, 0.25, 0.125)
    };
    let why = if n.unchecked_coefficients {
        ""
    } else {
        " (the report's stability limit; set numerics.unchecked_coefficients = true to study beyond it)"
    };
    in_range(
        "numerics.cfl",
        n.cfl,
        0.0,
        cfl_max,
        &format!("{why} (eq 3.45)"),
    )?;
    in_range(
        "numerics.force_coeff",
        n.force_coeff,
        0.0,
        force_max,
        &format!("{why} (eq 3.46)"),
    )?;
    in_range(
        "numerics.viscous_coeff",
        n.viscous_coeff,
        0.0,
        visc_max,
        &format!("{why} (eq 3.47)"),
    )?;
    in_range(
        "numerics.max_density_deviation",
        n.max_density_deviation,
        0.0,
        1.0,
        "",
    )?;
    if !(n.skin.is_finite() && (0.0..=1.0).contains(&n.skin)) {
        return Err(SceneError::invalid(
            "numerics.skin",
            format!("must lie in [0, 1]; got {}", n.skin),
        ));
    }
    in_range(
        "numerics.background_pressure",
        n.background_pressure,
        0.0,
        1.0,
        " (fraction of c^2 rho0)",
    )?;
    if let Some(t) = n.remap_every {
        if !(t.is_finite() && t >= 0.0) {
            return Err(SceneError::invalid(
                "numerics.remap_every",
                format!("must be >= 0 s (0: never remap); got {t}"),
            ));
        }
    }
    if n.eos == EosKind::Tait {
        in_range("numerics.tait_gamma", n.tait_gamma, 0.0, 20.0, "")?;
    }
    in_range("numerics.max_mach", n.max_mach, 0.0, 10.0, "")?;
    in_range(
        "numerics.max_velocity_noise",
        n.max_velocity_noise,
        0.0,
        100.0,
        "",
    )?;
    in_range(
        "numerics.advection_coeff",
        n.advection_coeff,
        0.0,
        1.0,
        " (tau <= advection_coeff / max |grad u| in frozen flow)",
    )?;
    if !(n.shifting.is_finite() && (0.0..=100.0).contains(&n.shifting)) {
        return Err(SceneError::invalid(
            "numerics.shifting",
            format!("must lie in [0, 100] (0: off); got {}", n.shifting),
        ));
    }
    if n.relax_sweeps > 10_000 {
        return Err(SceneError::invalid(
            "numerics.relax_sweeps",
            format!("must lie in [0, 10000] (0: off); got {}", n.relax_sweeps),
        ));
    }
    if n.transport_flow == crate::scene::CarrierFlow::Frozen
        && !(dispersion || file.tracers.is_some())
    {
        return Err(SceneError::invalid(
            "numerics.transport_flow",
            "\"frozen\" needs something to carry: a [tracers] table or physics = \"dispersion\"",
        ));
    }

    Ok(())
}

/// `[time]`: the end time and the steady-state window.
pub(super) fn resolve_time(
    file: &SceneFile,
    transport: Option<&Solute>,
    diffusion: bool,
    nu: f64,
    length_scale: f64,
) -> Result<(Option<f64>, f64), SceneError> {
    let t = &file.time;
    if let Some(e) = t.end {
        positive("time.end", e, "s")?;
    }
    if let Some(tol) = t.steady_tol {
        in_range("time.steady_tol", tol, 0.0, 0.5, "")?;
    }
    if t.max_steps == Some(0) {
        return Err(SceneError::invalid("time.max_steps", "must be >= 1"));
    }
    // a slab or disk run ends at its last comparison time unless told otherwise
    let end_time = t
        .end
        .or(transport.and_then(|tr| tr.compare_times.last().copied()));
    // a direct solve of the steady state takes no steps
    let direct = transport.is_some_and(|tr| {
        diffusion && tr.problem == TransportProblem::Diffusivity && tr.method == SolveMethod::Direct
    });
    if end_time.is_none() && t.max_steps.is_none() && t.steady_tol.is_none() && !direct {
        return Err(SceneError::invalid("time", "give at least one stop condition: time.end, time.max_steps or time.steady_tol in the scene, or --max-steps on the command line"));
    }
    let steady_window = match (t.steady_window, transport) {
        (Some(w), _) => positive("time.steady_window", w, "s")?,
        (None, Some(tr)) if diffusion => 0.05 * length_scale * length_scale / tr.d_max(),
        (None, _) if diffusion => unreachable!("a diffusion scene has a transport table"),
        (None, _) => 0.05 * length_scale * length_scale / nu,
    };
    Ok((end_time, steady_window))
}

/// At or above this Poiseuille estimate of the Reynolds number (eq 3.68) `"auto"` steps the
/// flow in time: the estimate runs about twice the measured Re (cylinder-re1: 2.7 for Re = 1),
/// and below it inertia moves k by well under 1%.
pub(super) const INERTIAL_REYNOLDS_ESTIMATE: f64 = 1.0;

/// Which solver reaches the flow's steady state (`numerics.flow_solver`), and why: the steady
/// solve wherever the geometry is fixed and what the run needs of the flow is its steady field;
/// the explicit run where time matters (a channel's start-up transient, tracers and plumes in
/// the live flow, transport at a named time).
pub(super) fn choose_flow_solver(
    file: &SceneFile,
    lattice: Lattice,
    transport: Option<&Solute>,
    dispersion: bool,
    diffusion: bool,
    reynolds_estimate: f64,
) -> Result<(FlowSolver, &'static str), SceneError> {
    if diffusion {
        // (a diffusion scene has no flow to solve)
        return Ok((FlowSolver::Explicit, "no flow"));
    }
    let frozen = file.numerics.transport_flow == crate::scene::CarrierFlow::Frozen;
    let plume =
        dispersion && transport.is_some_and(|t| t.problem != crate::data::TransportProblem::Cell);
    let carried = file.tracers.is_some() || plume;
    let named_time = file
        .tracers
        .as_ref()
        .is_some_and(|t| t.when == crate::scene::TagWhen::Time && t.at.unwrap_or(0.0) > 0.0)
        || transport.is_some_and(|t| dispersion && t.start_at.is_some_and(|s| s > 0.0));
    match file.numerics.flow_solver {
        FlowSolver::Explicit => Ok((FlowSolver::Explicit, "as the scene asks")),
        FlowSolver::Steady if carried && !frozen => Err(SceneError::invalid(
            "numerics.flow_solver",
            "\"steady\" solves the flow once on fixed particles: tracers and plumes ride it with numerics.transport_flow = \"frozen\"; in the live flow they need \"explicit\"",
        )),
        FlowSolver::Steady if named_time => Err(SceneError::invalid(
            "numerics.flow_solver",
            "\"steady\" has the flow steady from t = 0: tracers.at / transport.start_at name a time in the start-up, which needs \"explicit\" (or drop the time: transport starts at once)",
        )),
        FlowSolver::Steady => Ok((FlowSolver::Steady, "as the scene asks")),
        FlowSolver::Auto if matches!(lattice, Lattice::Channel | Lattice::Plates | Lattice::Free) => Ok((
            FlowSolver::Explicit,
            "a channel or an open box: its flow is stepped in time, start-up transient included",
        )),
        FlowSolver::Auto if carried && !frozen => Ok((
            FlowSolver::Explicit,
            "tracers and plumes in the live flow (numerics.transport_flow = \"frozen\" would ride the steady solve)",
        )),
        FlowSolver::Auto if named_time => Ok((
            FlowSolver::Explicit,
            "transport starts at a named time of the start-up",
        )),
        FlowSolver::Auto if reynolds_estimate >= INERTIAL_REYNOLDS_ESTIMATE => Ok((
            FlowSolver::Explicit,
            "inertia matters at this drive (Reynolds number about 1 or more: Poiseuille flow through the throat); the steady solve is the creeping-flow limit",
        )),
        FlowSolver::Auto if lattice == Lattice::Duct => Ok((
            FlowSolver::Steady,
            "a duct's steady profile; numerics.flow_solver = \"explicit\" steps the start-up transient",
        )),
        FlowSolver::Auto if lattice == Lattice::Image => Ok((
            FlowSolver::Steady,
            "a picture's steady field; numerics.flow_solver = \"explicit\" steps in time, inertia included",
        )),
        FlowSolver::Auto if lattice == Lattice::Volume => Ok((
            FlowSolver::Steady,
            "a volume's steady field; numerics.flow_solver = \"explicit\" steps in time, inertia included",
        )),
        FlowSolver::Auto if dispersion && !plume => Ok((
            FlowSolver::Steady,
            "the cell problem needs the steady field alone; numerics.flow_solver = \"explicit\" steps in time, inertia included",
        )),
        FlowSolver::Auto if carried && lattice.dimension() == 3 => Ok((
            FlowSolver::Steady,
            "tracers in a 3D cell's frozen flow: the steady solve's field (the explicit run takes minutes in 3D and is 1-2% further from the exact flow at the same resolution)",
        )),
        // frozen carriers in an array ride the explicit field: v_s of convection-square at 54
        // across is +0.44% from FEM on it, +0.55% on the steady field (docs/numerics.md)
        FlowSolver::Auto if carried => Ok((
            FlowSolver::Explicit,
            "tracers or a plume in an array's frozen flow: the explicit run's field carries them most accurately",
        )),
        FlowSolver::Auto => Ok((
            FlowSolver::Steady,
            "an array's steady field; numerics.flow_solver = \"explicit\" steps in time, inertia included",
        )),
    }
}
