//! Validation of a [`SceneFile`] into a [`Resolved`] scene: every derived number, every
//! range checked, each error naming the field and the allowed range.

use super::media::MediumSpec;
use super::*;
use std::f64::consts::PI;

/// The validated `[transport]` table (chapter 4).
#[derive(Debug, Clone, PartialEq)]
pub struct Solute {
    pub d0: f64,
    pub beta: f64,
    pub problem: TransportProblem,
    pub half_width: f64,
    pub radius: f64,
    pub method: SolveMethod,
    pub coeff: f64,
    pub interface: InterfaceMean,
    pub compare_times: Vec<f64>,
    pub cells: [u32; 2],
    pub wall: WallModel,
    pub source_cell: [u32; 2],
    /// From the middle of the source cell, m.
    pub source_offset: [f64; 2],
    pub start_at: Option<f64>,
    pub duration: f64,
    /// Solve the cell problem (the plume's asymptote, or the whole job for problem = "cell").
    pub cell_problem: bool,
    /// The concentration domain follows the plume (`transport.follow`).
    pub follow: bool,
}

impl Solute {
    /// Whether d* comes from the solute the particles exchange (composite media, and the
    /// renormalised wall model) rather than the corrected gradient of eqs 4.19-4.21.
    pub fn d_star_is_flux(&self) -> bool {
        self.composite() || self.wall == WallModel::Renormalised
    }
}

impl Solute {
    /// Impermeable solids with the renormalised wall model: no boundary particles.
    pub fn fluid_fills_pore(&self) -> bool {
        !self.composite() && self.wall == WallModel::Renormalised
    }
    /// Solids carry concentration (composite media, section 4.4.3).
    pub fn composite(&self) -> bool {
        self.beta > 0.0
    }
    /// The largest diffusivity present (eq 4.4).
    pub fn d_max(&self) -> f64 {
        self.d0 * self.beta.max(1.0)
    }
}

/// A validated scene with all derived quantities.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// The scene after overrides, as it would be written back to TOML.
    pub file: SceneFile,
    pub name: String,
    pub physics: Physics,
    /// Concentration transport, for physics = "diffusion".
    pub transport: Option<Solute>,
    pub lattice: Lattice,
    /// Periodic cell lengths (x, y); for a channel y is the plate spacing and not periodic.
    pub lx: f64,
    pub ly: f64,
    pub inclusions: Vec<Inclusion>,
    pub rho0: f64,
    pub nu: f64,
    /// Sound speed and where it came from.
    pub c: f64,
    pub sound_speed_source: SoundSpeedSource,
    /// Length scale L of eq 3.20 (the cell length, or the plate spacing).
    pub length_scale: f64,
    /// Density variation lambda of eq 3.21 the sound speed aims at (fluid.lambda, default 1%).
    pub lambda: f64,
    /// Body force vector, m/s^2.
    pub force: [f64; 2],
    /// Upper-plate velocity (channel).
    pub wall_velocity: f64,
    pub dx: f64,
    pub h: f64,
    pub kernel: KernelKind,
    pub numerics: NumericsSpec,
    pub end_time: Option<f64>,
    pub max_steps: Option<u64>,
    pub steady_tol: Option<f64>,
    pub steady_window: f64,
    pub diagnostics_every: u32,
    /// The pore share the particles fill (for a pixel medium the connected pore: isolated pores
    /// are filled with solid, see `medium`).
    pub nominal_porosity: f64,
    /// Narrowest gap between solids (the plate spacing for a channel; a pixel medium's critical
    /// throat along the drive), metres.
    pub throat: f64,
    /// The smallest feature (`resolution.length = "feature"`): the narrower of the throat and
    /// the smallest radius of curvature of a solid, m.
    pub feature: f64,
    /// The checked picture of a lattice = "image" scene.
    pub medium: Option<std::sync::Arc<media::PixelMedium>>,
    /// Run the second load for the permeability tensor (drive.tensor).
    pub tensor: bool,
    /// Length in the Reynolds number: 2R (eq 3.68), a for ellipses, L for channels (eq 3.65).
    pub reynolds_length: f64,
}

/// The low-resolution flow scene of a pre-run for eq 3.22: `across` particles across, no
/// tracers or concentration, the sound speed of eq 3.20.
/// A run's size estimated before it starts ([`Resolved::footprint`]).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Footprint {
    pub particles: f64,
    pub pairs: f64,
    pub bytes: f64,
}

impl Footprint {
    /// Bytes per particle: the struct of arrays, cell lists, the recorder's snapshot buffers.
    pub const PARTICLE_BYTES: f64 = 1000.0;
    /// Bytes per neighbour pair: the Verlet list and the cached kernel values.
    pub const PAIR_BYTES: f64 = 64.0;
    /// More bytes per pair for the steady solve: its sparse matrices and their factor.
    pub const STEADY_PAIR_BYTES: f64 = 400.0;
}

