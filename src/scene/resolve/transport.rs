//! The `[transport]`, `[tracers]` and `[record]` sections (chapters 4 and 5).

use super::*;

/// `[record]` and `[tracers]`.
pub(super) fn check_record_and_tracers(file: &SceneFile) -> Result<(), SceneError> {
    let t = &file.time;
    if file.record.diagnostics_every == 0 {
        return Err(SceneError::invalid(
            "record.diagnostics_every",
            "must be >= 1",
        ));
    }
    if file.record.tracers_every == 0 {
        return Err(SceneError::invalid("record.tracers_every", "must be >= 1"));
    }
    if let Some(tr) = &file.tracers {
        positive("tracers.duration", tr.duration, "s")?;
        match tr.when {
            TagWhen::Time => {
                let at = tr.at.ok_or_else(|| {
                    SceneError::invalid(
                        "tracers.at",
                        "missing: the tagging time for when = \"time\" (s)",
                    )
                })?;
                if !(at.is_finite() && at >= 0.0) {
                    return Err(SceneError::invalid(
                        "tracers.at",
                        format!("must be >= 0 s; got {at}"),
                    ));
                }
            }
            TagWhen::Steady => {
                if t.steady_tol.is_none() {
                    return Err(SceneError::invalid(
                        "tracers.when",
                        "\"steady\" needs time.steady_tol (or use when = \"time\")",
                    ));
                }
            }
        }
        match tr.select {
            TagSelect::Count => {
                let n = tr.count.ok_or_else(|| {
                    SceneError::invalid("tracers.count", "missing for select = \"count\"")
                })?;
                if n == 0 {
                    return Err(SceneError::invalid("tracers.count", "must be >= 1"));
                }
            }
            TagSelect::Region => {
                let r = tr.region.ok_or_else(|| {
                    SceneError::invalid(
                        "tracers.region",
                        "missing [x0, y0, x1, y1] for select = \"region\"",
                    )
                })?;
                if !(r[0] < r[2] && r[1] < r[3]) {
                    return Err(SceneError::invalid(
                        "tracers.region",
                        "needs x0 < x1 and y0 < y1",
                    ));
                }
            }
            TagSelect::All => {}
        }
    }

    Ok(())
}

// About 90 lines: one check per key of the [transport] table, in the order of the table, each
// with its own message; split further, the checks of one table would scatter.
/// A disk source wholly inside an inclusion holds no solute in a medium with impermeable
/// solids: the plume's moments would be 0 / 0.
pub(super) fn check_source_holds_fluid(
    tr: &Solute,
    inclusions: &[Inclusion],
    lx: f64,
    ly: f64,
) -> Result<(), SceneError> {
    if tr.problem != TransportProblem::Disk || tr.beta != 0.0 {
        return Ok(());
    }
    let c = [
        0.5 * lx + tr.source_offset[0],
        0.5 * ly + tr.source_offset[1],
    ];
    for inc in inclusions {
        let inner = match inc.shape {
            Shape::Circle { r } => r,
            Shape::Ellipse { b, .. } => b,
        };
        let (dx, dy) = (c[0] - inc.centre[0], c[1] - inc.centre[1]);
        let d = (dx - lx * (dx / lx).round()).hypot(dy - ly * (dy / ly).round());
        if d + tr.radius <= inner {
            return Err(SceneError::invalid(
                "transport.source_offset",
                format!("the disk source (radius {:.4e} m, centred {:.4e} m from an inclusion's centre) lies inside the solid, which carries no solute: move it into the pore with transport.source_offset = [dx, dy] (m from the middle of the cell; the middle of a square or staggered array's cell is a cylinder)", tr.radius, d),
            ));
        }
    }
    Ok(())
}

/// A slab source is |x - x_c| <= h over the whole height of the concentration domain: its
/// plume moves and spreads along x only. With the drive at an angle its M1 follows the
/// projection of the flow on x (v_s and n_eff come out wrong) and D_T has no transverse
/// gradient to measure; with more than one cell in y it starts in the outermost cells.
pub(super) fn check_slab_follows_the_flow(tr: &Solute, force: [f64; 2]) -> Result<(), SceneError> {
    if tr.problem != TransportProblem::Slab {
        return Ok(());
    }
    let f = force[0].hypot(force[1]);
    if f > 0.0 && force[1].abs() > 1e-9 * f {
        let angle = force[1].atan2(force[0]).to_degrees();
        return Err(SceneError::invalid(
            "transport.problem",
            format!("a \"slab\" source spans the domain's height, normal to x, and so measures dispersion along x only; the drive is at {angle:.4} deg (drive.angle_deg): use drive.angle_deg = 0 or 180 with a slab, or problem = \"disk\" (with transport.radius) in a domain of several cells in x and y to follow an angled flow"),
        ));
    }
    if tr.cells[1] != 1 {
        return Err(SceneError::invalid(
            "transport.cells[1]",
            format!("a \"slab\" source spans every cell in y (it is uniform across the flow), so its plume has no transverse spread to follow and starts in the outermost cells: must be 1 (got {}); use problem = \"disk\" for D_T", tr.cells[1]),
        ));
    }
    Ok(())
}

