//! Results as a person reads them: one named quantity a line, with its unit, and a word on what
//! it is where the name alone does not say. `--json` prints the same results for programs.

use poresph::analysis::{Diffusivity, Dispersion, Seepage, Tortuosity};
use poresph::data::{DiffusionSummary, PlumeScales, Porosity, RunSummary};

/// Lines of `label  value  (note)`, printed together so the columns line up.
#[derive(Default)]
pub struct Report {
    rows: Vec<(String, String, String)>,
    notes: Vec<String>,
}

impl Report {
    pub fn row(&mut self, label: &str, value: impl Into<String>) -> &mut Self {
        self.rows
            .push((label.to_string(), value.into(), String::new()));
        self
    }
    pub fn row_with(&mut self, label: &str, value: impl Into<String>, note: &str) -> &mut Self {
        self.rows
            .push((label.to_string(), value.into(), note.to_string()));
        self
    }
    /// A warning printed under the table.
    pub fn note(&mut self, text: impl Into<String>) -> &mut Self {
        self.notes.push(text.into());
        self
    }
    pub fn print(&self) {
        let w = self
            .rows
            .iter()
            .map(|r| r.0.chars().count())
            .max()
            .unwrap_or(0);
        let v = self
            .rows
            .iter()
            .filter(|r| !r.2.is_empty())
            .map(|r| r.1.chars().count())
            .max()
            .unwrap_or(0);
        for (label, value, note) in &self.rows {
            if note.is_empty() {
                println!("{label:<w$}  {value}");
            } else {
                println!("{label:<w$}  {value:<v$}  ({note})");
            }
        }
        for n in &self.notes {
            println!("note: {n}");
        }
    }
}

/// Five significant digits, fixed between 0.01 and 10^5, scientific outside.
pub fn sci(x: f64) -> String {
    if !x.is_finite() {
        return "not finite".to_string();
    }
    let a = x.abs();
    if a == 0.0 || (1e-2..1e5).contains(&a) {
        let decimals = if a == 0.0 {
            0
        } else {
            (4 - a.log10().floor() as i32).max(0) as usize
        };
        format!("{x:.decimals$}")
    } else {
        format!("{x:.4e}")
    }
}

/// A number with its unit; a non-finite one says so, with no unit.
pub fn qty(x: f64, unit: &str) -> String {
    if x.is_finite() {
        format!("{} {unit}", sci(x))
    } else {
        "not finite".to_string()
    }
}

fn percent(x: f64) -> String {
    format!("{:+.3}%", 100.0 * x)
}

fn porosity(r: &mut Report, p: &Porosity) {
    r.row_with(
        "porosity, nominal",
        format!("{:.4}", p.nominal),
        "of the geometry: the pore area over the cell area; report this one",
    );
    r.row_with(
        "porosity, represented",
        format!("{:.4}", p.represented),
        "the fluid particles' volume over the cell area: the medium the particles resolve",
    );
}

fn window(r: &mut Report, from: f64, to: f64) {
    r.row_with(
        "window",
        format!("{from:.4} to {to:.4} s"),
        "the records the fit uses: set it with --from / --to",
    );
}

/// The rows of a 3D permeability tensor: its nine components, principal values and axes.
fn tensor_3d(r: &mut Report, k: &poresph::data::PermeabilityTensor) {
    let Some(z) = &k.z else { return };
    let rows = [[k.xx, k.xy, z.xz], [k.yx, k.yy, z.yz], [z.zx, z.zy, z.zz]];
    let text: Vec<String> = rows
        .iter()
        .map(|row| format!("[{}, {}, {}]", sci(row[0]), sci(row[1]), sci(row[2])))
        .collect();
    r.row_with(
        "permeability tensor",
        format!("[{}] m^2", text.join(", ")),
        "three loads at right angles: K = (nu / F) sum_j U_j e_j",
    );
    let principal: Vec<String> = k.principal.iter().map(|&v| sci(v)).collect();
    r.row_with(
        "principal k1, k2, k3",
        format!("{} m^2", principal.join(", ")),
        "of the symmetric part",
    );
    if let Some(axes) = &k.axes {
        let a: Vec<String> = axes
            .iter()
            .map(|v| format!("({:.3}, {:.3}, {:.3})", v[0], v[1], v[2]))
            .collect();
        r.row_with(
            "principal axes",
            a.join(", "),
            "unit vectors, k1's first (an isotropic tensor's axes are arbitrary)",
        );
    }
    r.row_with(
        "asymmetry",
        format!("{:.2e}", k.asymmetry),
        "max |k_ij - k_ji| / k1: reciprocity, zero when converged",
    );
}