pub fn prerun_scene(file: &SceneFile, across: u32) -> Result<Resolved, SceneError> {
    let mut file = file.clone();
    file.resolution.across = Some(across);
    file.resolution.dx = None;
    file.tracers = None;
    file.physics = crate::scene::Physics::Flow;
    file.transport = None;
    if let Some(f) = file.fluid.as_mut() {
        f.prerun_across = None;
    }
    Resolved::from_file(file)
}

/// The sound speed of eq 3.20: c^2 = max(U^2 / lambda, nu U / (L lambda), F L' / lambda), so
/// that the density varies by about lambda (eq 3.21). `force_length` is F L' : F times the
/// cell length for eq 3.20 itself, F times the measured Delta L for eq 3.22.
pub fn sound_speed_eq_3_20(u: f64, nu: f64, length: f64, force_length: f64, lambda: f64) -> f64 {
    let c2 = (u * u / lambda)
        .max(nu * u / (length * lambda))
        .max(force_length / lambda);
    c2.sqrt()
}

fn positive(field: &str, v: f64, unit: &str) -> Result<f64, SceneError> {
    // a length beyond these is a typo (a pore of 1e-300 m, a pixel of 1e300 m), and its
    // squares overflow the arithmetic that sizes a run
    let length = unit == "m" || unit.starts_with("m (");
    if length && v.is_finite() && v > 0.0 && !(LENGTH_MIN..=LENGTH_MAX).contains(&v) {
        Err(SceneError::invalid(
            field,
            format!("must lie in [{LENGTH_MIN:e}, {LENGTH_MAX:e}] {unit}; got {v}"),
        ))
    } else if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SceneError::invalid(
            field,
            format!("must be a finite number > 0 {unit}; got {v}"),
        ))
    }
}

/// Lengths a scene may give, m: a nanometre pore to a kilometre cell.
const LENGTH_MIN: f64 = 1e-9;
const LENGTH_MAX: f64 = 1e3;

fn in_range(field: &str, v: f64, lo: f64, hi: f64, why: &str) -> Result<f64, SceneError> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(v)
    } else {
        Err(SceneError::invalid(
            field,
            format!("must lie in ({lo}, {hi}]{why}; got {v}"),
        ))
    }
}

/// The pore share of a lattice's cell: 0 leaves no pore, 1 no inclusion.
fn porosity_in_range(p: f64) -> Result<f64, SceneError> {
    if p.is_finite() && p > 0.0 && p < 1.0 {
        Ok(p)
    } else {
        Err(SceneError::invalid("geometry.porosity", format!("must lie in (0, 1) (the pore share of the cell; a lattice needs inclusions); got {p}")))
    }
}

