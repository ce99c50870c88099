//! The verification cases. Each reference is computed here from the exact solution (or read
//! from the table it comes from) at the parameters of the case's resolved scene, so a scene
//! whose defaults change keeps an honest reference. Every tolerance is the figure the docs
//! claim for that case, not a value fitted to what the code gives.

use super::{Case, Check, RunSpec, Source, Tier};
use crate::exact;
use crate::scene::voxels::sphere_array_overrides as sphere_volume;
use crate::scene::Resolved;

/// Every case, quick tier first. `verify` runs the quick ones, `verify --full` all.
pub fn cases() -> Vec<Case> {
    let mut b = Builder::default();
    quick(&mut b);
    pictures(&mut b);
    full(&mut b);
    b.cases
}

#[derive(Default)]
struct Builder {
    cases: Vec<Case>,
}

/// The reference of a case: its value from the resolved scene, its kind and a note.
struct Ref {
    value: f64,
    source: Source,
    note: String,
}

impl Builder {
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        tier: Tier,
        name: &str,
        physics: &str,
        claim: &str,
        run: &RunSpec,
        quantity: &str,
        reference: impl FnOnce(&Resolved) -> Option<Ref>,
        check: Check,
    ) {
        let r = crate::scene::load_scene(&run.scene, &run.set)
            .map_err(|e| e.to_string())
            .and_then(|s| {
                reference(&s).ok_or_else(|| "no reference at these parameters".to_string())
            });
        let r = match r {
            Ok(r) => r,
            // a case whose scene no longer resolves fails with the reason (a unit test keeps
            // every case resolvable)
            Err(e) => Ref {
                value: f64::NAN,
                source: Source::Exact,
                note: format!("unavailable: {e}"),
            },
        };
        self.add_known(tier, name, physics, claim, run, quantity, r, check);
    }

    /// A case whose reference follows from the parameters its run sets itself, without
    /// resolving its scene (a generated voxel volume: resolving one builds it).
    #[allow(clippy::too_many_arguments)]
    fn add_known(
        &mut self,
        tier: Tier,
        name: &str,
        physics: &str,
        claim: &str,
        run: &RunSpec,
        quantity: &str,
        r: Ref,
        check: Check,
    ) {
        let (value, source, note) = (r.value, r.source, r.note);
        self.cases.push(Case {
            name: name.to_string(),
            tier,
            physics: physics.to_string(),
            claim: claim.to_string(),
            run: run.clone(),
            quantity: quantity.to_string(),
            reference: value,
            source,
            reference_note: note,
            check,
        });
    }
}

/// A porosity as printed: 0.6, not 0.6000000000000001.
fn short(x: f64) -> String {
    format!("{:.4}", x)
        .trim_end_matches('0')
        .trim_end_matches('.')
        .to_string()
}

fn exact_ref(value: f64, note: impl Into<String>) -> Option<Ref> {
    Some(Ref {
        value,
        source: Source::Exact,
        note: note.into(),
    })
}

/// k of a square, staggered (the square array turned by 45 degrees: isotropic, the same k) or
/// hexagonal array of circular cylinders: converged FEM where tabulated, else Sangani and
/// Acrivos (square and staggered), in m^2.
fn cylinder_array_k(s: &Resolved) -> Option<Ref> {
    let n = s.nominal_porosity;
    let lattice = s.lattice.to_string();
    let (value, from) = exact::cylinder_array_permeability(&lattice, n, s.lx, s.ly)?;
    let table = if lattice == "hexagonal" {
        "hexagonal"
    } else {
        "square"
    };
    Some(match from {
        exact::CylinderArraySource::Fem => Ref {
            value,
            source: Source::Fem,
            note: format!("tools/fem, {table} n = {}", short(n)),
        },
        exact::CylinderArraySource::SanganiAcrivos => Ref {
            value,
            source: Source::Published,
            note: format!("Sangani-Acrivos 1982, c = {:.2}", 1.0 - n),
        },
    })
}

/// Zick & Homsy's drag K of a simple cubic array of spheres at the scene's solid fraction.
fn zick_homsy_k(s: &Resolved) -> Option<Ref> {
    if s.lattice != crate::scene::Lattice::Sc {
        return None;
    }
    let c = 1.0 - s.nominal_porosity;
    Some(Ref {
        value: exact::zick_homsy_simple_cubic(c)?,
        source: Source::Published,
        note: format!("Zick & Homsy 1982, Table 2, c = {}", short(c)),
    })
}

/// The permeability of the simple cubic array of solid fraction `c` that the generated volume
/// of [`sphere_volume`] voxelises, from Zick & Homsy's drag K: k = L^3 / (6 pi a K), the force
/// per sphere balancing the drag, m^2.
fn zick_homsy_volume_k(c: f64) -> Ref {
    Ref {
        value: exact::zick_homsy_simple_cubic_k(c, VOLUME_CELL).unwrap_or(f64::NAN),
        source: Source::Published,
        note: format!(
            "L^3 / (6 pi a K), K: Zick & Homsy 1982, Table 2, c = {}",
            short(c)
        ),
    }
}

/// d* of the analytic simple cubic array of impermeable spheres of solid fraction `c` that a
/// generated volume voxelises (Rayleigh's formula).
fn rayleigh_volume_d_star(c: f64) -> Ref {
    Ref {
        value: exact::simple_cubic_d_star(c, 0.0),
        source: Source::Exact,
        note: format!(
            "Rayleigh 1892 (McKenzie et al. 1978), the analytic array, c = {}",
            short(c)
        ),
    }
}

/// The formation factor 1 / ((1 - c) d*) of the same analytic array.
fn rayleigh_volume_formation_factor(c: f64) -> Ref {
    Ref {
        value: 1.0 / ((1.0 - c) * exact::simple_cubic_d_star(c, 0.0)),
        source: Source::Exact,
        note: format!(
            "1 / ((1 - c) d*), d*: Rayleigh 1892, the analytic array, c = {}",
            short(c)
        ),
    }
}

/// The cell of the generated volumes of the verify cases, m.
const VOLUME_CELL: f64 = crate::scene::voxels::SPHERE_ARRAY_CELL;

/// The picture the extrusion cases take to a volume: a square array of cylinders at porosity
/// 0.8, 256 pixels (`image make square-array --porosity 0.8 --size 256`), compiled in.
const EXTRUDED_PICTURE: &str = "media/square-array-n0.8-256.png";