/// `run` of a flow or dispersion scene, and `analyze flow`.
pub fn flow(s: &RunSummary) -> Report {
    let mut r = Report::default();
    r.row("scene", s.scene.as_str());
    r.row(
        "particles",
        format!(
            "{} fluid, {} boundary",
            s.particles.fluid, s.particles.boundary
        ),
    );
    let wall = if s.wall_seconds.is_finite() {
        format!(", {:.1} s wall", s.wall_seconds)
    } else {
        String::new()
    };
    r.row(
        "run",
        format!("{} steps, {} s simulated{wall}", s.steps, sci(s.time)),
    );
    match s.steady_time {
        Some(t) if (t - s.time).abs() > 1e-12 * s.time.abs().max(1.0) => {
            r.row_with("steady state", format!("reached at t = {} s", sci(t)), "the flow results below are those of that time; the run went on for the tracers or the plume")
        }
        Some(t) => r.row("steady state", format!("reached at t = {} s", sci(t))),
        None => r.row_with("steady state", "not reached", "the flow results are those of the last record"),
    };
    let three_d = s.darcy_velocity.len() == 3;
    let components: Vec<String> = s.darcy_velocity.iter().map(|&v| sci(v)).collect();
    r.row_with(
        "Darcy velocity",
        format!("({}) m/s", components.join(", ")),
        if three_d {
            "superficial: the flux over the whole cell, x, y and z"
        } else {
            "superficial: the flux over the whole cell area, x and y"
        },
    );
    r.row("peak speed u_max", qty(s.u_max, "m/s"));
    match (s.permeability, s.hydraulic_conductivity) {
        (Some(k), Some(kh)) => {
            r.row_with("permeability k", qty(k, "m^2"), "nu v / F along the drive");
            r.row_with(
                "hydraulic conductivity",
                qty(kh, "m/s"),
                "k g / nu, g = 9.81 m/s^2: for water-like fluids, eq 3.59",
            );
        }
        _ => {
            r.row_with(
                "permeability k",
                "none",
                "no body force drives this flow (a plate-driven channel)",
            );
        }
    };
    if let Some(k) = s.permeability_tensor.as_ref().filter(|k| k.z.is_some()) {
        tensor_3d(&mut r, k);
    } else if let Some(k) = &s.permeability_tensor {
        r.row_with(
            "permeability tensor",
            format!(
                "[[{}, {}], [{}, {}]] m^2",
                sci(k.xx),
                sci(k.xy),
                sci(k.yx),
                sci(k.yy)
            ),
            "two loads at right angles: K = (nu / F) (U1 e1 + U2 e2)",
        );
        r.row_with(
            "principal k1, k2",
            format!(
                "{}, {} m^2 at {:.2} deg",
                sci(k.principal[0]),
                sci(k.principal[1]),
                k.theta_deg
            ),
            "of the symmetric part; the angle of k1 from +x",
        );
        r.row_with(
            "asymmetry",
            format!("{:.2e}", k.asymmetry),
            "|k_xy - k_yx| / k1: reciprocity, zero when converged",
        );
    }
    if let Some(m) = &s.medium {
        medium(&mut r, m);
    }
    if let Some(fd) = s.drag_dimensionless {
        r.row_with(
            if s.medium.is_some() {
                "drag of the solid"
            } else if three_d {
                "drag per sphere"
            } else {
                "drag per cylinder"
            },
            format!("{fd:.2}"),
            "F_d / mu v, dimensionless, eq 3.67",
        );
    }
    if let Some(k) = s.drag_k {
        r.row_with(
            "drag K",
            format!("{k:.4}"),
            "F / (6 pi mu a U) per sphere (Zick & Homsy 1982), F from the cell's momentum balance",
        );
    }
    if let Some(e) = s.darcy_check_error {
        r.row_with(
            "Darcy check",
            percent(e),
            "n_s k Fbar_d against the cell area, eq 3.70: a consistency check, not an accuracy",
        );
    }
    r.row_with("Reynolds number", format!("{:.4e}", s.reynolds), "eq 3.68");
    r.row_with(
        "Mach number",
        format!("{:.4e}", s.mach),
        "u_max / c, eq 3.69: keep it well under 0.1",
    );
    r.row_with(
        "largest density deviation",
        format!("{:.3}%", 100.0 * s.max_density_deviation),
        "the weak compressibility: about lambda of eq 3.21",
    );
    porosity(&mut r, &s.porosity);
    if let Some(e) = s.profile_error {
        r.row_with(
            "profile error",
            format!("{:.3}%", 100.0 * e),
            "of the peak velocity, against the series of eqs 3.64 / 3.66",
        );
    }
    let cell_only = s.transport.dispersion_tensor.is_some();
    if let (Some(c), true) = (&s.transport.cell_problem, cell_only) {
        cell_rows(&mut r, c);
    } else if let Some(d_l) = s.transport.d_l {
        r.row_with(
            "dispersion D_L",
            qty(d_l, "m^2/s"),
            "along the drive, eq 5.6 over the second half of the plume phase",
        );
        match s.transport.d_t {
            Some(d_t) => r.row_with("dispersion D_T", qty(d_t, "m^2/s"), "across the drive"),
            None => r.row_with(
                "dispersion D_T",
                "not measured",
                "a slab source: see the note",
            ),
        };
    }
    if let Some(v) = &s.transport.seepage_velocity {
        r.row_with(
            "seepage velocity v_s",
            qty(v.l, "m/s"),
            "of the plume: dM1/dt along the drive, eq 5.4",
        );
    }
    if let Some(p) = &s.transport.plume_scales {
        scales(&mut r, p);
    }
    if let Some(m0) = s.transport.plume_m0 {
        r.row_with(
            "solute M0",
            format!("{m0:.6}"),
            "of the released solute at the end: 1 when conserved",
        );
    }
    if let (Some(c), false) = (&s.transport.cell_problem, cell_only) {
        r.row_with(
            "long-time D_L",
            qty(c.d_l, "m^2/s"),
            &format!(
                "the cell problem's, what the plume's running D_L tends to ({:.4} d0)",
                c.d_l_over_d0
            ),
        );
    }
    if let Some(path) = &s.recording {
        r.row("recording", path.as_str());
    }
    for n in &s.notes {
        r.note(n.as_str());
    }
    r
}

