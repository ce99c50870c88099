//! Scenes: TOML files parsed with serde (unknown keys rejected), dotted `--set` overrides,
//! and validation into a [`Resolved`] scene with every derived number the solver needs.

mod builtin;
mod keys;
pub mod media;
mod overrides;
mod resolve;
pub mod voxels;

pub use crate::data::{SolveMethod, SoundSpeedSource, TransportProblem};
pub use crate::geometry::{Inclusion, Shape};
pub use builtin::{builtin_names, builtin_text, DEFAULT_SCENE};
pub use keys::{check_keys, scene_keys, KeyDoc};
pub use overrides::apply_overrides;
pub use resolve::{sound_speed_eq_3_20, Footprint, Resolved, Solute};

use crate::error::SceneError;
use crate::kernels::KernelKind;
use serde::{Deserialize, Serialize};

/// A scene as written in TOML.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// The scene's name: recordings are named after it.
    pub name: String,
    /// A line on what the scene is; `poresph scenes` and `info` show it.
    #[serde(default)]
    pub description: String,
    /// What the scene solves.
    #[serde(default)]
    pub physics: Physics,
    /// The periodic unit cell and its inclusions.
    pub geometry: GeometrySpec,
    /// The fluid: required for flow and dispersion; a diffusion scene uses only rho0 (default 1000
    /// kg/m^3).
    pub fluid: Option<FluidSpec>,
    /// What drives the flow: a body force, or the upper plate of a channel.
    #[serde(default)]
    pub drive: DriveSpec,
    /// Particle spacing and kernel.
    pub resolution: ResolutionSpec,
    /// Equation of state, time-step coefficients, stops, shifting: the defaults are tested; change
    /// them for studies.
    #[serde(default)]
    pub numerics: NumericsSpec,
    /// When the run stops: give at least one of end, max_steps or steady_tol (or `--max-steps` on
    /// the command line).
    #[serde(default)]
    pub time: TimeSpec,
    /// What the recording holds, in steps between records.
    #[serde(default)]
    pub record: RecordSpec,
    /// Tracer convection (section 5.1), flow scenes only: tag fluid particles and follow them.
    pub tracers: Option<TracerSpec>,
    /// Concentration transport (chapters 4 and 5): required when physics = "diffusion" or
    /// "dispersion".
    pub transport: Option<SoluteSpec>,
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Physics {
    /// Weakly compressible SPH flow (chapter 3), tracers optional (section 5.1).
    #[default]
    Flow,
    /// Diffusion of a concentration (eq 4.2) on fixed particles: no velocities, neighbour
    /// lists and densities built once (section 4.3).
    Diffusion,
    /// Hydrodynamic dispersion (section 5.2): the flow of chapter 3 in one cell carrying a
    /// concentration over a domain of `transport.cells`, released at steady state.
    Dispersion,
}

/// The pair diffusivity between particles of different d (composite media, section 4.4.3).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum InterfaceMean {
    /// 2 d_a d_b / (d_a + d_b) (Cleary and Monaghan 1999): flux continuity at the interface.
    #[default]
    Harmonic,
    /// (d_a rho_a + d_b rho_b) / (rho_a + rho_b), as eq 4.2 is written.
    Arithmetic,
}