/// The extrusion cases' runs: [`EXTRUDED_PICTURE`] 128 voxels deep at 5 um voxels (a cell of
/// 1.28 x 1.28 x 0.64 mm), the volume scene's 3x3 tensor, at `across` particles across the
/// critical throat.
fn extruded_square(across: usize) -> RunSpec {
    RunSpec::new(
        "volume",
        &[
            &format!("geometry.image=\"make:extrude?depth=128&image={EXTRUDED_PICTURE}\""),
            "geometry.voxel_size=5e-6",
            "drive.tensor=true",
            &format!("resolution.across={across}"),
        ],
    )
}

/// The extruded square array's k in its plane (Sangani and Acrivos, the continuous array) and
/// along its straight channels (the axial series), m^2.
fn extruded_square_k(axial: bool) -> Ref {
    let side = 256.0 * 5e-6;
    if axial {
        Ref {
            value: exact::square_array_axial_permeability(0.8).unwrap_or(f64::NAN) * side * side,
            source: Source::Exact,
            note: "axial flow along a square array, n = 0.8 (Sparrow & Loeffler 1959 collocation)"
                .into(),
        }
    } else {
        let k = exact::cylinder_array_permeability("square", 0.8, side, side);
        Ref {
            value: k.map_or(f64::NAN, |(k, _)| k),
            source: Source::Published,
            note: "Sangani-Acrivos 1982, square array c = 0.20".into(),
        }
    }
}

/// Hasimoto's dilute limit of the drag K of a cubic array of spheres at the scene's lattice and
/// solid fraction (c <= 0.03).
fn hasimoto_k(s: &Resolved) -> Option<Ref> {
    let lattice = s.lattice.to_string();
    let c = 1.0 - s.nominal_porosity;
    Some(Ref {
        value: exact::hasimoto_dilute_drag(&lattice, c)?,
        source: Source::Published,
        note: format!(
            "Hasimoto 1959, 1 / (1 - alpha c^1/3 + c), {lattice}, c = {}",
            short(c)
        ),
    })
}

/// The seepage velocity U / n of a simple cubic array of spheres, U = F L^3 / (6 pi nu a K)
/// from Zick & Homsy's drag K (F per unit mass of fluid; the force per sphere F rho0 L^3
/// balances the drag).
fn sphere_seepage(s: &Resolved) -> Option<Ref> {
    let k = zick_homsy_k(s)?;
    let a = s.spheres.first()?.r;
    let volume = s.lx * s.ly * s.lz?;
    let u = s.force_magnitude() * volume / (6.0 * std::f64::consts::PI * s.nu * a * k.value);
    Some(Ref {
        value: u / s.nominal_porosity,
        source: k.source,
        note: format!("F L^3 / (6 pi nu a K n), K: {}", k.note),
    })
}

/// The seepage velocity q / n = k F / (nu n) of an array of cylinders, k from
/// [`cylinder_array_k`] (the arrays of Table 5.2 are isotropic: any drive angle).
fn array_seepage(s: &Resolved) -> Option<Ref> {
    let k = cylinder_array_k(s)?;
    Some(Ref {
        value: k.value * s.force_magnitude() / (s.nu * s.nominal_porosity),
        source: k.source,
        note: format!("k F / (nu n), k: {}", k.note),
    })
}

/// A principal value (0: along the major axis, 1: across) of a square array of ellipses.
fn ellipse_d_star(s: &Resolved, which: usize) -> Option<Ref> {
    use crate::geometry::Shape;
    let [inc] = s.inclusions.as_slice() else {
        return None;
    };
    let Shape::Ellipse { a, b, angle } = inc.shape else {
        return None;
    };
    if s.lattice != crate::scene::Lattice::Square {
        return None;
    }
    let (aspect, deg) = (a / b, angle.to_degrees());
    let (d1, d2) = exact::fem_ellipse_d_star(s.nominal_porosity, aspect, deg)?;
    Some(Ref {
        value: if which == 0 { d1 } else { d2 },
        source: Source::Fem,
        note: format!(
            "tools/fem, square n = {}, a/b = {}, {} deg",
            short(s.nominal_porosity),
            short(aspect),
            short(deg)
        ),
    })
}

fn rayleigh(s: &Resolved) -> Option<Ref> {
    let n = s.nominal_porosity;
    exact_ref(
        exact::rayleigh_square_d_star(n),
        format!("Rayleigh, n = {}", short(n)),
    )
}

/// d* of a simple cubic array of impermeable spheres (Rayleigh's formula, within 0.1% of
/// Maxwell's at the solid fractions checked).
fn rayleigh_spheres(s: &Resolved) -> Option<Ref> {
    if s.lattice != crate::scene::Lattice::Sc || s.transport.as_ref()?.beta != 0.0 {
        return None;
    }
    let c = 1.0 - s.nominal_porosity;
    exact_ref(
        exact::simple_cubic_d_star(c, 0.0),
        format!("Rayleigh 1892 (McKenzie et al. 1978), c = {}", short(c)),
    )
}

fn perrins(s: &Resolved) -> Option<Ref> {
    let n = s.nominal_porosity;
    exact_ref(
        exact::perrins_hexagonal_d_star(n),
        format!("Perrins 1979, n = {}", short(n)),
    )
}

/// Eq 5.11: the mean velocity between plates.
fn plates_v_s(s: &Resolved) -> Option<Ref> {
    exact_ref(
        exact::plates_mean_velocity(s.force_magnitude(), s.ly, s.nu),
        "eq 5.11",
    )
}

/// Eq 5.14 at eq 5.11's velocity, D_L / d0.
fn taylor_over_d0(s: &Resolved) -> Option<Ref> {
    let d0 = s.transport.as_ref()?.d0;
    let pe = s.ly * exact::plates_mean_velocity(s.force_magnitude(), s.ly, s.nu) / d0;
    exact_ref(
        exact::taylor_dispersion(pe),
        format!("eq 5.14, Pe = {pe:.4}"),
    )
}

/// eq 5.14 in a volume of solid planes normal to y (`make:planes`): W the pore voxels of the
/// column x = z = 0, the exact mean velocity of plane Poiseuille flow across it.
fn planes_taylor_over_d0(s: &Resolved) -> Option<Ref> {
    let d0 = s.transport.as_ref()?.d0;
    let v = &s.volume.as_ref()?.volume;
    let gap = (0..v.dims[1]).filter(|&j| !v.solid[j * v.dims[0]]).count();
    let w = gap as f64 * v.voxel;
    let pe = w * exact::plates_mean_velocity(s.force_magnitude(), w, s.nu) / d0;
    exact_ref(
        exact::taylor_dispersion(pe),
        format!("eq 5.14 between planes {gap} voxels apart, Pe = {pe:.4}"),
    )
}

