//! `poresph image check` and `poresph image make`: a picture of a medium looked at before any
//! run, and sample media for tests and for users without a picture of their own.

use crate::commands::BadInput;
use anyhow::Result;
use clap::Subcommand;
use poresph::geometry::raster;
use poresph::scene::media::{self, MediumSpec, Periodic, SolidRule, Tone};
use std::path::PathBuf;

/// Particles across the critical throat that `image check` sizes a run for (the report
/// recommends 15-20; fewer than 5 are refused).
const THROAT_ACROSS: f64 = 15.0;
/// Particle-steps per second of a flow run on this machine's two cores (BENCHMARKS.md).
const PARTICLE_STEPS_PER_SECOND: f64 = 1.0e6;

#[derive(Subcommand, Debug)]
pub enum ImageAction {
    /// Check a picture of one periodic cell: size, porosity, percolation in x and y, isolated
    /// pores, critical throat, and the resolution (with particles and cost) that puts 15
    /// particles across the throat. x runs along the picture's columns, y up its rows (row 0 is
    /// the top). A 3D volume (.npy as np.save writes im[x, y, z], bool or uint8; .raw, uint8,
    /// x fastest, with --dims; a multi-page TIFF, 8-bit, page z): porosity, percolation in x, y and z, closed pores, the critical
    /// throat along each axis, and the particles and memory of a steady solve.
    Check {
        /// The picture (PNG or TIFF, 1, 8 or 16-bit grey) or volume (.npy, .raw, a TIFF stack).
        image: PathBuf,
        /// Side of one pixel (voxel), m.
        #[arg(long, visible_alias = "voxel-size")]
        pixel_size: f64,
        /// A raw volume's dimensions, voxels along x, y, z (x fastest): NX,NY,NZ.
        #[arg(long, value_delimiter = ',')]
        dims: Option<Vec<usize>>,
        /// Which pixels are solid: black, white, or grey values (labels) separated by commas.
        #[arg(long, default_value = "black")]
        solid: String,
        /// Grey value that splits black from white (default: half the format's range).
        #[arg(long)]
        threshold: Option<f64>,
        /// Reflect a cut sample in x and y (a volume in x, y and z) to make it periodic.
        #[arg(long)]
        mirror: bool,
        /// A volume's sub-volume as the cell: X0,X1,Y0,Y1,Z0,Z1 (voxels, each upper bound
        /// excluded), cut before --mirror.
        #[arg(long, value_delimiter = ',')]
        crop: Option<Vec<usize>>,
        /// Print one JSON object (SI units).
        #[arg(long)]
        json: bool,
    },
    /// Make a sample medium as a PNG (solid black, pore white).
    Make {
        #[command(subcommand)]
        kind: MakeKind,
    },
}