/// Impermeable walls in diffusion (beta = 0).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum WallModel {
    /// Fluid particles tile the pore up to the surface with their lattice volumes (no
    /// boundary particles), and each pair weight of eq 4.2 is scaled by (f_a + f_b) / 2, f the
    /// inverse of the share of the kernel's second moment a carrier's fluid neighbours give
    /// along the wall: diffusion along a wall at the full rate, still conservative.
    #[default]
    Renormalised,
    /// The report's set-up: the flow placement (boundary particles, fluid kept half a layer
    /// off the surface), summation densities, eq 4.2 between fluid particles as written.
    Report,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SoluteSpec {
    /// Molecular diffusion coefficient of the fluid d0, m^2/s, > 0.
    pub d0: f64,
    /// Solid diffusivity over d0, in [0, 1000]: 0 impermeable solids, > 0 a composite medium
    /// (section 4.4.3; diffusion only).
    #[serde(default)]
    pub beta: f64,
    /// What is solved: the steady d* tensor, or a source that spreads (diffusion: in lattice =
    /// "free" or a domain of several cells; dispersion: released into the flow).
    #[serde(default)]
    pub problem: TransportProblem,
    /// Slab half width h of eq 4.22, m, > 0 and at most half the unit cell (1/8 of the domain for
    /// lattice = "free"). Required for problem = "slab".
    pub half_width: Option<f64>,
    /// Disk source radius R of eq 4.24, m, > 0 and at most half the unit cell (1/8 of the domain
    /// for lattice = "free"). Required for problem = "disk".
    pub radius: Option<f64>,
    /// How a diffusivity problem is solved.
    #[serde(default)]
    pub method: SolveMethod,
    /// Coefficient of eq 4.4 (tau <= coeff h^2 / d_max), in (0, 0.125] (the report's limit; up to
    /// 10 with numerics.unchecked_coefficients).
    #[serde(default = "d_diff_coeff")]
    pub coeff: f64,
    /// Pair diffusivity across a fluid-solid interface (composite media).
    #[serde(default)]
    pub interface: InterfaceMean,
    /// How impermeable walls are modelled in diffusion (beta = 0).
    #[serde(default)]
    pub wall: WallModel,
    /// Times at which a diffusion slab or disk run is compared with its exact solution (eqs 4.22,
    /// 4.24), s, increasing. Required for those problems in diffusion.
    #[serde(default)]
    pub compare_times: Vec<f64>,
    /// The concentration domain in unit cells [I, J] (section 5.2), each in [1, 1000]: every
    /// carrier holds one value per cell. A slab needs J = 1; a channel J = 1; a diffusivity problem
    /// [1, 1].
    #[serde(default = "d_cells")]
    pub cells: [u32; 2],
    /// Cell [i, j] of the domain the source starts in, each in [0, cells): default the middle cell.
    pub source_cell: Option<[u32; 2]>,
    /// Centre of the source from the middle of its cell, m, each within half a cell length: default
    /// [0, 0]. A disk centred on a cylinder holds no fluid (refused): move it into the pore.
    pub source_offset: Option<[f64; 2]>,
    /// Dispersion: release the source at this time, s, >= 0 (default: at steady state, which needs
    /// time.steady_tol).
    pub start_at: Option<f64>,
    /// Dispersion: how long to follow the plume after its release, s, > 0. Required for a plume
    /// (slab or disk).
    pub duration: Option<f64>,
    /// Dispersion plumes: also solve the cell problem at release, the long-time D the plume's
    /// running coefficient tends to (recorded on /cell_problem; `analyze dispersion` compares).
    #[serde(default = "d_true")]
    pub asymptote: bool,
    /// Dispersion plumes: read the periodic concentration domain as a window that follows the
    /// plume (moments about its centre), so that a plume travels any distance in
    /// `transport.cells` as long as it fits in them; the run stops when it no longer fits.
    #[serde(default)]
    pub follow: bool,
}

fn d_true() -> bool {
    true
}

fn d_cells() -> [u32; 2] {
    [1, 1]
}