fn taylor_d_l(s: &Resolved) -> Option<Ref> {
    let d0 = s.transport.as_ref()?.d0;
    let r = taylor_over_d0(s)?;
    exact_ref(r.value * d0, r.note)
}

/// k of a square duct of side L along x: U nu / F of the series' mean velocity, 0.035144 L^2.
fn duct_k(s: &Resolved) -> Option<Ref> {
    if s.lattice != crate::scene::Lattice::Duct {
        return None;
    }
    let f = s.force[0];
    exact_ref(
        exact::square_duct_mean_velocity(f, s.ly, s.nu) * s.nu / f,
        "square duct series, 0.035144 L^2",
    )
}

fn zero(note: &str) -> impl Fn(&Resolved) -> Option<Ref> + '_ {
    move |_| exact_ref(0.0, note)
}

fn consistency(note: &str) -> impl Fn(&Resolved) -> Option<Ref> + '_ {
    move |_| {
        Some(Ref {
            value: 0.0,
            source: Source::Consistency,
            note: note.to_string(),
        })
    }
}

/// A row of a reference CSV under tests/data, by column name.
fn table_value(
    csv: &str,
    select: impl Fn(&dyn Fn(&str) -> String) -> bool,
    column: &str,
) -> Option<f64> {
    let mut lines = csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<&str> = lines.next()?.split(',').collect();
    lines.find_map(|l| {
        let f: Vec<&str> = l.split(',').map(str::trim).collect();
        let get = |c: &str| {
            header
                .iter()
                .position(|h| *h == c)
                .and_then(|i| f.get(i))
                .map_or(String::new(), |s| s.to_string())
        };
        select(&get).then(|| get(column).parse().ok()).flatten()
    })
}

const COMPOSITE: &str = include_str!("../../tests/data/diffusion_composite.csv");
const TRANSPORT: &str = include_str!("../../tests/data/transport.csv");

fn perrins_composite(s: &Resolved) -> Option<Ref> {
    let (n, beta) = (s.nominal_porosity, s.transport.as_ref()?.beta);
    let v = table_value(
        COMPOSITE,
        |g| {
            g("n").parse::<f64>().is_ok_and(|x| (x - n).abs() < 1e-9)
                && g("beta")
                    .parse::<f64>()
                    .is_ok_and(|x| (x - beta).abs() < 1e-9)
        },
        "d_star_perrins_1979",
    )?;
    Some(Ref {
        value: v,
        source: Source::Published,
        note: format!("Perrins 1979, n = {}, beta = {beta}", short(n)),
    })
}

/// Table 5.3's value of `column` for the report's case `case`.
fn table_5_3(case: &'static str, column: &'static str) -> impl Fn(&Resolved) -> Option<Ref> {
    move |_| {
        Some(Ref {
            value: table_value(TRANSPORT, |g| g("case") == case, column)?,
            source: Source::Report,
            note: format!("Table 5.3 {case}"),
        })
    }
}