impl Resolved {
    pub fn from_file(mut file: SceneFile) -> Result<Self, SceneError> {
        // a flow scene given a cell problem (`--set transport.problem=cell`) becomes a
        // dispersion scene: the cell problem is solved in its steady flow
        if file.physics == Physics::Flow
            && file
                .transport
                .as_ref()
                .is_some_and(|t| t.problem == TransportProblem::Cell)
        {
            file.physics = Physics::Dispersion;
        }
        let diffusion = file.physics == Physics::Diffusion;
        let dispersion = file.physics == Physics::Dispersion;
        let image = image_cell(&file)?;
        let g_sized = match &image {
            Some(m) => GeometrySpec {
                cell: Some(m.raster.nx as f64 * m.raster.pixel),
                ..file.geometry.clone()
            },
            None => size_by_specific_surface(&file.geometry)?,
        };
        let g = &g_sized;
        let cell = positive("geometry.cell", g.cell.unwrap_or(f64::NAN), "m")?;
        let fluid =
            match (&file.fluid, diffusion) {
                (Some(f), _) => f.clone(),
                (None, true) => FluidSpec {
                    rho0: 1000.0,
                    nu: 0.0,
                    sound_speed: None,
                    velocity_scale: None,
                    lambda: None,
                    initial_density: None,
                    prerun_across: None,
                },
                (None, false) => return Err(SceneError::invalid(
                    "fluid",
                    "missing: a flow scene needs a [fluid] table with rho0 (kg/m^3) and nu (m^2/s)",
                )),
            };
        let rho0 = positive("fluid.rho0", fluid.rho0, "kg/m^3")?;
        let nu = if diffusion {
            fluid.nu
        } else {
            positive("fluid.nu", fluid.nu, "m^2/s")?
        };
        if g.height.is_some() && g.lattice != Lattice::Free {
            return Err(SceneError::invalid(
                "geometry.height",
                "only for lattice = \"free\" (the other cells have fixed shapes)",
            ));
        }
        let (
            CellGeometry {
                lx,
                ly,
                shape,
                inclusions,
                nominal_porosity,
                throat,
            },
            medium,
        ) = match image {
            Some(m) => image_geometry(&file, m)?,
            None => (resolve_cell(g, cell)?, None),
        };
        let feature = match shape {
            Some(Shape::Circle { r }) => throat.min(r),
            Some(Shape::Ellipse { a, b, .. }) => throat.min(b * b / a),
            None => throat,
        };
        let Spacing { lx, dx, h } =
            resolve_spacing(&file, g.lattice, cell, throat, feature, lx, ly)?;
        // solid islands smaller than a particle are dropped now that the particle is known
        let (nominal_porosity, throat, medium) = match medium {
            Some(m) if m.report.smallest_solid < dx * dx => {
                let spec = MediumSpec {
                    min_island: dx * dx,
                    ..medium_spec(&file)?
                };
                let (c, m) = image_geometry(&file, media::load_medium_cached(&spec)?)?;
                (c.nominal_porosity, c.throat, m)
            }
            m => (nominal_porosity, throat, m),
        };
        let (force, wall_velocity) = resolve_drive(&file.drive, g.lattice, diffusion)?;
        let tensor = match file.drive.tensor {
            Some(true) if g.lattice == Lattice::Channel || g.lattice == Lattice::Free || file.physics != Physics::Flow || wall_velocity != 0.0 => {
                return Err(SceneError::invalid("drive.tensor", "only for flow scenes of arrays and pictures driven by a body force (a dispersion tensor comes from transport.problem = \"cell\")"))
            }
            _ => tensor_requested(&file),
        };
        let length_scale = cell;
        let (c, sound_speed_source, lambda) = resolve_sound_speed(
            &file,
            &fluid,
            diffusion,
            nu,
            throat,
            wall_velocity,
            length_scale,
        )?;
        check_numerics(&file, dispersion)?;
        let n = &file.numerics;
        // Concentration transport (chapter 4).
        let transport = match (&file.transport, diffusion || dispersion) {
            (None, true) => return Err(SceneError::invalid("transport", "missing: physics = \"diffusion\" or \"dispersion\" needs a [transport] table (d0, problem)")),
            (Some(_), false) => return Err(SceneError::invalid("transport", "only with physics = \"diffusion\" or \"dispersion\" (a flow scene carries no concentration)")),
            (None, false) => None,
            (Some(tr), true) => Some(resolve_transport(tr, g.lattice, lx, ly, n.unchecked_coefficients, dispersion)?),
        };
        if (diffusion || dispersion) && file.tracers.is_some() {
            return Err(SceneError::invalid("tracers", "tracers are for flow scenes (a diffusion scene moves no particle; a dispersion scene carries a concentration instead)"));
        }
        if let Some(tr) = transport.as_ref() {
            check_source_holds_fluid(tr, &inclusions, lx, ly)?;
        }
        if let Some(tr) = transport.as_ref().filter(|_| dispersion) {
            check_slab_follows_the_flow(tr, force)?;
            if tr.start_at.is_none() && file.time.steady_tol.is_none() {
                return Err(SceneError::invalid(
                    "transport.start_at",
                    "missing: give the release time, or time.steady_tol to release at steady state",
                ));
            }
        }

        let t = &file.time;
        let (end_time, steady_window) =
            resolve_time(&file, transport.as_ref(), diffusion, nu, length_scale)?;
        check_record_and_tracers(&file)?;
        let r = &file.resolution;

        let reynolds_length = match shape {
            None if medium.is_some() => throat,
            None => cell,
            Some(Shape::Circle { r }) => 2.0 * r,
            Some(Shape::Ellipse { a, .. }) => a,
        };

        Ok(Resolved {
            name: file.name.clone(),
            physics: file.physics,
            transport,
            lattice: g.lattice,
            lx,
            ly,
            inclusions,
            rho0,
            nu,
            c,
            sound_speed_source,
            length_scale,
            lambda,
            force,
            wall_velocity,
            dx,
            h,
            kernel: r.kernel,
            numerics: n.clone(),
            end_time,
            max_steps: t.max_steps,
            steady_tol: t.steady_tol,
            steady_window,
            diagnostics_every: file.record.diagnostics_every,
            nominal_porosity,
            throat,
            reynolds_length,
            medium,
            tensor,
            feature,
            file,
        })
    }