fn d_diff_coeff() -> f64 {
    0.125
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Lattice {
    /// Plates at y = 0 and y = L, periodic in x (Couette and Poiseuille, section 3.4.1).
    Channel,
    /// Square array, one inclusion per L x L cell (figure 3.11).
    Square,
    /// Staggered array, two inclusions per L x L cell (figure 3.12).
    Staggered,
    /// Hexagonal array, two inclusions per L1 x sqrt(3) L1 cell (figure 3.13).
    Hexagonal,
    /// A periodic box of `cell` x `height` without inclusions (diffusion in free solution,
    /// section 4.4.1).
    Free,
    /// A picture of one periodic cell (geometry.image, geometry.pixel_size): x along its
    /// columns, y up its rows.
    Image,
    /// Simple cubic array of spheres, one per L x L x L cell (3D; Zick & Homsy 1982).
    Sc,
    /// Body-centred cubic array of spheres, two per L x L x L cell (3D).
    Bcc,
    /// Face-centred cubic array of spheres, four per L x L x L cell (3D).
    Fcc,
    /// Plates at y = 0 and y = L, periodic in x and z (3D; the channel of section 3.4.1 in
    /// space).
    Plates,
    /// A square duct of side L along x, walled at y = 0, L and z = 0, L, periodic in x (3D).
    Duct,
    /// A voxel volume of one periodic 3D cell (geometry.image: .npy or .raw with
    /// geometry.dims; geometry.voxel_size): x, y, z as the array's indices im[x, y, z]. A
    /// lattice = "image" scene given a .npy or .raw file is one.
    Volume,
}

impl Lattice {
    /// 2 for the plane's cells, 3 for the arrays of spheres.
    pub fn dimension(self) -> usize {
        match self {
            Lattice::Sc
            | Lattice::Bcc
            | Lattice::Fcc
            | Lattice::Plates
            | Lattice::Duct
            | Lattice::Volume => 3,
            _ => 2,
        }
    }
    /// The arrays of spheres (sc, bcc, fcc).
    pub fn is_sphere_array(self) -> bool {
        matches!(self, Lattice::Sc | Lattice::Bcc | Lattice::Fcc)
    }
    /// A channel walled across y (and z in a duct), periodic along x over the shortest length
    /// the neighbour grid allows: channel, plates, duct.
    pub fn is_channel(self) -> bool {
        matches!(self, Lattice::Channel | Lattice::Plates | Lattice::Duct)
    }
}

impl std::fmt::Display for Lattice {
    /// The scene file's own word for it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Lattice::Channel => "channel",
            Lattice::Square => "square",
            Lattice::Staggered => "staggered",
            Lattice::Hexagonal => "hexagonal",
            Lattice::Free => "free",
            Lattice::Image => "image",
            Lattice::Sc => "sc",
            Lattice::Bcc => "bcc",
            Lattice::Fcc => "fcc",
            Lattice::Plates => "plates",
            Lattice::Duct => "duct",
            Lattice::Volume => "volume",
        })
    }
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// Circular cylinders (radius or porosity).
    #[default]
    Circle,
    /// Elliptical cylinders (semi_major or porosity, aspect, angle_deg).
    Ellipse,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GeometrySpec {
    /// The unit cell.
    pub lattice: Lattice,
    /// Cell side L (square, staggered), L1 (hexagonal; the cell is L1 x sqrt(3) L1), plate spacing
    /// L (channel) or box width (free), m, > 0. May be left out when specific_surface and porosity
    /// size the cell.
    pub cell: Option<f64>,
    /// Specific surface area S0 of the inclusions (eqs 4.25-4.28), 1/m, > 0: sizes them (R = 2/S0
    /// for circles); with porosity instead of cell it sizes the cell too (Tables 4.2, 4.3).
    pub specific_surface: Option<f64>,
    /// The inclusions' shape.
    #[serde(default)]
    pub shape: ShapeKind,
    /// Circle radius R, m, > 0 (or give porosity; one of the two).
    pub radius: Option<f64>,
    /// Target porosity n in (0, 1): sizes the inclusions (or the cell, with specific_surface).
    /// Above the lattice's close packing only: 0.2146 square, 0.0931 hexagonal; for spheres
    /// 0.4764 sc, 0.3198 bcc, 0.2595 fcc.
    pub porosity: Option<f64>,
    /// Solid fraction c = 1 - n of the inclusions, in (0, close packing) (instead of porosity;
    /// Zick & Homsy's tables are in c): 0.5236 sc, 0.6802 bcc, 0.7405 fcc, 0.7854 square.
    pub solid_fraction: Option<f64>,
    /// Ellipse semi-major axis a, m, > 0 (or give porosity).
    pub semi_major: Option<f64>,
    /// Ellipse aspect ratio a/b, >= 1.
    pub aspect: Option<f64>,
    /// Angle alpha of the ellipse's major axis from +x, degrees.
    pub angle_deg: Option<f64>,
    /// Box height for lattice = "free", m, > 0 (default: cell).
    pub height: Option<f64>,
    /// The picture of the cell for lattice = "image": a PNG or TIFF path (1, 8 or 16-bit grey),
    /// relative to the scene file; x runs along its columns and y up its rows (row 0 is the top).
    /// A 3D volume (lattice = "volume"; "image" given a .npy or .raw becomes it): .npy as
    /// np.save writes im[x, y, z] (bool or uint8), .raw (uint8, x fastest, with geometry.dims),
    /// a multi-page TIFF (8-bit slices, page z, rows y, columns x), or
    /// "make:sphere-array?solid_fraction=C&size=N", a simple cubic array made on the spot (also
    /// "make:random-spheres?porosity=P&radius=R...", "make:planes?gap=G&period=P&side=S" and
    /// "make:extrude?depth=N&image=PATH", a picture repeated over N voxels along z).
    pub image: Option<String>,
    /// Side of one pixel, m, > 0 (lattice = "image").
    pub pixel_size: Option<f64>,
    /// Side of one voxel, m, > 0 (a volume: lattice = "volume", or "image" with a .npy or .raw
    /// file).
    pub voxel_size: Option<f64>,
    /// A raw volume's dimensions [nx, ny, nz], voxels (x fastest), each >= 1; a .npy gives its
    /// own.
    pub dims: Option<[usize; 3]>,
    /// Which pixels are solid: "black" (default: grey below geometry.threshold), "white", or a
    /// list of grey values (labels), e.g. [0, 3].
    pub solid: Option<media::SolidRule>,
    /// Grey value that splits black from white, in (0, the format's maximum] (default: half the
    /// range).
    pub threshold: Option<f64>,
    /// "as-is" (default: the picture is one periodic cell) or "mirror" (reflect a cut sample in
    /// x and y, doubling the cell, to make it periodic; a volume in x, y and z).
    pub periodic: Option<media::Periodic>,
    /// A volume's sub-volume as the cell, voxels [[x0, x1], [y0, y1], [z0, z1]] (x1 excluded),
    /// 0 <= x0 < x1 <= nx along each axis; cut before geometry.periodic = "mirror" (default: the
    /// whole volume).
    pub crop: Option<[[usize; 2]; 3]>,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Reference density rho0, kg/m^3, > 0.
    pub rho0: f64,
    /// Kinematic viscosity nu, m^2/s, > 0.
    pub nu: f64,
    /// Numerical sound speed c, m/s, > 0. Without it, c follows eq 3.20 with lambda and
    /// velocity_scale.
    pub sound_speed: Option<f64>,
    /// Velocity scale U for eq 3.20, m/s, > 0 (default: a Poiseuille estimate F w^2 / 8 nu across
    /// the narrowest throat w, or the wall velocity).
    pub velocity_scale: Option<f64>,
    /// Density variation lambda of eq 3.21 for eq 3.20, in (0, 0.1] (default 0.01).
    pub lambda: Option<f64>,
    /// Refine the sound speed by eq 3.22 from a pre-run of the scene at this many particles across,
    /// in [8, 400] (only without sound_speed).
    pub prerun_across: Option<u32>,
    /// Start the particles at this density instead of rho0, kg/m^3, within half to 1.5 times rho0
    /// (masses scaled): below rho0 with numerics.eos = "offset" it puts the fluid under sustained
    /// negative pressure (section 3.2.1; for stability studies).
    pub initial_density: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// Body-force magnitude F per unit mass, m/s^2, >= 0.
    #[serde(default)]
    pub force: f64,
    /// Direction gamma of F from +x, degrees (in the xy plane).
    #[serde(default)]
    pub angle_deg: f64,
    /// Direction of F as a vector [x, y, z] of any length > 0, for the 3D arrays (lattice =
    /// "sc", "bcc", "fcc"; default +x, or angle_deg in the xy plane).
    pub direction: Option<[f64; 3]>,
    /// Velocity of the upper plate in +x, m/s (channel only: Couette flow).
    pub wall_velocity: Option<f64>,
    /// Run a second load at angle_deg + 90 after the first and report the permeability tensor
    /// (flow scenes of arrays and pictures; default: true for lattice = "image"); a 3D array
    /// runs two more loads at right angles to its drive and to each other for the 3x3 tensor
    /// (with the steady solve, all three from one factorisation).
    pub tensor: Option<bool>,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ResolutionSpec {
    /// Particles across `length` (dx = length / across); or give dx. A throat needs at least 5
    /// across (the report recommends 15-20).
    pub across: Option<u32>,
    /// The length `across` refers to: the cell (L, L1 or the plate spacing) or the narrowest
    /// throat.
    #[serde(default)]
    pub length: AcrossLength,
    /// Nearest-neighbour particle spacing dx, m, > 0 (instead of across).
    pub dx: Option<f64>,
    /// The smoothing kernel.
    #[serde(default)]
    pub kernel: KernelKind,
    /// Smoothing length over particle spacing, in (0.9, 4] (the report: 2 for the quintic).
    #[serde(default = "default_h_over_dx")]
    pub h_over_dx: f64,
}

fn default_h_over_dx() -> f64 {
    2.0
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum AcrossLength {
    /// The cell: L, L1 or the plate spacing.
    #[default]
    Cell,
    /// The narrowest pore throat.
    Throat,
    /// The smallest feature: the narrower of the narrowest throat and the smallest radius of
    /// curvature of a solid (R of a circle, b^2/a of an ellipse), so that a small inclusion at
    /// high porosity is resolved as well as a narrow throat at low porosity.
    Feature,
}

impl AcrossLength {
    /// The scene file's own word for it.
    pub fn name(self) -> &'static str {
        match self {
            AcrossLength::Cell => "cell",
            AcrossLength::Throat => "throat",
            AcrossLength::Feature => "feature",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum EosKind {
    /// p = c^2 rho (eq 3.18), the report's choice; with `background_pressure` < 1,
    /// p = c^2 (rho - rho0) + chi c^2 rho0.
    #[default]
    Linear,
    /// p = c^2 (rho - rho0): attractive forces at low pressure (section 3.2.1).
    Offset,
    /// Tait form p = (c^2 rho0 / gamma) ((rho/rho0)^gamma - 1) (eq 3.17).
    Tait,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NumericsSpec {
    /// Equation of state.
    #[serde(default)]
    pub eos: EosKind,
    /// Exponent of the Tait equation of state (eos = "tait"), in (0, 20].
    #[serde(default = "d_gamma")]
    pub tait_gamma: f64,
    /// For eos = "linear": the fraction chi of c^2 rho0 kept as background pressure, in (0, 1]: p =
    /// c^2 (rho - rho0) + chi c^2 rho0; 1 is eq 3.18 (the report's). A constant offset leaves the
    /// continuum model unchanged but scales the SPH error of the pressure term on a disordered
    /// particle field (docs/numerics.md, Long runs).
    #[serde(default = "d_background")]
    pub background_pressure: f64,
    /// Steps between density resets by summation (eq 3.7); 0 turns them off.
    #[serde(default = "d_reset")]
    pub density_reset_every: u32,
    /// Coefficient of eq 3.45 (tau <= cfl h / c), in (0, 0.25] (up to 10 with
    /// unchecked_coefficients).
    #[serde(default = "d_cfl")]
    pub cfl: f64,
    /// Coefficient of eq 3.46 (tau <= force_coeff sqrt(h / f)), in (0, 0.25] (up to 10 with
    /// unchecked_coefficients).
    #[serde(default = "d_force")]
    pub force_coeff: f64,
    /// Coefficient of eq 3.47 (tau <= viscous_coeff h^2 / nu), in (0, 0.125] (up to 10 with
    /// unchecked_coefficients).
    #[serde(default = "d_visc")]
    pub viscous_coeff: f64,
    /// Allow time-step coefficients above the report's limits (for stability studies).
    #[serde(default)]
    pub unchecked_coefficients: bool,
    /// A run stops when max |rho - rho0| / rho0 over the fluid passes this, in (0, 1].
    #[serde(default = "d_maxdev")]
    pub max_density_deviation: f64,
    /// A run stops when the largest fluid speed passes this share of the sound speed, in (0, 10]
    /// (the weakly compressible model asks Ma ~ 0.1, eq 3.19).
    #[serde(default = "d_max_mach")]
    pub max_mach: f64,
    /// A run warns (and `study stability` calls it noisy) when the rms particle velocity noise
    /// passes this share of u_max, in (0, 100].
    #[serde(default = "d_max_noise")]
    pub max_velocity_noise: f64,
    /// Neighbour-list skin as a fraction of the kernel support, in [0, 1].
    #[serde(default = "d_skin")]
    pub skin: f64,
    /// What carries tracers and concentration once they exist.
    #[serde(default)]
    pub transport_flow: CarrierFlow,
    /// Frozen flow: tau <= advection_coeff / max |grad u|, in (0, 1] (neighbours separate by at
    /// most this share of their distance per step).
    #[serde(default = "d_advection")]
    pub advection_coeff: f64,
    /// Particle shifting coefficient A, in [0, 100] (not in the report): each fluid particle moves
    /// by -A h |u| tau grad C per step to keep the particles evenly spread; 0 turns it off (with
    /// background_pressure = 1: the report's scheme).
    #[serde(default = "d_shifting")]
    pub shifting: f64,
    /// How the cell problem (transport.problem = "cell") discretises u . grad b.
    #[serde(default)]
    pub cell_advection: crate::data::AdvectionScheme,
    /// Frozen flow with a carried concentration: seconds between remaps of the concentration
    /// onto the field's nodes (the carriers cluster otherwise), >= 0; 0 never. Default: five
    /// transits of the cell at the mean speed in a lattice, never in a channel.
    pub remap_every: Option<f64>,
    /// How a flow reaches its steady state.
    #[serde(default)]
    pub flow_solver: FlowSolver,
    /// Steady solve: at most this many relaxation sweeps of the fluid particles as placed
    /// towards an even spread against the solids' boundary particles before the solve (the
    /// lattice cut by a curved surface leaves the particles next to it unevenly spaced), in
    /// [0, 10000]; 0 solves on the particles as placed.
    #[serde(default = "d_relax_sweeps")]
    pub relax_sweeps: u32,
    /// Steady solve: how the velocity block is solved (docs/numerics.md, Steady solve).
    #[serde(default)]
    pub velocity_solve: VelocitySolve,
}

/// Fluid particles in space beyond which `numerics.velocity_solve = "auto"` solves velocity
/// and pressure together iteratively (docs/numerics.md, "Iterative velocity solve in space":
/// the crossover measured).
pub const DIRECT_LIMIT_3D: usize = 5_000;

impl VelocitySolve {
    /// Whether the steady solve of `fluid` particles in `dimension` solves velocity and
    /// pressure together (iteratively) rather than factoring the velocity block.
    pub fn coupled(self, dimension: usize, fluid: usize) -> bool {
        match self {
            VelocitySolve::Direct => false,
            VelocitySolve::Iterative => true,
            VelocitySolve::Auto => dimension == 3 && fluid > DIRECT_LIMIT_3D,
        }
    }
}

/// How the steady solve treats its velocity block (see [`NumericsSpec::velocity_solve`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum VelocitySolve {
    /// Direct in the plane and in space up to 5,000 fluid particles (`scene::DIRECT_LIMIT_3D`),
    /// iterative beyond (faster and lighter there, measured).
    #[default]
    Auto,
    /// Sparse Cholesky factor of the velocity block, the pressure by BiCGSTAB on its Schur
    /// complement: exact velocity solves, a factor that fills in fast in 3D.
    Direct,
    /// Velocity and pressure together by BiCGSTAB, preconditioned by the factor of the
    /// velocity block's nearest pairs: about half the memory and time of the direct solve at
    /// 10,000-25,000 fluid particles in space (its smaller factor still grows faster than the
    /// particles).
    Iterative,
}

/// How a flow scene is solved (see [`NumericsSpec::flow_solver`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum FlowSolver {
    /// The steady solve where the result needs the steady field alone: the flow and tensor of
    /// an array or a picture, a picture's frozen tracers and plumes, the cell problem's flow;
    /// the explicit run otherwise (an inertial drive, whose Poiseuille estimate of the
    /// Reynolds number is 1 or more; channels; tracers and plumes in the live flow or an
    /// array's frozen flow; transport at a named time). The run's first line says which and
    /// why.
    #[default]
    Auto,
    /// Weakly compressible SPH stepped in time to steady state (chapter 3): particles move, the
    /// start-up transient is resolved, inertia included; tracers and plumes in the live flow
    /// need it.
    Explicit,
    /// The steady Stokes equations of the same SPH operators on the particles as placed, solved
    /// at once (Re -> 0: no inertia; docs/numerics.md, Steady solve): permeability, the cell
    /// problem's flow, tracers and plumes in the frozen flow (`transport_flow = "frozen"`).
    Steady,
}

/// What carries tracers and concentration (see [`NumericsSpec::transport_flow`]).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum CarrierFlow {
    /// The full SPH flow goes on and carries them.
    #[default]
    Live,
    /// The flow is frozen at tagging or release; carriers move through that steady velocity
    /// field with a time step set by the transport (docs/numerics.md, Frozen flow).
    Frozen,
}

fn d_max_mach() -> f64 {
    0.3
}
fn d_max_noise() -> f64 {
    0.05
}
fn d_advection() -> f64 {
    0.5
}

fn d_gamma() -> f64 {
    7.0
}
fn d_background() -> f64 {
    0.02
}
fn d_relax_sweeps() -> u32 {
    300
}
fn d_shifting() -> f64 {
    8.0
}
fn d_reset() -> u32 {
    50
}
fn d_cfl() -> f64 {
    0.25
}
fn d_force() -> f64 {
    0.25
}
fn d_visc() -> f64 {
    0.125
}
fn d_maxdev() -> f64 {
    0.05
}
fn d_skin() -> f64 {
    0.1
}

impl Default for NumericsSpec {
    fn default() -> Self {
        NumericsSpec {
            eos: EosKind::Linear,
            tait_gamma: d_gamma(),
            background_pressure: d_background(),
            density_reset_every: d_reset(),
            cfl: d_cfl(),
            force_coeff: d_force(),
            viscous_coeff: d_visc(),
            unchecked_coefficients: false,
            max_density_deviation: d_maxdev(),
            max_mach: d_max_mach(),
            max_velocity_noise: d_max_noise(),
            skin: d_skin(),
            transport_flow: CarrierFlow::Live,
            advection_coeff: d_advection(),
            shifting: d_shifting(),
            cell_advection: Default::default(),
            remap_every: None,
            flow_solver: FlowSolver::Auto,
            relax_sweeps: d_relax_sweeps(),
            velocity_solve: VelocitySolve::Auto,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Simulated end time, s, > 0.
    pub end: Option<f64>,
    /// Stop after this many steps, >= 1 (`--max-steps` on the command line overrides it).
    pub max_steps: Option<u64>,
    /// Stop (or tag tracers, or release the plume) when every diagnostic of the trailing
    /// steady_window lies within this relative change of the last Darcy velocity, in (0, 0.5].
    /// Diffusion: the largest change of d* over the window.
    pub steady_tol: Option<f64>,
    /// Window of the steady-state test, s, > 0 (default 0.05 L^2 / nu for flow, 0.05 L^2 / d_max
    /// for diffusion, L the cell length).
    pub steady_window: Option<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Steps between /diagnostics records, >= 1.
    #[serde(default = "d_diag")]
    pub diagnostics_every: u32,
    /// Steps between full snapshots on /particles (and /concentration); 0 keeps only the snapshots
    /// at tagging or release and at the end.
    #[serde(default = "d_particles")]
    pub particles_every: u32,
    /// Steps between /tracers records once tracers exist, >= 1.
    #[serde(default = "d_tracers")]
    pub tracers_every: u32,
    /// Steps between foxglove.PointCloud frames on /viz/particles; 0 turns them off.
    #[serde(default = "d_viz")]
    pub viz_every: u32,
}

fn d_diag() -> u32 {
    20
}
fn d_particles() -> u32 {
    2000
}
fn d_tracers() -> u32 {
    50
}
fn d_viz() -> u32 {
    500
}

impl Default for RecordSpec {
    fn default() -> Self {
        RecordSpec {
            diagnostics_every: d_diag(),
            particles_every: d_particles(),
            tracers_every: d_tracers(),
            viz_every: d_viz(),
        }
    }
}

/// When tracers are tagged (section 5.1).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum TagWhen {
    /// When the flow passes the steady-state test.
    #[default]
    Steady,
    /// At `tracers.at` seconds.
    Time,
}

/// Which fluid particles become tracers.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum TagSelect {
    /// Every fluid particle.
    #[default]
    All,
    /// `tracers.count` particles, evenly spread over the fluid by particle id.
    Count,
    /// Those inside `tracers.region` = [x0, y0, x1, y1] (m, cell coordinates).
    Region,
}

/// Tracer convection (section 5.1): tag fluid particles and follow them in the infinite
/// periodic medium. No concentration is carried.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TracerSpec {
    /// When the tracers are tagged.
    #[serde(default)]
    pub when: TagWhen,
    /// Tagging time for when = "time", s.
    pub at: Option<f64>,
    /// Which fluid particles become tracers.
    #[serde(default)]
    pub select: TagSelect,
    /// Number of tracers for select = "count", >= 1, spread evenly over the fluid by id.
    pub count: Option<u32>,
    /// [x0, y0, x1, y1], m, cell coordinates: the tracers for select = "region".
    pub region: Option<[f64; 4]>,
    /// How long to follow the tracers after tagging, s, > 0.
    pub duration: f64,
}

/// Where a scene comes from: a built-in name or a path to a TOML file.
pub fn load_text(name_or_path: &str) -> Result<String, SceneError> {
    if let Some(text) = builtin_text(name_or_path) {
        return Ok(text.to_string());
    }
    let path = std::path::Path::new(name_or_path);
    if path.extension().is_some_and(|e| e == "toml") || path.exists() {
        return std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: name_or_path.to_string(),
            source,
        });
    }
    Err(SceneError::UnknownScene(name_or_path.to_string()))
}