pub(super) fn resolve_transport(
    tr: &SoluteSpec,
    lattice: Lattice,
    lx: f64,
    ly: f64,
    unchecked: bool,
    dispersion: bool,
) -> Result<Solute, SceneError> {
    let d0 = positive("transport.d0", tr.d0, "m^2/s")?;
    if !(tr.beta.is_finite() && (0.0..=1000.0).contains(&tr.beta)) {
        return Err(SceneError::invalid(
            "transport.beta",
            format!(
                "must lie in [0, 1000] (solid diffusivity over d0; 0 = impermeable solids); got {}",
                tr.beta
            ),
        ));
    }
    if tr.beta > 0.0 && matches!(lattice, Lattice::Channel | Lattice::Free) {
        return Err(SceneError::invalid(
            "transport.beta",
            "composite media (beta > 0) need inclusions: a square, staggered or hexagonal lattice",
        ));
    }
    let coeff_max = if unchecked { 10.0 } else { 0.125 };
    let why = if unchecked {
        ""
    } else {
        " (eq 4.4, the report's stability limit; set numerics.unchecked_coefficients = true to study beyond it)"
    };
    let coeff = in_range("transport.coeff", tr.coeff, 0.0, coeff_max, why)?;
    let free = lattice == Lattice::Free;
    for (k, &c) in tr.cells.iter().enumerate() {
        if !(1..=1000).contains(&c) {
            return Err(SceneError::invalid(
                &format!("transport.cells[{k}]"),
                format!("must lie in [1, 1000] (unit cells of the concentration domain); got {c}"),
            ));
        }
    }
    let multi = tr.cells != [1, 1];
    let source_cell = tr.source_cell.unwrap_or([tr.cells[0] / 2, tr.cells[1] / 2]);
    for k in 0..2 {
        if source_cell[k] >= tr.cells[k] {
            return Err(SceneError::invalid(
                &format!("transport.source_cell[{k}]"),
                format!(
                    "must lie in [0, {}) (a cell of the domain); got {}",
                    tr.cells[k], source_cell[k]
                ),
            ));
        }
    }
    let source_offset = tr.source_offset.unwrap_or([0.0; 2]);
    for (k, (&o, l)) in source_offset.iter().zip([lx, ly]).enumerate() {
        if !(o.is_finite() && o.abs() <= 0.5 * l) {
            return Err(SceneError::invalid(&format!("transport.source_offset[{k}]"), format!("must lie in [-{:.4e}, {:.4e}] m (within the source's cell, half a cell length either way); got {o}", 0.5 * l, 0.5 * l)));
        }
    }
    let (mut start_at, mut duration) = (None, 0.0);
    if dispersion {
        if tr.beta != 0.0 {
            return Err(SceneError::invalid(
                "transport.beta",
                "dispersion runs with impermeable solids: must be 0",
            ));
        }
        if tr.problem == TransportProblem::Diffusivity {
            return Err(SceneError::invalid("transport.problem", "dispersion releases a \"slab\" or \"disk\" source, or solves the \"cell\" problem (the long-time dispersion tensor)"));
        }
        // the cell problem follows no plume: a plume scene's duration, source and domain
        // (transport.duration, half_width, radius, cells, source_*) are left unused
        if tr.problem != TransportProblem::Cell {
            duration = positive(
                "transport.duration",
                tr.duration.unwrap_or(f64::NAN),
                "s (how long to follow the plume)",
            )?;
        }
        if let Some(t) = tr.start_at {
            if !(t.is_finite() && t >= 0.0) {
                return Err(SceneError::invalid(
                    "transport.start_at",
                    format!("must be >= 0 s; got {t}"),
                ));
            }
            start_at = Some(t);
        }
    } else {
        for (k, v) in [
            ("transport.duration", tr.duration),
            ("transport.start_at", tr.start_at),
        ] {
            if v.is_some() {
                return Err(SceneError::invalid(k, "only for physics = \"dispersion\""));
            }
        }
    }
    if multi && lattice == Lattice::Channel && tr.cells[1] != 1 {
        return Err(SceneError::invalid(
            "transport.cells[1]",
            "a channel is one cell high: must be 1",
        ));
    }
    // the domain the plume spreads in
    let (dlx, dly) = (lx * tr.cells[0] as f64, ly * tr.cells[1] as f64);
    let (mut half_width, mut radius) = (0.0, 0.0);
    match tr.problem {
        TransportProblem::Cell => {
            if !dispersion {
                return Err(SceneError::invalid("transport.problem", "\"cell\" is the dispersion tensor of a flow: it needs physics = \"dispersion\" (use \"diffusivity\" for d* without flow)"));
            }
            if lattice == Lattice::Free {
                return Err(SceneError::invalid(
                    "geometry.lattice",
                    "the cell problem needs a flow through a lattice or a channel",
                ));
            }
        }
        TransportProblem::Diffusivity => {
            if lattice == Lattice::Channel {
                return Err(SceneError::invalid("transport.problem", "\"diffusivity\" needs a cell periodic in x and y (square, staggered, hexagonal or free)"));
            }
            if multi {
                return Err(SceneError::invalid(
                    "transport.cells",
                    "a diffusivity problem is solved in one unit cell: must be [1, 1]",
                ));
            }
        }
        TransportProblem::Slab => {
            if !free && !multi && !dispersion {
                return Err(SceneError::invalid("transport.problem", "\"slab\" in a lattice needs a concentration domain of several cells (transport.cells), or use lattice = \"free\" for eq 4.22"));
            }
            let w = tr.half_width.ok_or_else(|| {
                SceneError::invalid(
                    "transport.half_width",
                    "missing: the slab's half width h of eq 4.22 (m)",
                )
            })?;
            let (hi, why) = if free {
                (0.125 * dlx, "1/8 of the domain")
            } else {
                (
                    0.5 * lx,
                    "half the unit cell: the source must fit in the middle cell",
                )
            };
            half_width = in_range(
                "transport.half_width",
                w,
                0.0,
                hi,
                &format!(" m (at most {why}, {hi:.3e} m, so the plume has room to spread)"),
            )?;
        }
        TransportProblem::Disk => {
            if lattice == Lattice::Channel {
                return Err(SceneError::invalid(
                    "transport.problem",
                    "a channel takes a \"slab\" source",
                ));
            }
            if !free && !multi && !dispersion {
                return Err(SceneError::invalid("transport.problem", "\"disk\" in a lattice needs a concentration domain of several cells (transport.cells), or use lattice = \"free\" for eq 4.24"));
            }
            let r = tr.radius.ok_or_else(|| {
                SceneError::invalid(
                    "transport.radius",
                    "missing: the source radius R of eq 4.24 (m)",
                )
            })?;
            let (hi, why) = if free {
                (0.125 * dlx.min(dly), "1/8 of the domain side")
            } else {
                (
                    0.5 * lx.min(ly),
                    "half the unit cell: the source must fit in the middle cell",
                )
            };
            radius = in_range(
                "transport.radius",
                r,
                0.0,
                hi,
                &format!(" m (at most {why}, {hi:.3e} m, so the plume has room to spread)"),
            )?;
        }
    }
    let mut last = 0.0;
    for (k, &t) in tr.compare_times.iter().enumerate() {
        if !(t.is_finite() && t > last) {
            return Err(SceneError::invalid(
                &format!("transport.compare_times[{k}]"),
                format!("times must be finite, > 0 s and increasing; got {t}"),
            ));
        }
        last = t;
    }
    if tr.problem != TransportProblem::Diffusivity && tr.compare_times.is_empty() && !dispersion {
        return Err(SceneError::invalid(
            "transport.compare_times",
            "missing: the times (s) at which to compare with the exact solution",
        ));
    }
    let cells = if tr.problem == TransportProblem::Cell {
        [1, 1]
    } else {
        tr.cells
    };
    // a plume's asymptote needs a flow through a lattice or between plates
    let cell_problem = dispersion
        && (tr.problem == TransportProblem::Cell || (tr.asymptote && lattice != Lattice::Free));
    Ok(Solute {
        d0,
        beta: tr.beta,
        problem: tr.problem,
        half_width,
        radius,
        method: tr.method,
        coeff,
        interface: tr.interface,
        compare_times: tr.compare_times.clone(),
        cells,
        wall: tr.wall,
        source_cell,
        source_offset,
        start_at,
        duration,
        cell_problem,
        follow: tr.follow && dispersion,
    })
}