    /// What particle placement needs of this scene.
    pub fn placement(&self) -> crate::geometry::PlacementSpec<'_> {
        // Boundary layers reach two kernel supports into the solid, or fill it for composite
        // media, whose solid particles carry concentration (section 4.4.3). Diffusion with
        // impermeable solids needs no boundary particles (solute moves between fluid particles
        // only): the fluid lattice then fills the pore up to the surface.
        let fill = self.transport.as_ref().is_some_and(|t| t.composite());
        crate::geometry::PlacementSpec {
            rho0: self.rho0,
            dx: self.dx,
            lx: self.lx,
            ly: self.ly,
            channel: self.is_channel(),
            wall_velocity: self.wall_velocity,
            inclusions: &self.inclusions,
            raster: self.medium.as_ref().map(|m| m.field.clone()),
            boundary_depth: if fill {
                f64::INFINITY
            } else {
                2.0 * self.support()
            },
            fluid_only: self.physics == Physics::Diffusion
                && self
                    .transport
                    .as_ref()
                    .is_some_and(|t| t.fluid_fills_pore()),
        }
    }

    /// What the flow results need of this scene.
    pub fn flow_setup(&self) -> crate::data::FlowSetup {
        crate::data::FlowSetup {
            medium: self.medium.as_ref().map(|m| m.report.clone()),
            name: self.name.clone(),
            nu: self.nu,
            force: self.force,
            cell_area: self.cell_area(),
            inclusions: self.solid_parts(),
            nominal_porosity: self.nominal_porosity,
            sound_speed: self.c,
            sound_speed_source: self.sound_speed_source,
            dx: self.dx,
            h: self.h,
            kernel: self.kernel.name().to_string(),
            steady_tol: self.steady_tol,
            steady_window: self.steady_window,
            plume: self
                .transport
                .as_ref()
                .filter(|_| self.physics == crate::scene::Physics::Dispersion)
                .map(|t| crate::data::PlumeSetup {
                    problem: t.problem,
                    d0: t.d0,
                    // eq 5.13 for a channel (the plate spacing), section 5.7's R for cylinders
                    peclet_length: match self.inclusions.first().map(|i| i.shape) {
                        Some(Shape::Circle { r }) => r,
                        Some(Shape::Ellipse { a, .. }) => a,
                        // half the critical throat, as R is half a cylinder's width
                        None if self.medium.is_some() => 0.5 * self.throat,
                        None => self.ly,
                    },
                }),
        }
    }

    /// The exact channel flow this scene is checked against, for channel scenes.
    pub fn channel(&self) -> Option<crate::exact::Channel> {
        self.is_channel().then_some(crate::exact::Channel {
            l: self.ly,
            nu: self.nu,
            wall_velocity: self.wall_velocity,
            force_x: self.force[0],
        })
    }

    /// The length of a cell problem's Peclet number: the inclusion radius (semi-major axis),
    /// a channel's plate spacing, or the cell length along x where there is neither.
    pub fn cell_peclet_length(&self) -> f64 {
        self.flow_setup().plume.map_or(self.lx, |p| p.peclet_length)
    }

    /// Unit vector of the drive: along F, or +x for a plate-driven channel.
    pub fn drive_direction(&self) -> [f64; 2] {
        crate::data::drive_direction(self.force)
    }

    pub fn support(&self) -> f64 {
        self.kernel.support() * self.h
    }
    /// The length the time-step limits (eqs 3.45-3.47, 4.4) are written in. The report's
    /// coefficients hold for the quintic spline, support 3h; a kernel of support 2h (cubic,
    /// Wendland C2) is as wide as a quintic of h' = 2h/3, and with h itself its viscous step
    /// goes unstable (Poiseuille at 20 across: unstable at 0.125 h^2/nu, stable at 0.08), so
    /// the limits use h' = support / 3.
    pub fn step_length(&self) -> f64 {
        self.support() / 3.0
    }
    pub fn cell_area(&self) -> f64 {
        self.lx * self.ly
    }

    /// What a run of this scene will hold, estimated from the resolved numbers alone (nothing
    /// placed): an upper bound on the particles (the whole cell at dx, a channel's walls two
    /// supports deep), their neighbour pairs within the support and a Verlet skin, and the
    /// memory both take, calibrated on measured runs (docs/sweeps.md, "Resources").
    pub fn footprint(&self) -> Footprint {
        let dx2 = self.dx * self.dx;
        let walls = if self.is_channel() {
            2.0 * self.lx * 2.0 * self.support() / dx2
        } else {
            0.0
        };
        let particles = self.cell_area() / dx2 + walls;
        let reach = 1.1 * self.support();
        let pairs = 0.5 * particles * std::f64::consts::PI * reach * reach / dx2;
        // concentration carriers of a dispersion domain: one value per carrier and cell
        let cells = self
            .transport
            .as_ref()
            .map_or(1.0, |t| (t.cells[0] as f64 * t.cells[1] as f64).max(1.0));
        let steady = self.numerics.flow_solver == super::FlowSolver::Steady;
        let per_pair = if steady {
            Footprint::PAIR_BYTES + Footprint::STEADY_PAIR_BYTES
        } else {
            Footprint::PAIR_BYTES
        };
        let bytes = particles * (Footprint::PARTICLE_BYTES + 8.0 * cells) + pairs * per_pair;
        Footprint {
            particles,
            pairs,
            bytes,
        }
    }
    /// Which length set the particle spacing, for the start line.
    pub fn resolution_source(&self) -> String {
        let r = &self.file.resolution;
        match (r.across, r.length) {
            (Some(n), AcrossLength::Throat) if self.medium.is_some() => format!("{n} across the critical throat"),
            (Some(n), AcrossLength::Throat) => format!("{n} across the narrowest throat"),
            (Some(n), AcrossLength::Feature) if self.feature < self.throat => format!("{n} across the smallest feature: the inclusions' radius of curvature, {:.3e} m (the throat is {:.3e} m)", self.feature, self.throat),
            (Some(n), AcrossLength::Feature) => format!("{n} across the smallest feature: the narrowest throat, {:.3e} m", self.throat),
            (Some(n), AcrossLength::Cell) => format!("{n} across the cell"),
            (None, _) => "resolution.dx".to_string(),
        }
    }

    /// The length `resolution.across` counts particles across, m.
    pub fn across_length(&self) -> f64 {
        match self.file.resolution.length {
            AcrossLength::Cell => self.length_scale,
            AcrossLength::Throat => self.throat,
            AcrossLength::Feature => self.feature,
        }
    }
    /// The solids the drag is shared among: the inclusions, or a pixel medium's solid as one.
    pub fn solid_parts(&self) -> usize {
        if self.medium.is_some() {
            1
        } else {
            self.inclusions.len()
        }
    }
    pub fn is_channel(&self) -> bool {
        self.lattice == Lattice::Channel
    }
    /// Magnitude of the body force.
    pub fn force_magnitude(&self) -> f64 {
        self.force[0].hypot(self.force[1])
    }
    /// The same scene driven at right angles to this one (the tensor's second load).
    pub fn second_load(&self) -> Result<Resolved, SceneError> {
        let mut file = self.file.clone();
        file.drive.angle_deg += 90.0;
        file.drive.tensor = Some(false);
        // the same particles: the spacing of the first load, whatever length set it
        file.resolution.across = None;
        file.resolution.dx = Some(self.dx);
        file.name = format!("{}-load2", self.name);
        let mut s = Resolved::from_file(file)?;
        // the first load's sound speed (a pre-run refines it once for both)
        s.c = self.c;
        s.sound_speed_source = self.sound_speed_source;
        Ok(s)
    }
    /// The scene after overrides as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.file).unwrap_or_default()
    }
}