/// Parses scene text, applies `key=value` overrides and validates the result.
pub fn parse_scene(text: &str, overrides: &[String]) -> Result<Resolved, SceneError> {
    parse_scene_in(text, overrides, None)
}

/// As [`parse_scene`], for a scene file in `base`: its picture path (geometry.image) is read
/// relative to the file, one given by an override relative to the working directory; both are
/// stored absolute, so that the resolved scene (and a recording's copy) finds the picture from
/// anywhere. Compiled-in sample media keep their names.
pub fn parse_scene_in(
    text: &str,
    overrides: &[String],
    base: Option<&std::path::Path>,
) -> Result<Resolved, SceneError> {
    let mut value: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| SceneError::Parse(e.to_string()))?;
    if let Some(base) = base {
        absolute_image_path(&mut value, base);
    }
    apply_overrides(&mut value, overrides)?;
    absolute_image_path(&mut value, std::path::Path::new("."));
    check_keys(&value)?;
    let file: SceneFile = toml::Value::Table(value)
        .try_into()
        .map_err(|e: toml::de::Error| SceneError::Parse(e.to_string()))?;
    Resolved::from_file(file)
}

/// Loads a built-in scene or file and resolves it with overrides.
pub fn load_scene(name_or_path: &str, overrides: &[String]) -> Result<Resolved, SceneError> {
    let base = builtin_text(name_or_path)
        .is_none()
        .then(|| std::path::Path::new(name_or_path).parent())
        .flatten();
    parse_scene_in(&load_text(name_or_path)?, overrides, base)
}

/// geometry.image made absolute against `base` when it names a file there (and is neither
/// absolute already nor a compiled-in sample).
fn absolute_image_path(value: &mut toml::Table, base: &std::path::Path) {
    let Some(toml::Value::String(path)) = value
        .get_mut("geometry")
        .and_then(|g| g.as_table_mut())
        .and_then(|g| g.get_mut("image"))
    else {
        return;
    };
    if std::path::Path::new(path.as_str()).is_absolute() || media::is_registered(path) {
        return;
    }
    if let Ok(abs) = std::fs::canonicalize(base.join(path.as_str())) {
        *path = abs.display().to_string();
    }
}