#[derive(Subcommand, Debug)]
pub enum MakeKind {
    /// Overlapping disks of one radius at random centres until the porosity is reached.
    RandomDisks {
        /// Pore share to reach, in (0, 1).
        #[arg(long)]
        porosity: f64,
        /// Seed of the generator (the same seed gives the same picture).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Picture side, pixels.
        #[arg(long, default_value_t = 256)]
        size: usize,
        /// Disk radius, pixels (default: size / 12).
        #[arg(long)]
        radius: Option<f64>,
        /// The PNG to write.
        #[arg(long, default_value = "random-disks.png")]
        out: PathBuf,
    },
    /// The square array of circles (one per cell) rasterised.
    SquareArray {
        /// Porosity of the continuous geometry, above 0.2146.
        #[arg(long)]
        porosity: f64,
        /// Picture side, pixels.
        #[arg(long, default_value_t = 256)]
        size: usize,
        /// The PNG to write.
        #[arg(long, default_value = "square-array.png")]
        out: PathBuf,
    },
    /// One ellipse per square cell (section 3.4.2.3) rasterised.
    EllipseArray {
        /// Porosity of the continuous geometry.
        #[arg(long)]
        porosity: f64,
        /// Semi-axis ratio a / b, >= 1.
        #[arg(long, default_value_t = 2.0)]
        aspect: f64,
        /// Angle of the major axis from +x, degrees.
        #[arg(long, default_value_t = 45.0)]
        angle_deg: f64,
        /// Picture side, pixels.
        #[arg(long, default_value_t = 256)]
        size: usize,
        /// The PNG to write.
        #[arg(long, default_value = "ellipse-array.png")]
        out: PathBuf,
    },
    /// A simple cubic array of spheres (one per cell) as a 3D volume: .npy (bool, True = pore,
    /// as PoreSpy writes it), .raw (uint8, solid 0, pore 255, x fastest) or .tif (a stack of
    /// 8-bit slices, page z).
    SphereArray {
        /// Solid fraction of the continuous array, in (0, 0.5236) (touching spheres).
        #[arg(long)]
        solid_fraction: f64,
        /// Volume side, voxels.
        #[arg(long, default_value_t = 64)]
        size: usize,
        /// The volume to write (.npy, .raw or .tif).
        #[arg(long, default_value = "sphere-array.npy")]
        out: PathBuf,
    },
    /// Random spheres in a periodic cube as a 3D volume (.npy, .raw or .tif, as sphere-array
    /// writes them): uniform centres, radii uniform between --radius and --radius-max, each
    /// sphere whole, until the porosity is reached. Non-overlapping by default (random
    /// sequential addition: it jams near a solid fraction of 0.38, and says so); --overlap
    /// lets them overlap (any porosity: a consolidated grain model).
    RandomSpheres {
        /// Pore share to reach, in (0, 1).
        #[arg(long)]
        porosity: f64,
        /// Sphere radius, voxels (the smallest, with --radius-max).
        #[arg(long)]
        radius: f64,
        /// The largest radius, voxels (default: --radius, equal spheres).
        #[arg(long)]
        radius_max: Option<f64>,
        /// Let the spheres overlap.
        #[arg(long)]
        overlap: bool,
        /// Seed of the generator (the same seed gives the same volume).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Volume side, voxels.
        #[arg(long, default_value_t = 128)]
        size: usize,
        /// Rasterise the same spheres at this many times the voxels a side (centres and radii
        /// scaled; the porosity is met at --size): one packing at finer voxels, for a
        /// convergence study in voxel size.
        #[arg(long, default_value_t = 1.0)]
        refine: f64,
        /// The volume to write (.npy, .raw or .tif).
        #[arg(long, default_value = "random-spheres.npy")]
        out: PathBuf,
    },
    /// A picture (PNG or TIFF) extruded along z into a 3D volume (.npy, .raw or .tif, as
    /// sphere-array writes them): straight channels along z of the picture's cross-section, x
    /// along its columns and y up its rows as a picture scene reads it. The same volume a scene
    /// names as geometry.image = "make:extrude?depth=N&image=PATH".
    Extrude {
        /// The picture.
        #[arg(long)]
        from: PathBuf,
        /// Voxels along z, 1 to 4096.
        #[arg(long)]
        depth: usize,
        /// Which values are solid: black (below the threshold), white, or grey values
        /// separated by commas.
        #[arg(long, default_value = "black")]
        solid: String,
        /// Grey value splitting black from white (default: half the picture's range).
        #[arg(long)]
        threshold: Option<f64>,
        /// The volume to write (.npy, .raw or .tif).
        #[arg(long, default_value = "extruded.npy")]
        out: PathBuf,
    },
    /// The staggered array (a circle at the corners and one in the middle) rasterised.
    StaggeredArray {
        /// Porosity of the continuous geometry, above 0.2146.
        #[arg(long)]
        porosity: f64,
        /// Picture side, pixels.
        #[arg(long, default_value_t = 256)]
        size: usize,
        /// The PNG to write.
        #[arg(long, default_value = "staggered-array.png")]
        out: PathBuf,
    },
}