/// Inclusions sized by their specific surface area S0 (eqs 4.25-4.28): with `cell`, the
/// porosity follows; with `porosity`, the cell does. Returns the geometry with `cell` and the
/// size (radius or semi_major) filled in.
/// What the geometry section resolves to.
struct CellGeometry {
    lx: f64,
    ly: f64,
    shape: Option<Shape>,
    inclusions: Vec<Inclusion>,
    nominal_porosity: f64,
    /// Narrowest gap between solids (the plate spacing for a channel), m.
    throat: f64,
}

/// How a lattice = "image" scene's picture is read; errors for image keys on other lattices.
fn medium_spec(file: &SceneFile) -> Result<MediumSpec, SceneError> {
    let g = &file.geometry;
    let name = g.image.clone().ok_or_else(|| {
        SceneError::invalid(
            "geometry.image",
            "missing: lattice = \"image\" needs the picture's path (PNG or TIFF)",
        )
    })?;
    let pixel_size = positive(
        "geometry.pixel_size",
        g.pixel_size.unwrap_or(f64::NAN),
        "m (the side of one pixel)",
    )?;
    let composite = file.transport.as_ref().is_some_and(|t| t.beta > 0.0);
    Ok(MediumSpec {
        name,
        pixel_size,
        solid: g.solid.clone().unwrap_or_default(),
        threshold: g.threshold,
        periodic: g.periodic.unwrap_or_default(),
        fill_isolated: !composite,
        min_island: 0.0,
    })
}

/// The picture of a lattice = "image" scene, read and checked (None for the other lattices,
/// which must not use the image keys).
fn image_cell(file: &SceneFile) -> Result<Option<std::sync::Arc<media::PixelMedium>>, SceneError> {
    let g = &file.geometry;
    if g.lattice != Lattice::Image {
        for (k, given) in [
            ("geometry.image", g.image.is_some()),
            ("geometry.pixel_size", g.pixel_size.is_some()),
            ("geometry.solid", g.solid.is_some()),
            ("geometry.threshold", g.threshold.is_some()),
            ("geometry.periodic", g.periodic.is_some()),
        ] {
            if given {
                return Err(SceneError::invalid(k, "only for lattice = \"image\""));
            }
        }
        return Ok(None);
    }
    for (k, given) in [
        ("geometry.cell", g.cell.is_some()),
        ("geometry.radius", g.radius.is_some()),
        ("geometry.porosity", g.porosity.is_some()),
        ("geometry.specific_surface", g.specific_surface.is_some()),
        ("geometry.semi_major", g.semi_major.is_some()),
        ("geometry.aspect", g.aspect.is_some()),
        ("geometry.angle_deg", g.angle_deg.is_some()),
        ("geometry.height", g.height.is_some()),
    ] {
        if given {
            return Err(SceneError::invalid(k, "not used by lattice = \"image\" (the picture and geometry.pixel_size give the cell)"));
        }
    }
    media::load_medium_cached(&medium_spec(file)?).map(Some)
}