fn scales(r: &mut Report, p: &PlumeScales) {
    r.row_with(
        "Peclet number Pe",
        format!("{:.4}", p.peclet),
        &format!("v_s l / d0, l = {} m", sci(p.peclet_length)),
    );
    r.row("D_L / d0", format!("{:.4}", p.d_l_over_d0));
    if let Some(x) = p.d_t_over_d0 {
        r.row("D_T / d0", format!("{x:.4}"));
    }
    r.row_with(
        "dispersivity alpha_L",
        qty(p.dispersivity, "m"),
        "D_L / v_s, molecular diffusion included",
    );
}

pub fn tortuosity(t: &Tortuosity) -> Report {
    let mut r = Report::default();
    r.row_with(
        "tortuosity T",
        format!("{:.5}", t.tortuosity),
        "path length over displacement along the drive at the last record, eq 5.16",
    );
    r.row("at time", qty(t.time, "s"));
    r.row("tracers", t.tracers.to_string());
    r
}

pub fn seepage(s: &Seepage) -> Report {
    let mut r = Report::default();
    r.row_with(
        "seepage velocity v_s",
        qty(s.seepage_velocity.l, "m/s"),
        "dM1/dt along the drive by least squares (eq 5.4), times the particles' share of the pore",
    );
    r.row_with(
        "  share of the pore",
        format!("{:.4}", s.represented_share),
        "represented over nominal porosity: the rest is the wall layer, at rest to first order",
    );
    r.row_with(
        "  across the drive",
        qty(s.seepage_velocity.t, "m/s"),
        "0 for a flow that follows the force",
    );
    if let Some(t2) = s.seepage_velocity.t2 {
        r.row_with(
            "  across the drive, T2",
            qty(t2, "m/s"),
            "the second direction across (3D: T1 then T2, the first axes after the drive's)",
        );
    }
    r.row_with(
        "Darcy velocity",
        qty(s.darcy_velocity.l, "m/s"),
        "mean over the window, along the drive",
    );
    r.row_with(
        "effective porosity n_eff",
        format!("{:.4}", s.effective_porosity),
        "v / v_s, eq 5.17: the share of the cell that carries the flow",
    );
    window(&mut r, s.from, s.to);
    r
}