/// The quick tier: every physics at a resolution that runs in seconds to a minute, the
/// tolerance the docs claim at that resolution.
fn quick(b: &mut Builder) {
    use Check::{Absolute, AtMost, Relative};
    use Tier::Quick;
    let square = RunSpec::new("square-lattice", &[]);
    let k_claim = "at the default 20 across the smallest feature: k within 1% of converged FEM";
    b.add(
        Quick,
        "flow/square-n0.5/k",
        "flow",
        &format!("square array n = 0.5 {k_claim}"),
        &square,
        "permeability",
        cylinder_array_k,
        Relative(0.01),
    );
    let square6 = RunSpec::new("square-lattice", &["geometry.porosity=0.6"]);
    b.add(
        Quick,
        "flow/square-n0.6/k",
        "flow",
        &format!("square array n = 0.6 {k_claim}"),
        &square6,
        "permeability",
        cylinder_array_k,
        Relative(0.01),
    );
    let hex = RunSpec::new("hexagonal-lattice", &["geometry.porosity=0.6"]);
    b.add(
        Quick,
        "flow/hexagonal-n0.6/k",
        "flow",
        &format!("hexagonal array n = 0.6 {k_claim}"),
        &hex,
        "permeability",
        cylinder_array_k,
        Relative(0.01),
    );
    let poiseuille = RunSpec::new("poiseuille", &["resolution.across=20"]);
    b.add(
        Quick,
        "channel/poiseuille-20/profile",
        "channel",
        "Poiseuille flow at 20 across: the steady profile within 2% of the peak of eq 3.66",
        &poiseuille,
        "profile_error",
        zero("eq 3.66"),
        AtMost(0.02),
    );
    let couette = RunSpec::new("couette", &["resolution.across=20"]);
    b.add(
        Quick,
        "channel/couette-20/profile",
        "channel",
        "Couette flow at 20 across: the steady profile within 2% of u0 of eq 3.64",
        &couette,
        "profile_error",
        zero("eq 3.64"),
        AtMost(0.02),
    );
    // 3D channels: the square duct's steady solve against its series (32k particles, 10 s)
    let duct = RunSpec::new("duct", &[]);
    b.add(
        Quick,
        "channel/duct-30/profile",
        "channel",
        "square duct at 30 across, the steady solve: the profile within 0.5% of the peak of the series",
        &duct,
        "profile_error",
        zero("the duct's series (exact::square_duct)"),
        AtMost(0.005),
    );
    b.add(
        Quick,
        "channel/duct-30/k",
        "channel",
        "square duct at 30 across, the steady solve: k within 1% of the series' 0.035144 L^2",
        &duct,
        "permeability",
        duct_k,
        Relative(0.01),
    );
    // 3D: the simple cubic array of spheres, by the steady solve
    let spheres = RunSpec::new("sphere-sc", &["resolution.across=16"]);
    b.add(
        Quick,
        "spheres/sc-0.216-16/K",
        "flow",
        "simple cubic array of spheres, c = 0.216, at 16 across the cell (4 across the throat), the steady solve: Zick & Homsy's drag K within 2%",
        &spheres,
        "drag_K",
        zick_homsy_k,
        Relative(0.02),
    );
    // the same array as a voxel volume (the volume scene's sample), its walls the sub-voxel
    // contour of the voxels
    let [image, voxel] = sphere_volume(0.216, 48);
    let voxels = RunSpec::new("volume", &[&image, &voxel, "drive.tensor=false"]);
    b.add_known(
        Quick,
        "volumes/sc-0.216-48/k",
        "flow",
        "simple cubic array of spheres, c = 0.216, as 48 voxels a side, the volume scene's defaults (15 across the critical throat): k within 3% of Zick & Homsy's",
        &voxels,
        "permeability",
        zick_homsy_volume_k(0.216),
        Relative(0.03),
    );
    // the diffusivity and formation factor of the same voxelised array
    let voxels_d = RunSpec::new("volume-diffusivity", &[&image, &voxel]);
    b.add_known(
        Quick,
        "volumes/sc-diffusivity-0.216-48/d_xx",
        "diffusivity",
        "d* of a simple cubic array of impermeable spheres, c = 0.216, as 48 voxels a side, the volume-diffusivity scene's defaults (20 across the critical throat): within 1% of Rayleigh's formula for the analytic array",
        &voxels_d,
        "d_star.xx",
        rayleigh_volume_d_star(0.216),
        Relative(0.01),
    );
    b.add_known(
        Quick,
        "volumes/sc-diffusivity-0.216-48/F",
        "diffusivity",
        "the formation factor F = 1 / (n d*) of the same volume (n its voxels' porosity) within 1% of the analytic array's, 1 / ((1 - c) d*) by Rayleigh's formula",
        &voxels_d,
        "formation_factor.0",
        rayleigh_volume_formation_factor(0.216),
        Relative(0.01),
    );
    // a picture extruded along z: its tensor in its plane and along its straight channels
    let extruded = extruded_square(15);
    for (entry, axial) in [("xx", false), ("zz", true)] {
        b.add_known(
            Quick,
            &format!("extrusion/square-n0.8-15/k_{entry}"),
            "tensor",
            if axial {
                "a square array picture (n = 0.8, 256 pixels) extruded 128 voxels along z, the volume scene's defaults (15 across the critical throat): k_zz within 2% of the axial flow's series"
            } else {
                "the same extrusion: k_xx (in the picture's plane) within 2% of the array's Sangani-Acrivos k"
            },
            &extruded,
            &format!("permeability_tensor.{entry}"),
            extruded_square_k(axial),
            Relative(0.02),
        );
    }
    // tracers in 3D: the steady solve's field frozen, the tracers' v_s and n_eff
    let sphere_tracers = RunSpec::new(
        "sphere-sc-tracers",
        &["resolution.across=16", "tracers.duration=10"],
    );
    b.add(
        Quick,
        "tracers/sphere-sc-16/v_s",
        "tracers",
        "tracers through the simple cubic array of spheres (c = 0.216) at 16 across, the steady solve's field frozen: v_s within 2% of Zick & Homsy's U / n",
        &sphere_tracers,
        "seepage_velocity.L",
        sphere_seepage,
        Relative(0.02),
    );
    b.add(
        Quick,
        "tracers/sphere-sc-16/n_eff",
        "tracers",
        "the same tracers' effective porosity (eq 5.17) within 2% of the porosity (the pore is connected: all of it carries flow)",
        &sphere_tracers,
        "effective_porosity",
        |s| exact_ref(s.nominal_porosity, "the nominal porosity 1 - c"),
        Relative(0.02),
    );
    let spheres_d = RunSpec::new("sphere-sc-diffusivity", &["resolution.across=24"]);
    b.add(
        Quick,
        "spheres/sc-diffusivity-0.216-24/d_xx",
        "diffusivity",
        "d* of a simple cubic array of impermeable spheres, c = 0.216, at 24 across the cell: within 1% of Rayleigh's formula",
        &spheres_d,
        "d_star.xx",
        rayleigh_spheres,
        Relative(0.01),
    );
    // the explicit run, the independent cross-check of the steady solve the arrays default to
    // (one load here; its tensor's second load in the full tier)
    let explicit = RunSpec::new("square-lattice", &["numerics.flow_solver=\"explicit\""]);
    let explicit_claim = "the explicit run (weakly compressible SPH stepped to steady state, the cross-check of the default steady solve)";
    b.add(
        Quick,
        "explicit/square-n0.5/k",
        "explicit",
        &format!("{explicit_claim}: k within 1% of converged FEM"),
        &explicit,
        "permeability",
        cylinder_array_k,
        Relative(0.01),
    );
    b.add(
        Quick,
        "explicit/square-n0.5/darcy-check",
        "explicit",
        "eq 3.70 in the explicit run: n_s k Fbar_d = A_cell to 0.5% (the momentum balance, a consistency check)",
        &explicit,
        "darcy_check_error",
        consistency("eq 3.70 holds at steady state by the momentum balance"),
        Absolute(0.005),
    );
    for (scene, reference) in [
        (
            "diffusivity-square",
            rayleigh as fn(&Resolved) -> Option<Ref>,
        ),
        ("diffusivity-staggered", rayleigh),
        ("diffusivity-hexagonal", perrins),
    ] {
        let run = RunSpec::new(scene, &[]);
        let array = scene.trim_start_matches("diffusivity-");
        b.add(
            Quick,
            &format!("diffusivity/{array}-n0.6/d_xx"),
            "diffusivity",
            "d* at the default 30 across the smallest feature within 0.5% of the exact value",
            &run,
            "d_star.xx",
            reference,
            Relative(0.005),
        );
    }
    let composite = RunSpec::new("diffusivity-composite", &[]);
    b.add(
        Quick,
        "composite/n0.6-beta2/d_xx",
        "composite",
        "a conducting medium (beta = 2) at 100 across the cell: d* within 1% of Perrins et al.",
        &composite,
        "d_star.xx",
        perrins_composite,
        Relative(0.01),
    );
    // Table 4.3's sq8: elliptical cylinders at 45 degrees, the tensor's principal values
    let ellipse = RunSpec::new("diffusivity-ellipse", &[]);
    for (i, which) in [(0, "d1"), (1, "d2")] {
        b.add(
            Quick,
            &format!("diffusivity/ellipse-sq8/{which}"),
            "diffusivity",
            &format!("Table 4.3's sq8 ellipse (n = 0.8, a/b = 2, 45 degrees) at the default resolution: the principal {which} within 0.5% of converged FEM"),
            &ellipse,
            &format!("principal.{i}"),
            move |s: &Resolved| ellipse_d_star(s, i),
            Relative(0.005),
        );
    }
    b.add(
        Quick,
        "diffusivity/ellipse-sq8/theta",
        "diffusivity",
        "the principal axis of the sq8 ellipse within 1 degree of its major axis (45 degrees, by symmetry)",
        &ellipse,
        "theta_deg",
        |_: &Resolved| exact_ref(45.0, "symmetry: the major axis"),
        Absolute(1.0),
    );
    let slab = RunSpec::new("diffusion-slab", &[]);
    b.add(
        Quick,
        "source/slab/profile",
        "source",
        "a slab source: C within 0.5% of C0 of eq 4.22 at every comparison time",
        &slab,
        "max_profile_error",
        zero("eq 4.22 over the periodic images"),
        AtMost(0.005),
    );
    let disk = RunSpec::new("diffusion-cylinder-source", &["resolution.dx=4e-5"]);
    b.add(
        Quick,
        "source/disk-12.5-across-R/profile",
        "source",
        "a disk source at half the scene's resolution (12.5 across R): C within 1% of C0 of eq 4.24",
        &disk,
        "max_profile_error",
        zero("eq 4.24 over the periodic images"),
        AtMost(0.01),
    );
    let cell = RunSpec::new(
        "taylor",
        &["transport.problem=\"cell\"", "resolution.across=30"],
    );
    b.add(
        Quick,
        "cell/taylor-30-across/D_L",
        "cell",
        "the cell problem between plates at 30 across: D_L / d0 within 0.5% of eq 5.14",
        &cell,
        "cell_problem.D_L_over_d0",
        taylor_over_d0,
        Relative(0.005),
    );
    b.add(
        Quick,
        "cell/taylor-30-across/D_T",
        "cell",
        "between plates D_T is d0 (Taylor-Aris: along the plates, normal to the flow)",
        &cell,
        "cell_problem.D_T_over_d0",
        |_| exact_ref(1.0, "Taylor-Aris"),
        Absolute(1e-12),
    );
    // the 3D cell problem end to end: the steady Stokes flow and the cell problem between
    // the solid planes of a volume, 28 voxels (and particles) across the 0.7 mm gap, 6 voxels
    // of solid (thicker than a kernel support), 14 along x and z
    let planes = RunSpec::new(
        "volume",
        &[
            "geometry.image=\"make:planes?gap=28&period=34&side=14\"",
            "geometry.voxel_size=2.5e-5",
            "resolution.dx=2.5e-5",
            "drive.tensor=false",
            "transport.problem=\"cell\"",
            "transport.d0=1e-8",
        ],
    );
    b.add(
        Quick,
        "cell/taylor-3d-planes-28/D_L",
        "cell",
        "the 3D cell problem between voxel planes at 28 across the gap, in its steady SPH flow: D_L / d0 within 1% of eq 5.14",
        &planes,
        "cell_problem.D_L_over_d0",
        planes_taylor_over_d0,
        Relative(0.01),
    );
    b.add(
        Quick,
        "cell/taylor-3d-planes-28/D_T2",
        "cell",
        "between voxel planes D_T2 (along the planes, normal to the flow) is d0",
        &planes,
        "cell_problem.D_T2_over_d0",
        |_| exact_ref(1.0, "Taylor-Aris"),
        Absolute(1e-6),
    );
    let plume = RunSpec::new(
        "taylor",
        &[
            "resolution.across=20",
            "transport.cells=[24,1]",
            "transport.source_cell=[4,0]",
        ],
    );
    b.add(
        Quick,
        "plume/taylor-20-across/D_L",
        "plume",
        "a plume between plates at 20 across: D_L within 1.5% of eq 5.14",
        &plume,
        "D_L",
        taylor_d_l,
        Relative(0.015),
    );
    b.add(Quick, "plume/taylor-20-across/v_s", "plume", "the plume's seepage velocity within 3% of eq 5.11 (the flow itself is 1-2% fast at 20 across)", &plume, "seepage_velocity.L", plates_v_s, Relative(0.03));
    b.add(
        Quick,
        "plume/taylor-20-across/m0",
        "plume",
        "solute conserved: M0 = 1 to 1e-6",
        &plume,
        "plume_m0",
        |_| exact_ref(1.0, "conservation"),
        Absolute(1e-6),
    );
    let tracers = RunSpec::new(
        "convection-square",
        &["tracers.duration=10", "numerics.transport_flow=\"frozen\""],
    );
    b.add(Quick, "tracers/square-54-across/v_s", "tracers", "tracers through the square array at the scene's 54 across the cell (frozen flow): v_s within 1% of k F / (nu n), k of Sangani-Acrivos", &tracers, "seepage_velocity.L", array_seepage, Relative(0.01));
    b.add(
        Quick,
        "tracers/square-54-across/n_eff",
        "tracers",
        "effective porosity (eq 5.17) within 2% of Table 5.3",
        &tracers,
        "effective_porosity",
        table_5_3("convection1", "n_eff"),
        Relative(0.02),
    );
}