pub fn parse_solid(s: &str) -> Result<SolidRule> {
    match s {
        "black" => Ok(SolidRule::Tone(Tone::Black)),
        "white" => Ok(SolidRule::Tone(Tone::White)),
        labels => labels
            .split(',')
            .map(|v| v.trim().parse::<u32>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map(SolidRule::Labels)
            .map_err(|_| BadInput(format!("--solid must be black, white or grey values separated by commas (e.g. 0,3); got {s:?}")).into()),
    }
}

pub fn image(action: ImageAction) -> Result<()> {
    match action {
        ImageAction::Check {
            image,
            pixel_size,
            solid,
            threshold,
            mirror,
            json,
            dims,
            crop,
        } if is_volume_file(&image) => {
            let crop = match crop.as_deref() {
                None => None,
                Some(&[x0, x1, y0, y1, z0, z1]) => Some([[x0, x1], [y0, y1], [z0, z1]]),
                Some(c) => {
                    return Err(BadInput(format!(
                        "--crop takes six numbers X0,X1,Y0,Y1,Z0,Z1 (voxels along x, y, z, each upper bound excluded); got {c:?}"
                    ))
                    .into())
                }
            };
            check_volume(
                &image,
                pixel_size,
                dims,
                parse_solid(&solid)?,
                threshold,
                poresph::scene::voxels::VolumeCut { crop, mirror },
                json,
            )
        }
        ImageAction::Check { crop: Some(_), .. } => Err(BadInput(
            "--crop is for volumes (.npy, .raw, TIFF stacks) only: cut a picture before checking it".into(),
        )
        .into()),
        ImageAction::Check { dims: Some(_), .. } => Err(BadInput(
            "--dims is for raw volumes (.raw) only: a picture or a .npy gives its own shape".into(),
        )
        .into()),
        ImageAction::Check {
            image,
            pixel_size,
            solid,
            threshold,
            mirror,
            json,
            dims: None,
            crop: None,
        } => check(
            &image,
            pixel_size,
            parse_solid(&solid)?,
            threshold,
            mirror,
            json,
        ),
        ImageAction::Make { kind } => {
            let (r, out) = match kind {
                MakeKind::RandomDisks {
                    porosity,
                    seed,
                    size,
                    radius,
                    out,
                } => {
                    check_make(porosity, size)?;
                    let radius = radius.unwrap_or(size as f64 / 12.0);
                    if !(radius.is_finite() && radius >= 1.0 && radius < size as f64 / 2.0) {
                        return Err(BadInput(format!(
                            "--radius must lie in [1, size/2) pixels; got {radius}"
                        ))
                        .into());
                    }
                    (raster::random_disks(size, porosity, radius, seed), out)
                }
                MakeKind::SquareArray {
                    porosity,
                    size,
                    out,
                } => {
                    check_make(porosity, size)?;
                    if porosity <= 1.0 - std::f64::consts::PI / 4.0 {
                        return Err(BadInput(format!("--porosity must exceed 0.2146 (touching circles) for a square array; got {porosity}")).into());
                    }
                    (raster::circle_array(size, porosity, false), out)
                }
                MakeKind::EllipseArray {
                    porosity,
                    aspect,
                    angle_deg,
                    size,
                    out,
                } => {
                    check_make(porosity, size)?;
                    if !aspect.is_finite()
                        || !(1.0..=20.0).contains(&aspect)
                        || !angle_deg.is_finite()
                    {
                        return Err(BadInput(format!("--aspect must lie in [1, 20] and --angle-deg be finite; got {aspect}, {angle_deg}")).into());
                    }
                    let r = raster::ellipse_array(size, porosity, aspect, angle_deg.to_radians());
                    if r.components(false).wraps.iter().all(|w| !w[0] && !w[1]) {
                        return Err(BadInput(format!("--porosity {porosity} is too low for an ellipse of aspect {aspect}: it touches its images and closes the pore")).into());
                    }
                    (r, out)
                }
                MakeKind::StaggeredArray {
                    porosity,
                    size,
                    out,
                } => {
                    check_make(porosity, size)?;
                    if porosity <= 1.0 - std::f64::consts::PI / 4.0 {
                        return Err(BadInput(format!("--porosity must exceed 0.2146 (touching circles) for a staggered array; got {porosity}")).into());
                    }
                    (raster::circle_array(size, porosity, true), out)
                }
                MakeKind::SphereArray {
                    solid_fraction,
                    size,
                    out,
                } => {
                    if let Some(why) =
                        poresph::scene::voxels::sphere_array_refusal(solid_fraction, size)
                    {
                        return Err(BadInput(format!(
                            "--solid-fraction {solid_fraction} --size {size}: {why}"
                        ))
                        .into());
                    }
                    let v =
                        poresph::geometry::volume::sphere_array_volume(size, solid_fraction, 1.0);
                    return write_volume(&v, &out, Some(1.0 - solid_fraction));
                }
                MakeKind::RandomSpheres {
                    porosity,
                    radius,
                    radius_max,
                    overlap,
                    seed,
                    size,
                    refine,
                    out,
                } => {
                    let spec = poresph::geometry::volume::RandomSpheres {
                        porosity,
                        radius: [radius, radius_max.unwrap_or(radius)],
                        overlap,
                        seed,
                        size,
                        refine,
                    };
                    if let Some(why) = spec.refusal() {
                        return Err(BadInput(format!("--{why}")).into());
                    }
                    let v = spec.make().map_err(BadInput)?;
                    return write_volume(&v, &out, Some(porosity));
                }
                MakeKind::Extrude {
                    from,
                    depth,
                    solid,
                    threshold,
                    out,
                } => {
                    if !(1..=4096).contains(&depth) {
                        return Err(BadInput(format!(
                            "--depth must lie in 1..=4096 voxels; got {depth}"
                        ))
                        .into());
                    }
                    let values = poresph::scene::voxels::extruded_values(
                        &from.display().to_string(),
                        depth,
                    )?;
                    let v = poresph::scene::voxels::to_volume(
                        &values,
                        &parse_solid(&solid)?,
                        threshold,
                        1.0,
                    )?;
                    return write_volume(&v, &out, None);
                }
            };
            std::fs::write(&out, media::encode_png(&r))?;
            eprintln!(
                "{}: {} x {} pixels, porosity {:.4} (solid black, pore white)",
                out.display(),
                r.nx,
                r.ny,
                r.porosity()
            );
            Ok(())
        }
    }
}

/// Writes a made volume by the extension of `out` and says how to read it back.
fn write_volume(
    v: &poresph::geometry::Volume,
    out: &std::path::Path,
    asked: Option<f64>,
) -> Result<()> {
    let name = out.display().to_string();
    std::fs::write(out, poresph::scene::voxels::volume_bytes(v, &name)?)?;
    let [nx, ny, nz] = v.dims;
    println!(
        "wrote {name}: {nx} x {ny} x {nz} voxels, porosity {:.4}{}; read it with --voxel-size S{}",
        v.porosity(),
        asked.map_or(String::new(), |a| format!(" (asked {a:.4})")),
        if name.ends_with(".raw") {
            format!(" --dims {nx},{ny},{nz}")
        } else {
            String::new()
        }
    );
    Ok(())
}

fn check_make(porosity: f64, size: usize) -> Result<()> {
    if !(porosity.is_finite() && porosity > 0.0 && porosity < 1.0) {
        return Err(BadInput(format!("--porosity must lie in (0, 1); got {porosity}")).into());
    }
    if !(16..=8192).contains(&size) {
        return Err(BadInput(format!("--size must lie in [16, 8192] pixels; got {size}")).into());
    }
    Ok(())
}

/// Particles across the critical throat a 3D run is sized for in `image check`: the built-in
/// simple cubic array's 24 across the cell (K within 0.1% of Zick & Homsy, docs/numerics.md)
/// put 15 across its critical throat (the window between four spheres), as in the plane.
const THROAT_ACROSS_3D: f64 = THROAT_ACROSS;

/// A pixel's (voxel's) side as given on the command line: finite and > 0 m.
fn cell_size(flag: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(BadInput(format!("{flag} must be a finite number > 0 m; got {v}")).into())
    }
}