pub fn dispersion(
    d: &Dispersion,
    scales_of_plume: Option<&PlumeScales>,
    d_t: Option<f64>,
    running: &[poresph::analysis::RunningWindow],
    approach: Option<&poresph::analysis::Approach>,
) -> Report {
    let mut r = Report::default();
    r.row_with(
        "D_L",
        qty(d.d_l, "m^2/s"),
        "along the drive: half the least-squares slope of M2_L, eq 5.6",
    );
    match d_t {
        Some(d_t) => r.row_with("D_T", qty(d_t, "m^2/s"), "across the drive"),
        None => r.row_with("D_T", "not measured", "a slab source: see the note"),
    };
    if let Some(d_t2) = d.d_t2 {
        r.row_with(
            "D_T2",
            qty(d_t2, "m^2/s"),
            "across the drive, the second direction (3D; D_T is along T1)",
        );
    }
    if let Some(p) = scales_of_plume {
        scales(&mut r, p);
    }
    let slope = |s: f64, c: f64| {
        if s.is_finite() {
            format!("{s:.3} (r = {c:.4})")
        } else {
            "not measured (no growth to fit)".to_string()
        }
    };
    r.row_with(
        "growth exponent, L",
        slope(d.slope, d.r),
        "log-log slope of M2_L - M2_L at tagging, eq 5.18: 1 Fickian, 2 ballistic",
    );
    r.row_with(
        "growth exponent, T",
        slope(d.slope_t, d.r_t),
        "the same across the drive",
    );
    if let (Some(s2), Some(r2)) = (d.slope_t2, d.r_t2) {
        r.row_with(
            "growth exponent, T2",
            slope(s2, r2),
            "the same along the second direction across",
        );
    }
    r.row_with(
        "exponent of M2_L itself",
        slope(d.slope_m2, d.r_m2),
        "includes the spread at tagging",
    );
    r.row_with(
        "M0",
        format!("{:.6}", d.m0),
        "the zeroth moment at the end: 1 when all solute or tracers are counted",
    );
    window(&mut r, d.from, d.to);
    for (k, w) in running.iter().enumerate() {
        let name = format!(
            "D_L over {}-{} s",
            crate::report::short(w.from),
            crate::report::short(w.to)
        );
        if k == 0 {
            r.row_with(
                &name,
                qty(w.d_l, "m^2/s"),
                "the running coefficient: eq 5.6 over windows of the time since release",
            );
        } else {
            r.row(&name, qty(w.d_l, "m^2/s"));
        }
    }
    if let Some(c) = approach.and_then(|a| a.d_l_cell) {
        r.row_with(
            "cell problem D_L",
            qty(c, "m^2/s"),
            "the long-time coefficient of the same cell (recorded at release)",
        );
    }
    for n in &d.notes {
        r.note(n.as_str());
    }
    r
}

/// Rows on a pixel medium.
fn medium(r: &mut Report, m: &poresph::data::MediumReport) {
    let t = |v: Option<f64>| v.map_or("none".to_string(), |t| qty(t, "m"));
    r.row_with(
        "medium",
        format!(
            "{} x {} pixels of {}{}",
            m.width_px,
            m.height_px,
            qty(m.pixel_size, "m"),
            if m.mirrored { ", mirrored" } else { "" }
        ),
        "x along the columns, y up the rows (row 0 is the top)",
    );
    r.row_with(
        "porosity of the picture",
        format!(
            "{:.4} nominal, {:.4} connected",
            m.nominal_porosity, m.effective_porosity
        ),
        &format!("{} closed pores filled", m.isolated_pores),
    );
    r.row_with(
        "critical throat x, y",
        format!("{}, {}", t(m.throat[0]), t(m.throat[1])),
        "the widest opening a path across must pass",
    );
}