/// The full tier: the published figures at the resolution the docs state.
/// Pictures of random media nobody tuned on at the image scenes' own defaults, against
/// converged finite elements of the disks they were drawn from: the tensor within 1%, d*
/// within 0.5%, principal axes within 0.5 degree (both media are anisotropic by 10-50%).
fn pictures(b: &mut Builder) {
    use Check::{Absolute, Relative};
    use Tier::{Full, Quick};
    for (tier, slug, picture) in [
        (
            Quick,
            "overlapping-disks",
            "media/overlapping-disks-1024.png",
        ),
        (Full, "spaced-disks", "media/spaced-disks-1024.png"),
    ] {
        let image = format!("geometry.image=\"{picture}\"");
        let sets = [image.as_str(), "geometry.pixel_size=1e-6"];
        let flow = RunSpec::new("image", &[&sets[..], &["drive.tensor=true"]].concat());
        let diffusion = RunSpec::new("image-diffusivity", &sets);
        let fem = move |s: &Resolved, pick: &dyn Fn(&exact::FemMedium) -> f64, area: bool| {
            let m = exact::fem_random_medium(picture)?;
            Some(Ref {
                value: pick(&m) * if area { s.lx * s.ly } else { 1.0 },
                source: Source::Fem,
                note: format!("tools/fem/periodic_disks.py, {picture}"),
            })
        };
        let what = format!("the {slug} picture (random disks, 1024 pixels)");
        // an axis is a result only where the principal values differ by more than 5%
        let anisotropy = |t: [f64; 3]| {
            let (m, r) = (
                0.5 * (t[0] + t[2]),
                (0.25 * (t[0] - t[2]).powi(2) + t[1] * t[1]).sqrt(),
            );
            (m + r) / (m - r) - 1.0
        };
        type Pick = fn(&exact::FemMedium) -> f64;
        // (run, its scene, physics, symbol, result key, k's cell-area units, tolerance,
        // the FEM tensor, its axis)
        let results: [(
            &RunSpec,
            &str,
            &str,
            &str,
            &str,
            bool,
            f64,
            fn(&exact::FemMedium) -> [f64; 3],
            Pick,
        ); 2] = [
            (
                &flow,
                "image",
                "tensor",
                "k",
                "permeability_tensor",
                true,
                0.005,
                |m| m.k,
                |m| m.k_angle_deg,
            ),
            (
                &diffusion,
                "image-diffusivity",
                "diffusivity",
                "d",
                "d_star",
                false,
                0.005,
                |m| m.d,
                |m| m.d_angle_deg,
            ),
        ];
        for (run, scene, physics, symbol, key, area, tol, tensor, axis) in results {
            for (i, entry) in [(0, "xx"), (2, "yy")] {
                let name = format!("{symbol}_{entry}");
                b.add(
                    tier,
                    &format!("image/{slug}/{name}"),
                    physics,
                    &format!("{what} at the {scene} scene's defaults: {name} within {}% of converged FEM", 100.0 * tol),
                    run,
                    &format!("{key}.{entry}"),
                    move |s: &Resolved| fem(s, &|m| tensor(m)[i], area),
                    Relative(tol),
                );
            }
            if exact::fem_random_medium(picture).is_some_and(|m| anisotropy(tensor(&m)) > 0.05) {
                let (quantity, what_axis) = if area {
                    (format!("{key}.theta_deg"), "k")
                } else {
                    ("theta_deg".to_string(), "d*")
                };
                b.add(
                    tier,
                    &format!("image/{slug}/{symbol}_angle"),
                    physics,
                    &format!("{what} at the {scene} scene's defaults: the principal axis of {what_axis} within 0.5 degree of converged FEM"),
                    run,
                    &quantity,
                    move |s: &Resolved| fem(s, &axis, false),
                    Absolute(0.5),
                );
            }
        }
    }
}