/// A pixel medium's cell: its size, the connected pore and the critical throat along the drive
/// (for diffusion the narrower of the directions the pore spans).
fn image_geometry(
    file: &SceneFile,
    m: std::sync::Arc<media::PixelMedium>,
) -> Result<(CellGeometry, Option<std::sync::Arc<media::PixelMedium>>), SceneError> {
    let r = &m.report;
    let (lx, ly) = (
        m.raster.nx as f64 * m.raster.pixel,
        m.raster.ny as f64 * m.raster.pixel,
    );
    let tensor = tensor_requested(file);
    let throat = if file.physics == Physics::Diffusion {
        r.throat
            .iter()
            .flatten()
            .copied()
            .fold(f64::INFINITY, f64::min)
    } else {
        let gamma = file.drive.angle_deg.to_radians();
        let axis = if gamma.cos().abs() >= gamma.sin().abs() {
            0
        } else {
            1
        };
        match r.throat[axis] {
            // both loads of a tensor run on the first one's particles: resolved for the
            // narrower of the two directions' throats
            Some(t) if tensor => r.throat.iter().flatten().copied().fold(t, f64::min),
            Some(t) => t,
            None => {
                return Err(SceneError::invalid(
                    "geometry.image",
                    format!(
                        "{}: the pore space does not percolate along {} (the drive's direction, drive.angle_deg = {}): no flow can cross the cell that way{}",
                        m.name,
                        ["x", "y"][axis],
                        file.drive.angle_deg,
                        if r.spans[1 - axis] { format!("; it does along {}", ["x", "y"][1 - axis]) } else { String::new() }
                    ),
                ))
            }
        }
    };
    if !throat.is_finite() {
        return Err(SceneError::invalid(
            "geometry.image",
            format!(
                "{}: the pore space spans the cell in neither x nor y",
                m.name
            ),
        ));
    }
    let nominal_porosity = r.effective_porosity;
    Ok((
        CellGeometry {
            lx,
            ly,
            shape: None,
            inclusions: vec![],
            nominal_porosity,
            throat,
        },
        Some(m),
    ))
}

/// Whether a scene runs the tensor's second load: drive.tensor, by default for the flow scenes
/// of pictures.
fn tensor_requested(file: &SceneFile) -> bool {
    file.physics == Physics::Flow
        && file
            .drive
            .tensor
            .unwrap_or(file.geometry.lattice == Lattice::Image)
}

/// `[geometry]`: the cell, its inclusions, porosity and narrowest throat.
fn resolve_cell(g: &GeometrySpec, cell: f64) -> Result<CellGeometry, SceneError> {
    let (lx, ly, n_inc) = match g.lattice {
        Lattice::Free => (
            cell,
            positive("geometry.height", g.height.unwrap_or(cell), "m")?,
            0usize,
        ),
        Lattice::Channel => (cell, cell, 0usize),
        Lattice::Square => (cell, cell, 1),
        Lattice::Staggered => (cell, cell, 2),
        Lattice::Hexagonal => (cell, 3f64.sqrt() * cell, 2),
        Lattice::Image => unreachable!("pixel media are resolved by image_geometry"),
    };
    let cell_area = lx * ly;
    let centres: Vec<[f64; 2]> = match g.lattice {
        Lattice::Channel | Lattice::Free => vec![],
        Lattice::Square => vec![[0.5 * lx, 0.5 * ly]],
        Lattice::Staggered | Lattice::Hexagonal => vec![[0.0, 0.0], [0.5 * lx, 0.5 * ly]],
        Lattice::Image => vec![],
    };

    let shape = if matches!(g.lattice, Lattice::Channel | Lattice::Free) {
        for (k, v) in [
            ("geometry.radius", g.radius),
            ("geometry.porosity", g.porosity),
            ("geometry.semi_major", g.semi_major),
        ] {
            if v.is_some() {
                return Err(SceneError::invalid(
                    k,
                    "not used by a channel or a free box (no inclusions)",
                ));
            }
        }
        None
    } else {
        Some(resolve_shape(g, cell_area, n_inc)?)
    };
    let inclusions: Vec<Inclusion> = match shape {
        Some(shape) => centres
            .iter()
            .map(|&centre| Inclusion { centre, shape })
            .collect(),
        None => vec![],
    };
    let solid: f64 = inclusions.iter().map(|i| i.shape.area()).sum();
    let nominal_porosity = 1.0 - solid / cell_area;

    let throat = if g.lattice == Lattice::Channel {
        cell
    } else if g.lattice == Lattice::Free {
        lx.min(ly)
    } else {
        let (gap, overlap) = min_gap(&inclusions, lx, ly);
        if overlap || gap <= 0.0 {
            let lo = match g.lattice {
                Lattice::Hexagonal => 1.0 - PI / (2.0 * 3f64.sqrt()),
                _ => 1.0 - PI / 4.0,
            };
            return Err(SceneError::invalid(
                "geometry.porosity",
                format!(
                    "inclusions overlap their neighbours (porosity {nominal_porosity:.4}); a {} array of circles needs porosity in ({lo:.4}, 1)",
                    g.lattice
                ),
            ));
        }
        gap
    };

    Ok(CellGeometry {
        lx,
        ly,
        shape,
        inclusions,
        nominal_porosity,
        throat,
    })
}

/// What the resolution section resolves to (a channel's period lx follows from dx).
struct Spacing {
    lx: f64,
    dx: f64,
    h: f64,
}