/// `converge`: the rungs and the extrapolated results with their error estimates.
pub fn ladder(l: &poresph::study::converge::Ladder) -> Report {
    let mut r = Report::default();
    r.row("scene", l.scene.as_str());
    for (k, rung) in l.rungs.iter().enumerate() {
        let values: Vec<String> = rung
            .values
            .iter()
            .map(|(n, v)| format!("{n} {}", sci(*v)))
            .collect();
        r.row(
            &format!("rung {} ({} across the {})", k + 1, rung.across, l.length),
            format!(
                "{} particles, {:.1} s: {}",
                rung.particles,
                rung.wall_seconds,
                values.join(", ")
            ),
        );
    }
    for (name, e) in &l.result.estimates {
        r.row_with(
            name,
            format!(
                "{} +- {} ({:.2}%)",
                sci(e.limit),
                sci(e.error),
                100.0 * e.relative_error
            ),
            &format!(
                "order {:.2}{}, finest {}",
                e.order,
                if e.observed { " observed" } else { " assumed" },
                sci(e.finest)
            ),
        );
    }
    r.row_with(
        "target",
        format!(
            "{:.2}%: {}",
            100.0 * l.result.target,
            if l.result.met { "met" } else { "NOT met" }
        ),
        "estimated error of every result relative to its scale",
    );
    for n in &l.result.notes {
        r.note(n.clone());
    }
    r
}

/// A d* tensor as rows: [[xx, xy], [yx, yy]] in the plane, the nine entries in space.
fn d_star_rows(d: &poresph::data::DStar) -> String {
    let rows: Vec<String> = match d.z {
        Some(z) => [[d.xx, d.xy, z.xz], [d.yx, d.yy, z.yz], [z.zx, z.zy, z.zz]]
            .iter()
            .map(|r| format!("[{:.5}, {:.5}, {:.5}]", r[0], r[1], r[2]))
            .collect(),
        None => vec![
            format!("[{:.5}, {:.5}]", d.xx, d.xy),
            format!("[{:.5}, {:.5}]", d.yx, d.yy),
        ],
    };
    format!("[{}]", rows.join(", "))
}