fn full(b: &mut Builder) {
    use Tier::Full;
    // Zick & Homsy's Table 2 rows by the steady solve at 32 across the cell (24-31k fluid
    // particles, minutes each), and the 3x3 tensor's isotropy at the default 24 across
    for c in [0.064, 0.125, 0.216] {
        let run = RunSpec::new(
            "sphere-sc",
            &[
                &format!("geometry.solid_fraction={c}"),
                "resolution.across=32",
            ],
        );
        b.add(
            Full,
            &format!("spheres/sc-{c}-32/K"),
            "flow",
            "simple cubic arrays of spheres at 32 across the cell, the steady solve: Zick & Homsy's drag K within 1%",
            &run,
            "drag_K",
            zick_homsy_k,
            Check::Relative(0.01),
        );
    }
    // the arrays as voxel volumes of 64, 96 and 128 voxels a side, the volume scene's defaults
    for c in [0.125, 0.216] {
        for n in [64, 96, 128] {
            let [image, voxel] = sphere_volume(c, n);
            let run = RunSpec::new("volume", &[&image, &voxel, "drive.tensor=false"]);
            let (claim, tolerance) = if n == 128 {
                ("simple cubic arrays of spheres as voxel volumes of 128 voxels a side, the volume scene's defaults (15 across the critical throat): k within 2% of Zick & Homsy's", 0.02)
            } else {
                ("simple cubic arrays of spheres as voxel volumes of 64 and 96 voxels a side, the volume scene's defaults (15 across the critical throat): k within 3% of Zick & Homsy's", 0.03)
            };
            b.add_known(
                Full,
                &format!("volumes/sc-{c}-{n}/k"),
                "flow",
                claim,
                &run,
                "permeability",
                zick_homsy_volume_k(c),
                Check::Relative(tolerance),
            );
        }
    }
    // the extrusion at 24 across its throat: the picture's tensor in the plane, the axial
    // series along z
    let extruded = extruded_square(24);
    for (entry, axial, tolerance) in [
        ("xx", false, 0.005),
        ("yy", false, 0.005),
        ("zz", true, 0.01),
    ] {
        b.add_known(
            Full,
            &format!("extrusion/square-n0.8-24/k_{entry}"),
            "tensor",
            if axial {
                "the square array picture extruded along z at 24 across the critical throat: k_zz within 1% of the axial flow's series"
            } else {
                "the square array picture extruded along z at 24 across the critical throat: k_xx and k_yy within 0.5% of the array's Sangani-Acrivos k"
            },
            &extruded,
            &format!("permeability_tensor.{entry}"),
            extruded_square_k(axial),
            Check::Relative(tolerance),
        );
    }
    // their diffusivities at 128 voxels a side, at the scene's 20 and at 40 across the throat
    for c in [0.125, 0.216] {
        let [image, voxel] = sphere_volume(c, 128);
        for (across, tolerance) in [(20, 0.01), (40, 0.005)] {
            let run = RunSpec::new(
                "volume-diffusivity",
                &[&image, &voxel, &format!("resolution.across={across}")],
            );
            b.add_known(
                Full,
                &format!("volumes/sc-diffusivity-{c}-128-{across}/d_xx"),
                "diffusivity",
                if across == 20 {
                    "d* of simple cubic arrays of impermeable spheres as voxel volumes of 128 voxels a side, the volume-diffusivity scene's defaults (20 across the critical throat): within 1% of Rayleigh's formula for the analytic array"
                } else {
                    "the same volumes at 40 across the critical throat: d* within 0.5% of Rayleigh's formula"
                },
                &run,
                "d_star.xx",
                rayleigh_volume_d_star(c),
                Check::Relative(tolerance),
            );
        }
    }
    // conducting spheres (beta = 2) as the volume scene's 48 voxels, solid carriers on the
    // lattice nodes in the solid
    let [image, voxel] = sphere_volume(0.216, 48);
    let run = RunSpec::new("volume-diffusivity", &[&image, &voxel, "transport.beta=2"]);
    b.add_known(
        Full,
        "volumes/sc-conducting-0.216-48-beta2/d_xx",
        "diffusivity",
        "d* of a simple cubic array of conducting spheres (beta = 2), c = 0.216, as 48 voxels a side at the volume-diffusivity scene's defaults: within 1% of Rayleigh's formula",
        &run,
        "d_star.xx",
        Ref {
            value: exact::simple_cubic_d_star(0.216, 2.0),
            source: Source::Exact,
            note: "Rayleigh 1892 (McKenzie et al. 1978), the analytic array, c = 0.216, beta = 2"
                .into(),
        },
        Check::Relative(0.01),
    );
    // the body- and face-centred arrays in the dilute limit (Zick & Homsy's tables for them are
    // not in reach here): two and four spheres in the cell, radius 4.7 and 3.8 dx
    for lattice in ["bcc", "fcc"] {
        let run = RunSpec::new(
            &format!("sphere-{lattice}"),
            &["geometry.solid_fraction=0.027", "resolution.across=32"],
        );
        b.add(
            Full,
            &format!("spheres/{lattice}-0.027-32/K"),
            "flow",
            "body- and face-centred cubic arrays of spheres at c = 0.027, 32 across the cell, the steady solve: the drag K within 1% of Hasimoto's dilute limit (whose c^2 term, unknown for these lattices, is 0.19% for the simple cubic one)",
            &run,
            "drag_K",
            hasimoto_k,
            Check::Relative(0.01),
        );
    }
    // d* of impermeable spheres at 40 across the cell (50-86k carriers, seconds each)
    for c in [0.064, 0.125, 0.216] {
        let run = RunSpec::new(
            "sphere-sc-diffusivity",
            &[
                &format!("geometry.solid_fraction={c}"),
                "resolution.across=40",
            ],
        );
        b.add(
            Full,
            &format!("spheres/sc-diffusivity-{c}-40/d_xx"),
            "diffusivity",
            "d* of simple cubic arrays of impermeable spheres at 40 across the cell: within 0.5% of Rayleigh's formula",
            &run,
            "d_star.xx",
            rayleigh_spheres,
            Check::Relative(0.005),
        );
    }
    let explicit_tensor = RunSpec::new(
        "square-lattice",
        &["numerics.flow_solver=\"explicit\"", "drive.tensor=true"],
    );
    b.add(
        Full,
        "explicit/square-n0.5/k_yy",
        "tensor",
        "the explicit run's tensor, the second load (driven along y on the first load's particles): k_yy within 1% of converged FEM",
        &explicit_tensor,
        "permeability_tensor.yy",
        cylinder_array_k,
        Check::Relative(0.01),
    );
    // 3D channels at 30 across started from rest, against their series at the run's end
    for (name, run, claim) in [
        (
            "channel/duct-30-explicit/profile",
            RunSpec::new("duct", &["numerics.flow_solver=\"explicit\""]),
            "square duct at 30 across, the explicit run from rest to t = 0.3 s: the start-up within 0.5% of the peak of the series",
        ),
        (
            "channel/poiseuille-3d-30/profile",
            RunSpec::new("poiseuille-3d", &[]),
            "Poiseuille flow between plates in 3D at 30 across, from rest to t = 0.3 s: within 0.5% of the peak of eq 3.66",
        ),
    ] {
        b.add(
            Full,
            name,
            "channel",
            claim,
            &run,
            "profile_error",
            zero("the series (eq 3.66, exact::square_duct)"),
            Check::AtMost(0.005),
        );
    }
    let tensor = RunSpec::new("sphere-sc", &["drive.tensor=true"]);
    b.add(
        Full,
        "spheres/sc-0.216-24/tensor-asymmetry",
        "flow",
        "the 3x3 permeability tensor of a simple cubic array from three loads: symmetric within 0.5% of k1",
        &tensor,
        "permeability_tensor.asymmetry",
        zero("a cubic array's tensor is isotropic"),
        Check::AtMost(0.005),
    );
    // Tables 3.1 and 3.2: the default flow resolution at every tabulated porosity
    for (scene, lattice) in [
        ("square-lattice", "square"),
        ("hexagonal-lattice", "hexagonal"),
    ] {
        for n in [0.3, 0.4, 0.5, 0.6] {
            let p = format!("geometry.porosity={n}");
            let (run, tol, how) = if n < 0.35 {
                // 20 across its 68 um throat would be ~220k particles (an hour): 13 across
                (
                    RunSpec::new(scene, &[&p, "resolution.across=13"]),
                    0.02,
                    "13 across the throat",
                )
            } else {
                (
                    RunSpec::new(scene, &[&p]),
                    0.01,
                    "the default 20 across the smallest feature",
                )
            };
            let table = if lattice == "square" { "3.1" } else { "3.2" };
            b.add(
                Full,
                &format!("table-{table}/{lattice}-n{n}/k"),
                "flow",
                &format!(
                    "{lattice} array n = {n} at {how}: k within {}% of converged FEM",
                    100.0 * tol
                ),
                &run,
                "permeability",
                cylinder_array_k,
                Check::Relative(tol),
            );
        }
    }
    for n in [0.8, 0.9] {
        let run = RunSpec::new("square-lattice", &[&format!("geometry.porosity={n}")]);
        b.add(
            Full,
            &format!("flow/square-n{n}/k"),
            "flow",
            &format!(
                "square array n = {n} at the default resolution: k within 1% of Sangani-Acrivos"
            ),
            &run,
            "permeability",
            cylinder_array_k,
            Check::Relative(0.01),
        );
    }
    // Table 3.1 simulations 2-6: Darcy's law over the forces (and sound speeds) of the table
    for (f, c) in [
        (0.049, 0.045),
        (0.0392, 0.04),
        (0.0245, 0.032),
        (0.0098, 0.02),
        (0.0049, 0.014),
    ] {
        let run = RunSpec::new(
            "square-lattice",
            &[
                &format!("drive.force={f}"),
                &format!("fluid.sound_speed={c}"),
                // (the steady solve is linear in the force: Darcy's law is a test of the
                // weakly compressible run)
                "numerics.flow_solver=\"explicit\"",
            ],
        );
        b.add(Full, &format!("table-3.1/darcy-f{f}/k"), "flow", "k does not depend on the force (Darcy's law): within 1% of FEM at every force of Table 3.1", &run, "permeability", cylinder_array_k, Check::Relative(0.01));
    }
    // Table 4.2: the default diffusivity resolution at every porosity of the table
    for (array, ns) in [
        ("square", &[0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9][..]),
        ("staggered", &[0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]),
        ("hexagonal", &[0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]),
    ] {
        for &n in ns {
            let run = RunSpec::new(
                &format!("diffusivity-{array}"),
                &[&format!("geometry.porosity={n}")],
            );
            let tol = if n < 0.35 && array != "hexagonal" {
                0.01
            } else {
                0.005
            };
            let reference = if array == "hexagonal" {
                perrins
            } else {
                rayleigh
            };
            b.add(Full, &format!("table-4.2/{array}-n{n}/d_xx"), "diffusivity", &format!("d* at the default 30 across the smallest feature within {}% of the exact value", 100.0 * tol), &run, "d_star.xx", reference, Check::Relative(tol));
        }
    }
    // Table 4.1: composite media at 200 across the cell (the report's 46k particles)
    for n in [0.6, 0.4] {
        for beta in [2.0, 5.0, 10.0] {
            let run = RunSpec::new(
                "diffusivity-composite",
                &[
                    &format!("geometry.porosity={n}"),
                    &format!("transport.beta={beta}"),
                    "resolution.across=200",
                ],
            );
            b.add(
                Full,
                &format!("table-4.1/n{n}-beta{beta}/d_xx"),
                "composite",
                "composite media at 200 across the cell: d* within 1.5% of Perrins et al.",
                &run,
                "d_star.xx",
                perrins_composite,
                Check::Relative(0.015),
            );
        }
    }
    // Couette and Poiseuille at 50 across (section 3.4.1)
    let poiseuille = RunSpec::new("poiseuille", &[]);
    b.add(
        Full,
        "channel/poiseuille-50/profile",
        "channel",
        "Poiseuille flow at 50 across: the steady profile within 0.5% of the peak of eq 3.66",
        &poiseuille,
        "profile_error",
        zero("eq 3.66"),
        Check::AtMost(0.005),
    );
    let couette = RunSpec::new("couette", &[]);
    b.add(
        Full,
        "channel/couette-50/profile",
        "channel",
        "Couette flow at 50 across: the steady profile within 0.5% of u0 of eq 3.64",
        &couette,
        "profile_error",
        zero("eq 3.64"),
        Check::AtMost(0.005),
    );
    // the disk source at the scene's resolution (25 across R)
    let disk = RunSpec::new("diffusion-cylinder-source", &[]);
    b.add(
        Full,
        "source/disk-25-across-R/profile",
        "source",
        "a disk source at 25 across R: C within 0.5% of C0 of eq 4.24",
        &disk,
        "max_profile_error",
        zero("eq 4.24 over the periodic images"),
        Check::AtMost(0.005),
    );
    // Table 5.1: Taylor dispersion at the report's 50 across, the plume and the cell problem
    for f in [0.05, 0.10, 0.15] {
        let force = format!("drive.force={f}");
        let plume = RunSpec::new("taylor", &[&force]);
        b.add(
            Full,
            &format!("table-5.1/f{f}/D_L"),
            "plume",
            "Taylor dispersion at 50 across: D_L within 1.5% of eq 5.14",
            &plume,
            "D_L",
            taylor_d_l,
            Check::Relative(0.015),
        );
        b.add(
            Full,
            &format!("table-5.1/f{f}/v_s"),
            "plume",
            "the plume's seepage velocity within 0.5% of eq 5.11",
            &plume,
            "seepage_velocity.L",
            plates_v_s,
            Check::Relative(0.005),
        );
        let cell = RunSpec::new("taylor", &[&force, "transport.problem=\"cell\""]);
        b.add(
            Full,
            &format!("table-5.1/f{f}/cell-D_L"),
            "cell",
            "the cell problem at 50 across: D_L / d0 within 0.5% of eq 5.14",
            &cell,
            "cell_problem.D_L_over_d0",
            taylor_over_d0,
            Check::Relative(0.005),
        );
    }
    // Table 5.3: tracer convection through the five arrays of Table 5.2, 200 s of travel in
    // the frozen steady flow (a live flow takes 30-80 min per array on 2 cores, the frozen one
    // about a minute; the flow is steady either way)
    for (scene, case) in [
        ("convection-square", "convection1"),
        ("convection-staggered", "convection2"),
        ("convection-staggered-30", "convection3"),
        ("convection-hexagonal", "convection4"),
        ("convection-hexagonal-45", "convection5"),
    ] {
        let run = RunSpec::new(scene, &["numerics.transport_flow=\"frozen\""]);
        let short = scene.trim_start_matches("convection-");
        b.add(
            Full,
            &format!("table-5.3/{short}/tortuosity"),
            "tracers",
            "tortuosity (eq 5.16) within 3% of Table 5.3",
            &run,
            "tortuosity",
            table_5_3(case, "tortuosity"),
            Check::Relative(0.03),
        );
        b.add(
            Full,
            &format!("table-5.3/{short}/n_eff"),
            "tracers",
            "effective porosity (eq 5.17) within 2% of Table 5.3",
            &run,
            "effective_porosity",
            table_5_3(case, "n_eff"),
            Check::Relative(0.02),
        );
        b.add(
            Full,
            &format!("table-5.3/{short}/v_s"),
            "tracers",
            "the tracers' seepage velocity within 3% of k F / (nu n)",
            &run,
            "seepage_velocity.L",
            array_seepage,
            Check::Relative(0.03),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_case_resolves_with_a_finite_reference_and_a_unique_name() {
        let all = cases();
        let mut names = std::collections::BTreeSet::new();
        for c in &all {
            assert!(names.insert(c.name.clone()), "two cases named {}", c.name);
            assert!(c.reference.is_finite(), "{}: {}", c.name, c.reference_note);
            assert!(c.check.limit() > 0.0, "{}", c.name);
        }
        assert!(all.iter().any(|c| c.tier == Tier::Quick));
        assert!(all.iter().any(|c| c.tier == Tier::Full));
    }

    #[test]
    fn references_are_the_exact_values() {
        let all = cases();
        let get = |n: &str| all.iter().find(|c| c.name == n).unwrap().reference;
        // Rayleigh at n = 0.6 and eq 5.14 at F = 0.05 (Pe = 4.1667): the values the docs quote
        assert!((get("diffusivity/square-n0.6/d_xx") - 0.7089).abs() < 5e-5);
        assert!((get("cell/taylor-30-across/D_L") - 1.08267).abs() < 1e-5);
        // FEM square n = 0.5 over L = 1.2 mm
        assert!((get("flow/square-n0.5/k") / (1.8777654e-3 * 1.44e-6) - 1.0).abs() < 1e-12);
        // the staggered array is the square one turned by 45 degrees: the same k, the same v_s
        // at any drive angle (the two cells of Table 5.2 agree to their 7 digits)
        let (sq, st) = (get("table-5.3/square/v_s"), get("table-5.3/staggered/v_s"));
        assert!((st / sq - 1.0).abs() < 1e-6, "{st} against {sq}");
        assert_eq!(get("table-5.3/staggered-30/v_s"), st);
    }
}