/// Whether `image check` reads `path` as a volume: a .npy, .raw or generated volume by its
/// name, or a TIFF of more than one page (a stack of slices).
fn is_volume_file(path: &std::path::Path) -> bool {
    let name = path.display().to_string();
    use poresph::scene::{media, voxels};
    voxels::is_volume(&name)
        || (voxels::is_tiff(&name)
            && media::picture_bytes(&name)
                .ok()
                .and_then(|b| media::tiff_pages(&b))
                .is_some_and(|p| p > 1))
}

/// Wall seconds of one load of a 3D steady solve of `particles` (fluid and boundary) on this
/// machine's 2 cores, within about a factor 2: 8 s at 14,000 (the volume sample at 15 across
/// its throat, the extruded square array at 15 across), growing as N^1.3 (54 s a load at
/// 58,000; a 262,000-particle random packing took 524 s on a loaded machine; BENCHMARKS.md).
fn steady_seconds_3d(particles: f64) -> f64 {
    8.0 * (particles / 14_000.0).powf(1.3)
}

/// A duration as a person reads it: seconds, minutes or hours.
fn duration_words(s: f64) -> String {
    if s < 120.0 {
        format!("about {s:.0} s")
    } else if s < 7200.0 {
        format!("about {:.0} min", s / 60.0)
    } else {
        format!("about {:.1} h", s / 3600.0)
    }
}