/// `[resolution]`: particle spacing and smoothing length, checked against the throat and the
/// cell.
fn resolve_spacing(
    file: &SceneFile,
    lattice: Lattice,
    cell: f64,
    throat: f64,
    feature: f64,
    lx: f64,
    ly: f64,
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
    if across_throat < 5.0 {
        return Err(SceneError::invalid(
            "resolution.across",
            format!(
                "the narrowest pore throat ({:.4e} m) is spanned by only {:.1} particles; at least 5 are needed (the report recommends 15-20): raise resolution.across or lower resolution.dx",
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
    let lx = if g_lattice == Lattice::Channel {
        ((min_period / dx).ceil() + 1.0) * dx
    } else {
        lx
    };
    if g_lattice != Lattice::Channel && (lx < min_period || ly < min_period) {
        return Err(SceneError::invalid(
            "resolution",
            format!("the cell ({lx:.3e} x {ly:.3e} m) must be at least 3 kernel supports ({min_period:.3e} m) wide: refine the resolution"),
        ));
    }

    Ok(Spacing { lx, dx, h })
}

/// `[drive]`: the body force vector and the plate velocity.
fn resolve_drive(
    d: &DriveSpec,
    lattice: Lattice,
    diffusion: bool,
) -> Result<([f64; 2], f64), SceneError> {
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
    let gamma = d.angle_deg.to_radians();
    let force = [d.force * gamma.cos(), d.force * gamma.sin()];
    let wall_velocity = match d.wall_velocity {
        Some(_) if lattice != Lattice::Channel => {
            return Err(SceneError::invalid(
                "drive.wall_velocity",
                "only a channel has a moving wall",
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
fn resolve_sound_speed(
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
fn check_numerics(file: &SceneFile, dispersion: bool) -> Result<(), SceneError> {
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
    if n.flow_solver == crate::scene::FlowSolver::Steady && (dispersion || file.tracers.is_some()) {
        return Err(SceneError::invalid("numerics.flow_solver", "\"steady\" solves the steady flow alone (physics = \"flow\" without [tracers]); tracers and plumes need \"explicit\""));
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
fn resolve_time(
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

/// `[record]` and `[tracers]`.
fn check_record_and_tracers(file: &SceneFile) -> Result<(), SceneError> {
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

fn size_by_specific_surface(g: &GeometrySpec) -> Result<GeometrySpec, SceneError> {
    let mut out = g.clone();
    let Some(s0) = g.specific_surface else {
        if g.cell.is_none() {
            return Err(SceneError::invalid(
                "geometry.cell",
                "missing: the cell size in m (or give specific_surface and porosity)",
            ));
        }
        return Ok(out);
    };
    let s0 = positive("geometry.specific_surface", s0, "1/m")?;
    let n_inc = match g.lattice {
        Lattice::Square => 1.0,
        Lattice::Staggered | Lattice::Hexagonal => 2.0,
        Lattice::Channel | Lattice::Free | Lattice::Image => {
            return Err(SceneError::invalid(
                "geometry.specific_surface",
                "needs inclusions (square, staggered or hexagonal lattice)",
            ))
        }
    };
    for (k, v) in [
        ("geometry.radius", g.radius),
        ("geometry.semi_major", g.semi_major),
    ] {
        if v.is_some() {
            return Err(SceneError::invalid(
                k,
                "give either the size or specific_surface, not both",
            ));
        }
    }
    let area = match g.shape {
        ShapeKind::Circle => {
            let r = 2.0 / s0; // eq 4.27
            out.radius = Some(r);
            PI * r * r
        }
        ShapeKind::Ellipse => {
            let aspect = g
                .aspect
                .ok_or_else(|| SceneError::invalid("geometry.aspect", "missing (a/b >= 1)"))?;
            if !(aspect.is_finite() && aspect >= 1.0) {
                return Err(SceneError::invalid(
                    "geometry.aspect",
                    format!("must be >= 1 (a/b); got {aspect}"),
                ));
            }
            // eq 4.28 for a = 1: S0 scales as 1/a
            let b = 1.0 / aspect;
            let m = 2000;
            let quarter: f64 = (0..m)
                .map(|i| {
                    let t = (i as f64 + 0.5) / m as f64 * 0.5 * PI;
                    (t.cos().powi(2) + (b * t.sin()).powi(2)).sqrt()
                })
                .sum::<f64>()
                * 0.5
                * PI
                / m as f64;
            let a = 4.0 * quarter / (PI * b) / s0;
            out.semi_major = Some(a);
            PI * a * a / aspect
        }
    };
    match (g.cell, g.porosity) {
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                "geometry",
                "with specific_surface give either cell or porosity, not both",
            ))
        }
        (Some(_), None) => {}
        (None, Some(p)) => {
            let p = porosity_in_range(p)?;
            let cell_area = n_inc * area / (1.0 - p);
            out.cell = Some(if g.lattice == Lattice::Hexagonal {
                (cell_area / 3f64.sqrt()).sqrt()
            } else {
                cell_area.sqrt()
            });
            out.porosity = None;
        }
        (None, None) => {
            return Err(SceneError::invalid(
                "geometry",
                "with specific_surface give cell or porosity",
            ))
        }
    }
    Ok(out)
}

// About 90 lines: one check per key of the [transport] table, in the order of the table, each
// with its own message; split further, the checks of one table would scatter.
/// A disk source wholly inside an inclusion holds no solute in a medium with impermeable
/// solids: the plume's moments would be 0 / 0.
fn check_source_holds_fluid(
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
fn check_slab_follows_the_flow(tr: &Solute, force: [f64; 2]) -> Result<(), SceneError> {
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

fn resolve_transport(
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

fn resolve_shape(g: &GeometrySpec, cell_area: f64, n_inc: usize) -> Result<Shape, SceneError> {
    let target_solid = |p: f64| -> Result<f64, SceneError> {
        porosity_in_range(p)?;
        Ok((1.0 - p) * cell_area / n_inc as f64)
    };
    match g.shape {
        ShapeKind::Circle => {
            for k in [
                ("geometry.semi_major", g.semi_major),
                ("geometry.aspect", g.aspect),
                ("geometry.angle_deg", g.angle_deg),
            ] {
                if k.1.is_some() {
                    return Err(SceneError::invalid(k.0, "only for shape = \"ellipse\""));
                }
            }
            let r = match (g.radius, g.porosity) {
                (Some(r), None) => positive("geometry.radius", r, "m")?,
                (None, Some(p)) => (target_solid(p)? / PI).sqrt(),
                _ => {
                    return Err(SceneError::invalid(
                        "geometry",
                        "give exactly one of radius or porosity",
                    ))
                }
            };
            Ok(Shape::Circle { r })
        }
        ShapeKind::Ellipse => {
            if g.radius.is_some() {
                return Err(SceneError::invalid(
                    "geometry.radius",
                    "an ellipse takes semi_major and aspect",
                ));
            }
            let aspect = g
                .aspect
                .ok_or_else(|| SceneError::invalid("geometry.aspect", "missing (a/b >= 1)"))?;
            if !(aspect.is_finite() && aspect >= 1.0) {
                return Err(SceneError::invalid(
                    "geometry.aspect",
                    format!("must be >= 1 (a/b); got {aspect}"),
                ));
            }
            let angle = g.angle_deg.unwrap_or(0.0);
            if !angle.is_finite() {
                return Err(SceneError::invalid("geometry.angle_deg", "must be finite"));
            }
            let a = match (g.semi_major, g.porosity) {
                (Some(a), None) => positive("geometry.semi_major", a, "m")?,
                (None, Some(p)) => (target_solid(p)? * aspect / PI).sqrt(),
                _ => {
                    return Err(SceneError::invalid(
                        "geometry",
                        "give exactly one of semi_major or porosity",
                    ))
                }
            };
            Ok(Shape::Ellipse {
                a,
                b: a / aspect,
                angle: angle.to_radians(),
            })
        }
    }
}

/// Narrowest gap between any two solids of the periodic array (sampled surfaces),
/// and whether any two overlap.
fn min_gap(incs: &[Inclusion], lx: f64, ly: f64) -> (f64, bool) {
    let all_circles = incs.iter().all(|i| matches!(i.shape, Shape::Circle { .. }));
    let mut gap = f64::INFINITY;
    let mut overlap = false;
    let samples = 720;
    let pts: Vec<Vec<[f64; 2]>> = incs
        .iter()
        .map(|inc| {
            (0..samples)
                .map(|k| {
                    let p = inc.shape.point(2.0 * PI * k as f64 / samples as f64);
                    [inc.centre[0] + p[0], inc.centre[1] + p[1]]
                })
                .collect()
        })
        .collect();
    for (i, a) in incs.iter().enumerate() {
        for (j, b) in incs.iter().enumerate() {
            for sx in -1..=1 {
                for sy in -1..=1 {
                    if i == j && sx == 0 && sy == 0 {
                        continue;
                    }
                    let cb = [b.centre[0] + sx as f64 * lx, b.centre[1] + sy as f64 * ly];
                    let dc = (a.centre[0] - cb[0]).hypot(a.centre[1] - cb[1]);
                    if dc > a.shape.extent() + b.shape.extent() + gap {
                        continue;
                    }
                    if all_circles {
                        let g = dc - a.shape.extent() - b.shape.extent();
                        gap = gap.min(g);
                        overlap |= g <= 0.0;
                        continue;
                    }
                    for p in &pts[i] {
                        for q in &pts[j] {
                            let d =
                                (p[0] - q[0] - sx as f64 * lx).hypot(p[1] - q[1] - sy as f64 * ly);
                            gap = gap.min(d);
                        }
                        let local = [p[0] - cb[0], p[1] - cb[1]];
                        overlap |= crate::geometry::shape_inside(&b.shape, local);
                    }
                }
            }
        }
    }
    (gap, overlap)
}