/// Principal values as "a, b" (or "a, b, c"), five decimals.
fn principal_list(p: &[f64]) -> String {
    p.iter()
        .map(|v| format!("{v:.5}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Principal axes of a 3D tensor as "(x, y, z)" unit vectors.
fn axes_list(axes: &[[f64; 3]]) -> String {
    axes.iter()
        .map(|a| format!("({:.3}, {:.3}, {:.3})", a[0], a[1], a[2]))
        .collect::<Vec<_>>()
        .join(", ")
}

pub fn diffusivity(d: &Diffusivity) -> Report {
    let mut r = Report::default();
    r.row_with(
        "d*",
        d_star_rows(&d.d_star),
        "effective over molecular diffusivity, eq 4.16",
    );
    let names = if d.principal.len() == 3 {
        "principal values d1, d2, d3"
    } else {
        "principal values d1, d2"
    };
    r.row_with(names, principal_list(&d.principal), "eq 2.49");
    if let Some(t) = d.theta_deg {
        r.row_with("angle of d1", format!("{t:.2} deg"), "from +x, eq 2.50");
    }
    if let Some(axes) = &d.axes {
        r.row_with(
            "principal axes",
            axes_list(axes),
            "unit vectors, d1's first",
        );
    }
    r.row("at", format!("t = {} s, step {}", sci(d.time), d.step));
    r.row_with(
        "converged",
        if d.converged { "yes" } else { "no" },
        "the run's own test: a steady event or a finished direct solve",
    );
    match d.last_change {
        Some(c) => r.row_with("last change", format!("{:.2e}", c), "largest change of a component over the last window, relative to the largest diagonal entry"),
        None => r.row_with("last change", "not measured", "fewer than two records"),
    };
    r.row("records", d.records.to_string());
    r
}

/// `run` of a diffusion scene.
pub fn diffusion(s: &DiffusionSummary) -> Report {
    let mut r = Report::default();
    r.row("scene", s.scene.as_str());
    r.row(
        "problem",
        format!("{:?}, solved by {:?}", s.problem, s.method).to_lowercase(),
    );
    r.row(
        "particles",
        format!(
            "{} fluid, {} boundary ({} carry concentration)",
            s.particles.fluid, s.particles.boundary, s.carriers
        ),
    );
    r.row(
        "run",
        format!(
            "{} steps, {} s simulated, {:.1} s wall",
            s.steps,
            sci(s.time),
            s.wall_seconds
        ),
    );
    r.row("molecular diffusivity d0", qty(s.d0, "m^2/s"));
    if s.beta != 0.0 {
        r.row_with(
            "solid diffusivity beta",
            format!("{}", s.beta),
            "over d0 (composite medium)",
        );
    }
    if let Some(d) = &s.d_star {
        r.row_with(
            "d*",
            d_star_rows(d),
            "effective over molecular diffusivity, eq 4.16",
        );
    }
    if let (Some(p), Some(t)) = (&s.principal, s.theta_deg) {
        r.row_with(
            "principal values d1, d2",
            principal_list(p),
            &format!("d1 at {t:.2} deg from +x, eqs 2.49-2.50"),
        );
    }
    if let (Some(p), Some(axes)) = (&s.principal, &s.axes) {
        r.row_with(
            "principal values d1, d2, d3",
            principal_list(p),
            &format!("along {}", axes_list(axes)),
        );
    }
    if let Some(f) = &s.formation_factor {
        if let [f1, f2] = f[..] {
            r.row_with(
                "formation factor F1, F2",
                format!("{f1:.4}, {f2:.4}"),
                "1 / (n d*) along d1 and d2: d0 over the effective diffusivity",
            );
        } else {
            r.row_with(
                "formation factor F1, F2, F3",
                f.iter()
                    .map(|v| format!("{v:.4}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                "1 / (n d*) along d1, d2, d3: d0 over the effective diffusivity",
            );
        }
    }
    if let Some(t) = &s.diffusive_tortuosity {
        let labels = if t.len() == 2 {
            "tau1, tau2"
        } else {
            "tau1, tau2, tau3"
        };
        r.row_with(
            &format!("diffusive tortuosity {labels}"),
            t.iter()
                .map(|v| format!("{v:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
            "n F = 1 / d* along the same axes (PoreSpy's tortuosity_fd; not the tracers' eq 5.16)",
        );
    }
    if let Some(m) = &s.medium {
        medium(&mut r, m);
    }

    if let Some(e) = s.d_star_estimator {
        r.row("estimator", e);
    }
    r.row_with(
        "converged",
        if s.converged { "yes" } else { "no" },
        "time stepping: d* settled to time.steady_tol; direct: the solver met its tolerance",
    );
    if let Some(it) = &s.iterations {
        r.row("CG iterations", format!("{it:?}"));
    }
    r.row_with(
        "solute change",
        format!("{:.2e}", s.m0_change),
        "relative change of the total over the run",
    );
    for c in &s.profile_checks {
        r.row_with(
            &format!("profile error at {} s", sci(c.time)),
            format!("{:.3}%", 100.0 * c.error),
            "max |C - C_exact| / C0, eqs 4.22 / 4.24",
        );
    }
    if let Some(m) = &s.moments {
        r.row_with(
            "D from the moments",
            format!("({}, {}) m^2/s", sci(m.d[0]), sci(m.d[1])),
            "x and y, eq 5.6, section 5.4",
        );
        r.row(
            "d* from the moments",
            format!("({:.5}, {:.5})", m.d_star[0], m.d_star[1]),
        );
        window(&mut r, m.from, m.to);
    }
    porosity(&mut r, &s.porosity);
    if let Some(path) = &s.recording {
        r.row("recording", path.as_str());
    }
    r
}

fn key_summary(k: &poresph::scene::KeyDoc) -> String {
    let mut parts = vec![k.kind.clone()];
    if k.required {
        parts.push("required".into());
    }
    if let Some(d) = &k.default {
        parts.push(format!("default {d}"));
    }
    parts.join(", ")
}

/// `poresph scene keys`: each key, its kind and default, then its meaning indented.
pub fn keys_text(keys: &[poresph::scene::KeyDoc]) -> String {
    let mut out = String::new();
    for k in keys {
        if k.kind == "table" {
            out.push_str(&format!(
                "\n[{}]{}\n",
                k.key,
                if k.required { "  (required)" } else { "" }
            ));
            if !k.meaning.is_empty() {
                out.push_str(&format!("    {}\n", k.meaning));
            }
            continue;
        }
        out.push_str(&format!("{}  ({})\n", k.key, key_summary(k)));
        if !k.meaning.is_empty() {
            out.push_str(&format!("    {}\n", k.meaning));
        }
        for (c, m) in k.choices.iter().filter(|c| !c.1.is_empty()) {
            out.push_str(&format!("      \"{c}\": {m}\n"));
        }
    }
    out.trim_start().to_string()
}

/// The same as a Markdown table (docs/scenes.md holds its output).
pub fn keys_markdown(keys: &[poresph::scene::KeyDoc]) -> String {
    let mut out = String::from("| key | type, default | meaning |\n| --- | --- | --- |\n");
    for k in keys {
        let mut meaning = k.meaning.clone();
        for (c, m) in k.choices.iter().filter(|c| !c.1.is_empty()) {
            meaning.push_str(&format!(" `\"{c}\"`: {m}"));
        }
        let key = if k.kind == "table" {
            format!("`[{}]`", k.key)
        } else {
            format!("`{}`", k.key)
        };
        out.push_str(&format!(
            "| {key} | {} | {} |\n",
            key_summary(k).replace('|', "\\|"),
            meaning.replace('|', "\\|")
        ));
    }
    out
}

/// A number as a person writes it (at most six significant digits).
pub fn short(x: f64) -> String {
    poresph::data::short_number(x)
}

/// The rows of a cell problem's long-time dispersion, as `run` and `analyze cell` print it
/// (the solve time where it is known: a recording does not hold it).
fn cell_rows(r: &mut Report, c: &poresph::data::CellDispersion) {
    let t = &c.dispersion_tensor;
    r.row_with(
        "dispersion D_L",
        qty(c.d_l, "m^2/s"),
        "long-time, along the mean pore velocity: the cell problem (Brenner 1980)",
    );
    r.row_with(
        "dispersion D_T",
        qty(c.d_t, "m^2/s"),
        "long-time, across it (between plates: d0, along the plates normal to the flow)",
    );
    if let (Some(d_t2), Some(ratio)) = (c.d_t2, c.d_t2_over_d0) {
        r.row_with(
            "dispersion D_T2",
            qty(d_t2, "m^2/s"),
            "long-time, across it along the second direction (3D; D_T is along T1)",
        );
        r.row_with(
            "D_L / d0, D_T / d0, D_T2 / d0",
            format!("{:.5}, {:.5}, {ratio:.5}", c.d_l_over_d0, c.d_t_over_d0),
            &format!("d0 = {} m^2/s", sci(c.d0)),
        );
    } else {
        r.row_with(
            "D_L / d0, D_T / d0",
            format!("{:.5}, {:.5}", c.d_l_over_d0, c.d_t_over_d0),
            &format!("d0 = {} m^2/s", sci(c.d0)),
        );
    }
    let tensor = if t.z.is_some() {
        let rows = t
            .matrix::<3>()
            .map(|row| format!("[{}]", row.map(sci).join(", ")));
        format!("[{}] m^2/s", rows.join(", "))
    } else {
        format!(
            "[[{}, {}], [{}, {}]] m^2/s",
            sci(t.xx),
            sci(t.xy),
            sci(t.yx),
            sci(t.yy)
        )
    };
    r.row_with(
        "tensor D*",
        tensor,
        "flux along i per unit mean gradient along j",
    );
    r.row_with(
        "Peclet number Pe",
        format!("{:.4}", c.peclet),
        &format!(
            "v_s l / d0, l = {} m; v_s L / d0 = {:.4}",
            sci(c.peclet_length),
            c.peclet_cell
        ),
    );
    r.row_with(
        "grid Peclet number",
        format!("{:.3}", c.grid_peclet),
        "max |u| dx / d0: above 20 resolution-limited, above 100 unreliable",
    );
    let solved = if c.solve_seconds.is_finite() {
        format!(", solved in {:.2} s", c.solve_seconds)
    } else {
        String::new()
    };
    r.row_with(
        "cell problem",
        format!("{} advection{solved}", c.advection.name()),
        &format!("solvability {:.1e}", c.solvability),
    );
}

/// `analyze cell`.
pub fn cell(summary: &poresph::analysis::CellSummary) -> Report {
    let mut r = Report::default();
    let c = &summary.dispersion;
    cell_rows(&mut r, c);
    let listed = |v: &[f64]| v.iter().map(|&x| sci(x)).collect::<Vec<_>>().join(", ");
    r.row_with(
        "mean pore velocity",
        format!("[{}] m/s", listed(&c.mean_velocity)),
        "v_s, over the carriers",
    );
    let names = ["b_x", "b_y", "b_z"][..summary.b_rms.len()].join(", ");
    r.row_with(
        &format!("rms of {names}"),
        format!("{} m", listed(&summary.b_rms)),
        &format!(
            "over {} carriers; --csv FILE writes the fields",
            summary.carriers
        ),
    );
    r
}

/// `characterize`: each run's own report under a heading, then the headline results together.
pub fn characterization(c: &poresph::study::characterize::Characterization) {
    println!("== flow: the permeability tensor ==");
    flow(&c.flow).print();
    println!("\n== diffusion: the diffusivity tensor and the formation factor ==");
    diffusion(&c.diffusion).print();
    if let Some(d) = &c.dispersion {
        println!("\n== dispersion: the cell problem ==");
        flow(d).print();
    }
    println!("\n== {} ({}) ==", c.image, c.medium);
    let mut r = Report::default();
    r.row_with(
        "porosity",
        format!(
            "{:.4} nominal, {:.4} represented",
            c.flow.porosity.nominal, c.flow.porosity.represented
        ),
        "the pore over the cell; the fluid particles' volume over the cell",
    );
    if let Some(k) = &c.flow.permeability_tensor {
        r.row_with(
            "permeability, principal",
            k.principal
                .iter()
                .map(|&v| sci(v))
                .collect::<Vec<_>>()
                .join(", "),
            "m^2, the tensor's eigenvalues, largest first",
        );
        match &k.axes {
            Some(axes) => r.row("  along", axes_list(axes)),
            None => r.row_with(
                "  along",
                format!("{:.2} deg", k.theta_deg),
                "the first's angle from +x",
            ),
        };
        r.row_with(
            "  asymmetry",
            format!("{:.1e}", k.asymmetry),
            "|k_ij - k_ji| over the largest entry",
        );
    }
    if let Some(f) = &c.diffusion.formation_factor {
        r.row_with(
            "formation factor F",
            f.iter().map(|&v| sci(v)).collect::<Vec<_>>().join(", "),
            "1 / (n d*) along the principal axes of d*",
        );
    }
    if let Some(t) = &c.diffusion.diffusive_tortuosity {
        r.row_with(
            "diffusive tortuosity",
            t.iter().map(|&v| sci(v)).collect::<Vec<_>>().join(", "),
            "n F = 1 / d* along the same axes",
        );
    }
    if let Some(p) = &c.diffusion.principal {
        r.row_with("d*, principal", principal_list(p), "eq 2.49");
    }
    if let Some(cell) = c
        .dispersion
        .as_ref()
        .and_then(|d| d.transport.cell_problem.as_ref())
    {
        let mut ratios = format!("{:.4}, {:.4}", cell.d_l_over_d0, cell.d_t_over_d0);
        let mut label = "D_L / d0, D_T / d0".to_string();
        if let Some(t2) = cell.d_t2_over_d0 {
            ratios += &format!(", {t2:.4}");
            label += ", D_T2 / d0";
        }
        r.row_with(
            &label,
            ratios,
            &format!(
                "long-time, at Pe = {:.4} (asked {}), d0 = {} m^2/s",
                cell.peclet,
                c.peclet_asked.map_or("-".into(), sci),
                sci(cell.d0)
            ),
        );
    }
    let recordings: Vec<&str> = [Some(&c.flow.recording), Some(&c.diffusion.recording)]
        .into_iter()
        .flatten()
        .chain(c.dispersion.as_ref().map(|d| &d.recording))
        .filter_map(|p| p.as_deref())
        .collect();
    if !recordings.is_empty() {
        r.row("recordings", recordings.join(", "));
    }
    r.row("wall", format!("{:.1} s for the runs", c.wall_seconds));
    r.print();
}