/// `image check` of a 3D volume.
fn check_volume(
    path: &std::path::Path,
    voxel: f64,
    dims: Option<Vec<usize>>,
    solid: SolidRule,
    threshold: Option<f64>,
    cut: poresph::scene::voxels::VolumeCut,
    json: bool,
) -> Result<()> {
    cell_size("--voxel-size", voxel)?;
    let name = path.display().to_string();
    let bytes = poresph::scene::voxels::volume_file_bytes(&name)?;
    let dims = match dims.as_deref() {
        None => None,
        Some(&[x, y, z]) => Some([x, y, z]),
        Some(d) => {
            return Err(BadInput(format!(
                "--dims takes three numbers NX,NY,NZ (voxels along x, y, z); got {d:?}"
            ))
            .into())
        }
    };
    let (volume, r) =
        poresph::scene::voxels::check_volume(&name, &bytes, dims, &solid, threshold, voxel, cut)?;
    let throat = r
        .throat
        .iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min);
    // a steady solve at 15 particles across the narrowest throat, and at one per voxel: fluid
    // on the pore's cubic lattice, boundary particles two supports (cubic spline at h = 1.95 dx)
    // deep, the footprint's calibrated bytes per particle and pair
    let phi = volume.signed_distance().phi;
    let cell_volume: f64 = volume.lengths().iter().product();
    let voxel3 = voxel.powi(3);
    let estimate = |dx: f64| {
        let support = 3.9 * dx;
        let fluid = cell_volume * r.effective_porosity / dx.powi(3);
        let near = phi
            .iter()
            .filter(|&&p| p < 0.0 && p > -2.0 * support)
            .count() as f64;
        let boundary = near * voxel3 / dx.powi(3);
        let reach = 1.1 * support;
        let ball = 4.0 / 3.0 * std::f64::consts::PI * reach.powi(3) / dx.powi(3);
        let pairs = 0.5 * (fluid + boundary) * ball;
        use poresph::scene::Footprint as F;
        let solve = poresph::scene::VelocitySolve::Auto;
        let bytes = (fluid + boundary) * F::PARTICLE_BYTES
            + pairs * (F::PAIR_BYTES + F::steady_pair_bytes(solve, 3, fluid));
        let seconds = steady_seconds_3d(fluid + boundary);
        serde_json::json!({"dx": dx, "dx_voxels": dx / voxel, "fluid": fluid.round(), "boundary": boundary.round(), "memory_gib": bytes / f64::powi(1024.0, 3), "seconds_per_load": seconds})
    };
    let at_throat = estimate(throat / THROAT_ACROSS_3D);
    let at_voxel = estimate(voxel);
    // the finest whole number across the throat (from the default down to the scene's floor
    // of 3) whose steady solve fits the memory this machine has now
    let available = poresph::run::session::available_memory();
    let fits_here = available.map(|bytes| {
        let gib = bytes / f64::powi(1024.0, 3);
        let finest = (3..=THROAT_ACROSS_3D as u32).rev().find_map(|n| {
            let e = estimate(throat / n as f64);
            (e["memory_gib"].as_f64().unwrap_or(f64::INFINITY) <= gib).then_some((n, e))
        });
        serde_json::json!({
            "available_gib": gib,
            "across_throat": finest.as_ref().map(|f| f.0),
            "at": finest.map(|f| f.1),
        })
    });
    let v = serde_json::json!({
        "image": name,
        "axes": "x, y, z as the array's indices im[x, y, z] (x fastest in a raw file)",
        "solid": solid,
        "medium": r,
        "throat_voxels": r.throat.map(|t| t.map(|t| t / voxel)),
        "resolution": {"across_throat": THROAT_ACROSS_3D, "at_throat": at_throat, "one_per_voxel": at_voxel, "fits_here": fits_here},
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let yes = |b: bool| if b { "yes" } else { "NO" };
    let [nx, ny, nz] = r.dims;
    let l = volume.lengths();
    println!(
        "volume       {name}: {nx} x {ny} x {nz} voxels (x, y, z as im[x, y, z]){}",
        r.cut_words()
    );
    println!(
        "cell         {:.4e} x {:.4e} x {:.4e} m at {voxel:.4e} m per voxel",
        l[0], l[1], l[2]
    );
    println!(
        "porosity     {:.4} nominal, {:.4} connected across the cell",
        r.nominal_porosity, r.effective_porosity
    );
    println!(
        "percolates   x: {}, y: {}, z: {}",
        yes(r.spans[0]),
        yes(r.spans[1]),
        yes(r.spans[2])
    );
    println!(
        "closed       {} closed pores, {:.4e} m^3 (they count in the nominal porosity only)",
        r.closed_pores, r.closed_pore_volume
    );
    for (axis, t) in ["x", "y", "z"].iter().zip(r.throat) {
        match t {
            Some(t) => println!("throat {axis}     {t:.4e} m = {:.1} voxels (critical: the widest opening a path across must pass)", t / voxel),
            None => println!("throat {axis}     none: the pore does not span the cell along {axis}"),
        }
    }
    for (what, e) in [
        (format!("{THROAT_ACROSS_3D} across the throat"), &at_throat),
        ("one per voxel".to_string(), &at_voxel),
    ] {
        println!(
            "particles    {what}: dx = {:.4e} m ({:.2} voxels), about {:.0} fluid + {:.0} boundary, {:.1} GiB and {} per load for a steady solve",
            e["dx"].as_f64().unwrap_or(0.0),
            e["dx_voxels"].as_f64().unwrap_or(0.0),
            e["fluid"].as_f64().unwrap_or(0.0),
            e["boundary"].as_f64().unwrap_or(0.0),
            e["memory_gib"].as_f64().unwrap_or(0.0),
            duration_words(e["seconds_per_load"].as_f64().unwrap_or(0.0))
        );
    }
    if let Some(f) = &fits_here {
        let gib = f["available_gib"].as_f64().unwrap_or(0.0);
        match f["across_throat"].as_u64() {
            Some(n) => println!(
                "fits here    at most {n} across the throat in the {gib:.1} GiB available now: dx = {:.4e} m, about {:.0} fluid + {:.0} boundary, {:.1} GiB (--set resolution.across={n})",
                f["at"]["dx"].as_f64().unwrap_or(0.0),
                f["at"]["fluid"].as_f64().unwrap_or(0.0),
                f["at"]["boundary"].as_f64().unwrap_or(0.0),
                f["at"]["memory_gib"].as_f64().unwrap_or(0.0)
            ),
            None => println!(
                "fits here    not even 3 across the throat fit the {gib:.1} GiB available now: cut a sub-volume (geometry.crop) or run it on a larger machine"
            ),
        }
    }
    Ok(())
}

fn check(
    path: &std::path::Path,
    pixel_size: f64,
    solid: SolidRule,
    threshold: Option<f64>,
    mirror: bool,
    json: bool,
) -> Result<()> {
    cell_size("--pixel-size", pixel_size)?;
    let name = path.display().to_string();
    let spec = MediumSpec {
        name: name.clone(),
        pixel_size,
        solid: solid.clone(),
        threshold,
        periodic: if mirror {
            Periodic::Mirror
        } else {
            Periodic::AsIs
        },
        fill_isolated: true,
        min_island: 0.0,
    };
    let m = media::load_medium(&spec)?;
    let r = &m.report;
    let throat = r
        .throat
        .iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min);
    // what a flow run at 15 particles across the narrower critical throat takes
    let dx = throat / THROAT_ACROSS;
    let layer = 3f64.sqrt() / 2.0 * dx;
    let cell_area = m.raster.nx as f64 * m.raster.ny as f64 * pixel_size * pixel_size;
    let fluid = (cell_area * r.effective_porosity / (dx * layer)).round();
    // boundary particles: two kernel supports (12 dx) into the solid behind the surface
    let solid_near = m
        .field
        .phi
        .iter()
        .filter(|&&p| p < 0.0 && p > -12.0 * dx)
        .count() as f64
        * pixel_size
        * pixel_size;
    let boundary = (solid_near / (dx * layer)).round();
    // steps to steady state: the widest pore's slowest viscous mode (width w, e-folding
    // w^2 / (pi^2 nu)) decays by 1e-4, at the viscous step 0.125 h^2 / nu with h = 2 dx
    let w = 2.0 * m.field.phi.iter().copied().fold(0.0, f64::max);
    let steps = (1e4f64.ln() * w * w / (std::f64::consts::PI.powi(2) * 0.5 * dx * dx)).ceil();
    let minutes = steps * (fluid + boundary) / PARTICLE_STEPS_PER_SECOND / 60.0;
    let thinnest = m.ridges.first().map(|r| r.0);
    let thin = m.thin_solid(2.0 * dx);
    let v = serde_json::json!({
        "image": name,
        "thinnest_solid": thinnest,
        "thin_solid": thin.map(|t| serde_json::json!({"below": 2.0 * dx, "walls": t.walls, "thickness": t.thickness, "length": t.length, "column": t.column, "row_from_top": t.row_from_top})),
        "axes": "x along the columns, y up the rows (row 0 is the top)",
        "solid": solid,
        "medium": r,
        "throat_px": r.throat.map(|t| t.map(|t| t / pixel_size)),
        "resolution": {"length": "throat", "across": THROAT_ACROSS, "dx": dx,
                        "set": format!("--set resolution.length=throat --set resolution.across={}", THROAT_ACROSS)},
        "particles": {"fluid": fluid, "boundary": boundary},
        "estimate": {"steps": steps, "minutes_per_load": minutes, "particle_steps_per_second": PARTICLE_STEPS_PER_SECOND},
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    let yes = |b: bool| if b { "yes" } else { "NO" };
    println!("image        {name}: {} x {} pixels{} (x along the columns, y up the rows; row 0 is the top)", r.width_px, r.height_px, if r.mirrored { ", mirrored in x and y" } else { "" });
    println!(
        "cell         {:.4e} x {:.4e} m at {:.4e} m per pixel",
        r.width_px as f64 * pixel_size,
        r.height_px as f64 * pixel_size,
        pixel_size
    );
    println!(
        "porosity     {:.4} nominal, {:.4} connected across the cell",
        r.nominal_porosity, r.effective_porosity
    );
    println!(
        "percolates   x: {}, y: {}",
        yes(r.spans[0]),
        yes(r.spans[1])
    );
    println!("isolated     {} closed pores, {:.4e} m^2 (filled for flow: they count in the nominal porosity only)", r.isolated_pores, r.isolated_pore_area);
    for (axis, t) in ["x", "y"].iter().zip(r.throat) {
        match t {
            Some(t) => println!("throat {axis}     {:.4e} m = {:.1} pixels (critical: the widest opening a path across must pass)", t, t / pixel_size),
            None => println!("throat {axis}     none: the pore does not span the cell along {axis}"),
        }
    }
    println!("resolution   {THROAT_ACROSS} particles across the throat: dx = {dx:.4e} m ({:.2} pixels); --set resolution.length=throat --set resolution.across={THROAT_ACROSS}", dx / pixel_size);
    if let Some(t) = thinnest {
        println!(
            "thinnest     solid {t:.4e} m = {:.1} pixels across (on its medial axis)",
            t / pixel_size
        );
    }
    if let Some(t) = thin {
        println!(
            "WARNING      {}",
            poresph::run::thin_solid_note(&t, dx, pixel_size)
        );
    }
    println!("particles    about {fluid:.0} fluid + {boundary:.0} boundary");
    println!("cost         about {steps:.0} steps to steady state, {minutes:.1} min per load on 2 cores at {PARTICLE_STEPS_PER_SECOND:.0e} particle-steps/s (two loads for the tensor)");
    Ok(())
}
