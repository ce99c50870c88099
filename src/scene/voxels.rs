//! Voxel media: a segmented 3D volume of one periodic cell read into a
//! [`Volume`](crate::geometry::Volume) and checked (connected porosity and percolation along
//! each axis, closed pores, the critical throat along each axis).
//!
//! Formats: NumPy `.npy` as PoreSpy writes it (`np.save(path, im)`, `im[x, y, z]`, bool or
//! uint8, C or Fortran order) and raw binary `.raw` (uint8, x fastest, the dimensions given
//! separately). Which values are solid follows the pictures' rule ([`SolidRule`]): by default
//! values below half the range, so a PoreSpy volume (True = pore) reads as it means.

use super::media::{SolidRule, Tone};
use crate::error::SceneError;
use crate::geometry::{DistanceField, Volume};
use std::sync::{Arc, OnceLock};

/// A volume's values before the solid rule: x fastest.
#[derive(Debug, Clone)]
pub struct VolumeValues {
    pub dims: [usize; 3],
    pub values: Vec<u8>,
    /// The largest value the format holds (1 for bool, 255 for uint8).
    pub max: u8,
}

/// Is `name` a volume by its extension (.npy, .raw), or a generated one ([`generated_volume`])?
pub fn is_volume(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    lower.ends_with(".npy")
        || lower.ends_with(".raw")
        || name.starts_with(SPHERE_ARRAY)
        || name.starts_with(RANDOM_SPHERES)
        || name.starts_with(PLANES)
        || name.starts_with(EXTRUDE)
}

/// The prefix of a volume made on the spot rather than read: `make:sphere-array?solid_fraction=C&size=N`,
/// the simple cubic array `image make sphere-array` writes (for checks that need a series of
/// volumes, and for trying a scene without a file).
pub const SPHERE_ARRAY: &str = "make:sphere-array";

/// The prefix of a random packing made on the spot: `make:random-spheres?porosity=P&radius=R`
/// with optional `&radius_max=R2&seed=S&size=N&refine=K&overlap=true`, the packing `image make
/// random-spheres` writes with the same parameters (defaults as there).
pub const RANDOM_SPHERES: &str = "make:random-spheres";

/// The prefix of solid planes made on the spot: `make:planes?gap=G&period=P&side=S` (voxels), a
/// plane channel of G pore voxels in every P along y, S voxels along x and z
/// ([`crate::geometry::volume::planes_volume`]): Poiseuille flow and Taylor dispersion in a
/// volume.
pub const PLANES: &str = "make:planes";

/// The prefix of a picture extruded along z, made on the spot: `make:extrude?depth=N&image=PATH`
/// (the path, which holds no `&`, of a PNG or TIFF, relative to the working directory, or a
/// compiled-in sample): [`extruded_values`]. A 2D medium as a 3D volume of straight channels
/// along z, whose tensor holds the picture's in its plane.
pub const EXTRUDE: &str = "make:extrude";

/// The picture and depth (voxels, 1..=4096) a `make:extrude?...` name asks for, checked; None for
/// any other name.
pub fn extrude_name(name: &str) -> Option<Result<(String, usize), SceneError>> {
    let query = name.strip_prefix(EXTRUDE)?;
    let usage = "give make:extrude?depth=N&image=PATH (N in 1..=4096 voxels along z; a PNG or TIFF picture, its path without '&')";
    let parse = || -> Result<(String, usize), String> {
        let query = query.strip_prefix('?').ok_or("no parameters")?;
        let (mut image, mut depth) = (None, None);
        for pair in query.split('&') {
            match pair.split_once('=') {
                Some(("image", v)) if !v.is_empty() => image = Some(v.to_string()),
                Some(("depth", v)) => {
                    depth = Some(
                        v.parse::<usize>()
                            .map_err(|_| format!("{pair:?} is not a whole number"))?,
                    )
                }
                _ => return Err(format!("unknown parameter {pair:?}")),
            }
        }
        let (Some(image), Some(depth)) = (image, depth) else {
            return Err("image and depth are both needed".into());
        };
        if !(1..=4096).contains(&depth) {
            return Err(format!("depth {depth} out of range"));
        }
        Ok((image, depth))
    };
    Some(parse().map_err(|m| bad(name, format!("{m}: {usage}"))))
}

/// The most voxels an extruded picture may make (those of a 512^3 generated array).
pub const MAX_EXTRUDED_VOXELS: usize = 512 * 512 * 512;

/// A picture's grey values extruded over `depth` voxels along z: voxel (x, y, z) is the pixel
/// of column x and row `height - 1 - y` (y up the rows, as a picture scene reads it), so a
/// solid rule reads the volume as it reads the picture. A 16-bit picture's values are divided
/// by 257 (the split at half the range stays where it was; its labels do not).
pub fn extruded_values(picture: &str, depth: usize) -> Result<VolumeValues, SceneError> {
    let bytes = super::media::picture_bytes(picture)?;
    let pic = super::media::decode(picture, &bytes)?;
    let (nx, ny) = (pic.width, pic.height);
    // refused before the volume is allocated: its distance field alone takes 8 bytes a voxel
    if nx * ny * depth > MAX_EXTRUDED_VOXELS {
        return Err(SceneError::invalid(
            "geometry.image",
            format!(
                "{picture} ({nx} x {ny} pixels) extruded {depth} voxels deep makes {} voxels; at most {MAX_EXTRUDED_VOXELS} (512^3): give a depth of at most {}",
                nx * ny * depth,
                MAX_EXTRUDED_VOXELS / (nx * ny)
            ),
        ));
    }
    let scale = if pic.max > 255 { 257 } else { 1 };
    let mut slice = Vec::with_capacity(nx * ny);
    for y in 0..ny {
        let row = &pic.grey[(ny - 1 - y) * nx..(ny - y) * nx];
        slice.extend(row.iter().map(|&g| (g / scale) as u8));
    }
    Ok(VolumeValues {
        dims: [nx, ny, depth],
        values: slice.repeat(depth),
        max: 255,
    })
}

/// The gap, period and side (voxels) a `make:planes?...` name asks for, checked; None for any
/// other name.
pub fn planes_name(name: &str) -> Option<Result<[usize; 3], SceneError>> {
    let query = name.strip_prefix(PLANES)?;
    let usage = "give make:planes?gap=G&period=P&side=S (voxels: 1 <= G < P <= 512, 4 <= S <= 512)";
    let parse = || -> Result<[usize; 3], String> {
        let query = query.strip_prefix('?').ok_or("no parameters")?;
        let (mut gap, mut period, mut side) = (None, None, None);
        for pair in query.split('&') {
            let whole = |v: &str| {
                v.parse::<usize>()
                    .map_err(|_| format!("{pair:?} is not a whole number"))
            };
            match pair.split_once('=') {
                Some(("gap", v)) => gap = Some(whole(v)?),
                Some(("period", v)) => period = Some(whole(v)?),
                Some(("side", v)) => side = Some(whole(v)?),
                _ => return Err(format!("unknown parameter {pair:?}")),
            }
        }
        let (Some(g), Some(p), Some(s)) = (gap, period, side) else {
            return Err("gap, period and side are all needed".into());
        };
        if !(1 <= g && g < p && p <= 512 && (4..=512).contains(&s)) {
            return Err(format!("gap {g}, period {p}, side {s} out of range"));
        }
        Ok([g, p, s])
    };
    Some(parse().map_err(|m| bad(name, format!("{m}: {usage}"))))
}

/// Why a simple cubic array of solid fraction `c` at `n` voxels a side cannot be made, if it
/// cannot: the spheres touch at c = pi / 6, and the sides run from 8 to 512 voxels.
pub fn sphere_array_refusal(c: f64, n: usize) -> Option<String> {
    let close = std::f64::consts::PI / 6.0;
    if !(c > 0.0 && c < close) {
        return Some(format!("the solid fraction must lie in (0, {close:.4}) (touching spheres) for a simple cubic array; got {c}"));
    }
    if !(8..=512).contains(&n) {
        return Some(format!("the size must lie in 8..=512 voxels; got {n}"));
    }
    None
}

/// The cell side the generated sphere arrays of the verify cases and studies are given (that of
/// the built-in `sphere-sc`), m.
pub const SPHERE_ARRAY_CELL: f64 = 1.2e-3;

/// The scene overrides for a generated simple cubic array of solid fraction `c` at `n` voxels
/// a side of a [`SPHERE_ARRAY_CELL`]: `geometry.image` and `geometry.voxel_size`.
pub fn sphere_array_overrides(c: f64, n: usize) -> [String; 2] {
    [
        format!("geometry.image=\"{SPHERE_ARRAY}?solid_fraction={c}&size={n}\""),
        format!("geometry.voxel_size={:e}", SPHERE_ARRAY_CELL / n as f64),
    ]
}

/// The solid fraction and side (voxels) a `make:sphere-array?solid_fraction=C&size=N` name
/// asks for, checked; None for any other name.
pub fn sphere_array_name(name: &str) -> Option<Result<(f64, usize), SceneError>> {
    let query = name.strip_prefix(SPHERE_ARRAY)?;
    let usage =
        "give make:sphere-array?solid_fraction=C&size=N (C in (0, 0.5236), N in 8..=512 voxels)";
    let parse = || -> Result<(f64, usize), String> {
        let query = query.strip_prefix('?').ok_or("no parameters")?;
        let (mut c, mut n) = (None, None);
        for pair in query.split('&') {
            match pair.split_once('=') {
                Some(("solid_fraction", v)) => c = v.parse::<f64>().ok(),
                Some(("size", v)) => n = v.parse::<usize>().ok(),
                _ => return Err(format!("unknown parameter {pair:?}")),
            }
        }
        let (Some(c), Some(n)) = (c, n) else {
            return Err("solid_fraction and size are both needed, as numbers".into());
        };
        sphere_array_refusal(c, n).map_or(Ok((c, n)), Err)
    };
    Some(parse().map_err(|m| bad(name, format!("{m}: {usage}"))))
}

/// The packing a `make:random-spheres?...` name asks for ([`RANDOM_SPHERES`]), checked; None
/// for any other name.
pub fn random_spheres_name(
    name: &str,
) -> Option<Result<crate::geometry::volume::RandomSpheres, SceneError>> {
    let query = name.strip_prefix(RANDOM_SPHERES)?;
    let usage = "give make:random-spheres?porosity=P&radius=R, optionally with &radius_max=R2&seed=S&size=N&refine=K&overlap=true";
    let parse = || -> Result<crate::geometry::volume::RandomSpheres, String> {
        let query = query.strip_prefix('?').ok_or("no parameters")?;
        let (mut porosity, mut radius, mut top) = (None, None, None);
        let mut spec = crate::geometry::volume::RandomSpheres {
            porosity: f64::NAN,
            radius: [f64::NAN; 2],
            overlap: false,
            seed: 1,
            size: 128,
            refine: 1.0,
        };
        for pair in query.split('&') {
            let number = |v: &str| {
                v.parse::<f64>()
                    .map_err(|_| format!("{pair:?} is not a number"))
            };
            let whole = |v: &str| {
                v.parse::<u64>()
                    .map_err(|_| format!("{pair:?} is not a whole number"))
            };
            match pair.split_once('=') {
                Some(("porosity", v)) => porosity = Some(number(v)?),
                Some(("radius", v)) => radius = Some(number(v)?),
                Some(("radius_max", v)) => top = Some(number(v)?),
                Some(("seed", v)) => spec.seed = whole(v)?,
                Some(("size", v)) => spec.size = whole(v)? as usize,
                Some(("refine", v)) => spec.refine = number(v)?,
                Some(("overlap", v)) => {
                    spec.overlap = v
                        .parse::<bool>()
                        .map_err(|_| format!("{pair:?}: overlap is true or false"))?
                }
                _ => return Err(format!("unknown parameter {pair:?}")),
            }
        }
        let (Some(p), Some(r)) = (porosity, radius) else {
            return Err("porosity and radius are both needed".into());
        };
        spec.porosity = p;
        spec.radius = [r, top.unwrap_or(r)];
        spec.refusal().map_or(Ok(spec), Err)
    };
    Some(parse().map_err(|m| bad(name, format!("{m}: {usage}"))))
}

/// A volume's bytes: registered under its name (by a recording: an extruded picture's file
/// need not exist at replay), else made when the name asks for a generated one
/// ([`generated_volume`]), else read from disk.
pub fn volume_file_bytes(name: &str) -> Result<Arc<Vec<u8>>, SceneError> {
    if super::media::is_registered(name) {
        return super::media::picture_bytes(name);
    }
    match generated_volume(name) {
        Some(made) => Ok(Arc::new(made?)),
        None => super::media::picture_bytes(name),
    }
}

/// The `.npy` bytes of a generated volume ([`sphere_array_name`], [`random_spheres_name`],
/// [`planes_name`], [`extrude_name`]); None for any other name.
pub fn generated_volume(name: &str) -> Option<Result<Vec<u8>, SceneError>> {
    if let Some(asked) = extrude_name(name) {
        return Some(asked.and_then(|(picture, depth)| {
            let v = extruded_values(&picture, depth)?;
            npy_bytes(v.dims, name, |i| v.values[i])
        }));
    }
    if let Some(asked) = random_spheres_name(name) {
        return Some(asked.and_then(|spec| {
            let v = spec.make().map_err(|m| bad(name, m))?;
            volume_bytes(&v, "generated.npy")
        }));
    }
    if let Some(asked) = planes_name(name) {
        return Some(asked.and_then(|[gap, period, side]| {
            volume_bytes(
                &crate::geometry::volume::planes_volume(side, period, gap, 1.0),
                "generated.npy",
            )
        }));
    }
    let asked = sphere_array_name(name)?;
    Some(asked.and_then(|(c, n)| {
        volume_bytes(
            &crate::geometry::volume::sphere_array_volume(n, c, 1.0),
            "generated.npy",
        )
    }))
}

fn bad(name: &str, m: impl std::fmt::Display) -> SceneError {
    SceneError::invalid("geometry.image", format!("{name}: {m}"))
}

/// Decodes a volume's bytes: `.npy` by its header, `.raw` by `dims` (required, checked against
/// the file's size).
pub fn decode_volume(
    name: &str,
    bytes: &[u8],
    dims: Option<[usize; 3]>,
) -> Result<VolumeValues, SceneError> {
    if name.to_ascii_lowercase().ends_with(".raw") {
        let dims = dims.ok_or_else(|| {
            SceneError::invalid(
                "geometry.dims",
                format!("missing: the raw volume {name} needs its dimensions, [nx, ny, nz] voxels with x fastest ({} bytes in the file)", bytes.len()),
            )
        })?;
        let want = dims.iter().try_fold(1usize, |a, &n| a.checked_mul(n));
        if dims.contains(&0) || want != Some(bytes.len()) {
            return Err(SceneError::invalid(
                "geometry.dims",
                format!(
                    "{dims:?} makes {} uint8 voxels, but {name} holds {} bytes: give the dimensions the volume was written with (each >= 1, x fastest)",
                    want.map_or("too many".to_string(), |w| w.to_string()),
                    bytes.len()
                ),
            ));
        }
        return Ok(VolumeValues {
            dims,
            values: bytes.to_vec(),
            max: 255,
        });
    }
    if let Some(d) = dims {
        return Err(SceneError::invalid(
            "geometry.dims",
            format!("only for raw volumes: {name} gives its own shape (got {d:?})"),
        ));
    }
    if is_tiff(name) {
        return decode_tiff_stack(name, bytes);
    }
    let npy =
        npyz::NpyFile::new(bytes).map_err(|e| bad(name, format!("not a NumPy .npy file ({e})")))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&n| n as usize).collect();
    let [nx, ny, nz] = shape[..] else {
        return Err(bad(
            name,
            format!(
                "an array of shape {shape:?}: a volume is a 3D array im[x, y, z] (a 2D medium is a picture: PNG or TIFF)"
            ),
        ));
    };
    if nx * ny * nz == 0 {
        return Err(bad(name, format!("an empty array of shape {shape:?}")));
    }
    let fortran = npy.order() == npyz::Order::Fortran;
    let descr = npy.dtype().descr();
    let (flat, max): (Vec<u8>, u8) = match descr.trim_matches('\'') {
        "|b1" => (
            npy.into_vec::<bool>()
                .map_err(|e| bad(name, e))?
                .into_iter()
                .map(u8::from)
                .collect(),
            1,
        ),
        "|u1" => (npy.into_vec::<u8>().map_err(|e| bad(name, e))?, 255),
        other => {
            return Err(bad(
                name,
                format!(
                    "element type {other} is not read: give bool or uint8 (im.astype(np.uint8))"
                ),
            ))
        }
    };
    let values = if fortran {
        flat
    } else {
        // C order: z fastest; stored here x fastest
        let mut v = vec![0u8; flat.len()];
        for x in 0..nx {
            for y in 0..ny {
                for z in 0..nz {
                    v[(z * ny + y) * nx + x] = flat[(x * ny + y) * nz + z];
                }
            }
        }
        v
    };
    Ok(VolumeValues {
        dims: [nx, ny, nz],
        values,
        max,
    })
}

/// Is `name` a TIFF file by its extension (a picture, or with lattice = "volume" a stack)?
pub fn is_tiff(name: &str) -> bool {
    let lower = name.to_ascii_lowercase();
    lower.ends_with(".tif") || lower.ends_with(".tiff")
}

/// A multi-page TIFF as a volume: page k is the slice z = k, its column i and row j (row 0
/// first, as stored: a volume is not a picture, y is not turned up) the voxel (i, j, k); the
/// order ImageJ and `tifffile.imwrite(path, im)` write an array im[z, y, x]. 8-bit grey pages
/// of one size (a segmented volume: labels or 0 / 255).
fn decode_tiff_stack(name: &str, bytes: &[u8]) -> Result<VolumeValues, SceneError> {
    use tiff::decoder::{Decoder, DecodingResult};
    let mut d = Decoder::new(std::io::Cursor::new(bytes))
        .map_err(|e| bad(name, format!("not a TIFF file ({e})")))?;
    let mut values = Vec::new();
    let mut size: Option<(u32, u32)> = None;
    let mut pages = 0usize;
    loop {
        let page = d.dimensions().map_err(|e| bad(name, e))?;
        if let Some(first) = size.filter(|s| *s != page) {
            return Err(bad(
                name,
                format!(
                    "page {pages} is {} x {} pixels, page 0 {} x {}: a stack's pages are slices of one size",
                    page.0, page.1, first.0, first.1
                ),
            ));
        }
        size = Some(page);
        match d.read_image().map_err(|e| bad(name, e))? {
            DecodingResult::U8(v) if v.len() == page.0 as usize * page.1 as usize => {
                values.extend_from_slice(&v)
            }
            _ => {
                return Err(bad(
                    name,
                    format!("page {pages} is not 8-bit grey: a TIFF volume is read as 8-bit grey slices (a segmented volume; convert with im.astype(np.uint8))"),
                ))
            }
        }
        pages += 1;
        if !d.more_images() {
            break;
        }
        d.next_image().map_err(|e| bad(name, e))?;
    }
    let (nx, ny) = size.map_or((0, 0), |(w, h)| (w as usize, h as usize));
    Ok(VolumeValues {
        dims: [nx, ny, pages],
        values,
        max: 255,
    })
}

/// The solid voxels of a volume under a rule; `threshold` splits black from white (default:
/// half the format's range).
pub fn to_volume(
    v: &VolumeValues,
    rule: &SolidRule,
    threshold: Option<f64>,
    voxel: f64,
) -> Result<Volume, SceneError> {
    let t = threshold.unwrap_or(0.5 * v.max as f64 + 0.5);
    if !(t.is_finite() && t > 0.0 && t <= v.max as f64) {
        return Err(SceneError::invalid(
            "geometry.threshold",
            format!(
                "must lie in (0, {}] (the volume's value range); got {t}",
                v.max
            ),
        ));
    }
    let solid = v
        .values
        .iter()
        .map(|&g| match rule {
            SolidRule::Tone(Tone::Black) => (g as f64) < t,
            SolidRule::Tone(Tone::White) => (g as f64) >= t,
            SolidRule::Labels(l) => l.contains(&(g as u32)),
        })
        .collect();
    Ok(Volume {
        dims: v.dims,
        solid,
        voxel,
    })
}

/// What `image check` and a scene learn of a volume.
#[derive(Debug, Clone, serde::Serialize)]
pub struct VolumeReport {
    pub dims: [usize; 3],
    pub voxel_size: f64,
    pub nominal_porosity: f64,
    /// The porosity of the pore parts that span the cell along some axis.
    pub effective_porosity: f64,
    /// Whether the pore spans the cell along x, y, z.
    pub spans: [bool; 3],
    pub closed_pores: usize,
    pub closed_pore_volume: f64,
    /// The critical throat along x, y, z, m (None where the pore does not span).
    pub throat: [Option<f64>; 3],
    /// The sub-volume of the file the cell was cut from, voxels [[x0, x1], [y0, y1], [z0, z1]].
    pub crop: Option<[[usize; 2]; 3]>,
    /// The cell is the (cut) volume mirrored in x, y and z.
    pub mirrored: bool,
}

impl VolumeReport {
    /// How the cell was cut from its file, as words after its dimensions ("" for the whole,
    /// unmirrored volume).
    pub fn cut_words(&self) -> String {
        let mut w = String::new();
        if let Some([[x0, x1], [y0, y1], [z0, z1]]) = self.crop {
            w += &format!(", cut to x {x0}..{x1}, y {y0}..{y1}, z {z0}..{z1}");
        }
        if self.mirrored {
            w += ", mirrored in x, y and z";
        }
        w
    }
}

/// Which part of a volume's file makes the cell: a sub-volume (`geometry.crop`), and whether
/// it is mirrored to make it periodic (`geometry.periodic = "mirror"`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VolumeCut {
    pub crop: Option<[[usize; 2]; 3]>,
    pub mirror: bool,
}

impl VolumeCut {
    /// The volume the cell is: `v` cut to the crop, then mirrored; a crop outside the file's
    /// voxels or empty along an axis refused by name.
    pub fn apply(&self, v: Volume) -> Result<Volume, SceneError> {
        let v = match self.crop {
            None => v,
            Some(range) => {
                for (a, [lo, hi]) in range.iter().enumerate() {
                    if !(lo < hi && *hi <= v.dims[a]) {
                        return Err(SceneError::invalid(
                            "geometry.crop",
                            format!(
                                "[[x0, x1], [y0, y1], [z0, z1]] takes voxels x0..x1 (x1 excluded) with 0 <= x0 < x1 <= {} along x, {} along y, {} along z (the volume's dimensions); along {} got [{lo}, {hi}]",
                                v.dims[0], v.dims[1], v.dims[2], ["x", "y", "z"][a]
                            ),
                        ));
                    }
                }
                v.cropped(range)
            }
        };
        Ok(if self.mirror { v.mirrored() } else { v })
    }
}

/// Reads and checks a volume: refused with a named error when it holds no pore, no solid, or a
/// pore that spans the cell along no axis.
pub fn check_volume(
    name: &str,
    bytes: &[u8],
    dims: Option<[usize; 3]>,
    rule: &SolidRule,
    threshold: Option<f64>,
    voxel: f64,
    cut: VolumeCut,
) -> Result<(Volume, VolumeReport), SceneError> {
    let values = decode_volume(name, bytes, dims)?;
    let volume = cut.apply(to_volume(&values, rule, threshold, voxel)?)?;
    let nominal = volume.porosity();
    if nominal == 0.0 || nominal == 1.0 {
        return Err(bad(
            name,
            format!(
                "{} voxel is solid under geometry.solid = {rule:?}: {}",
                if nominal == 0.0 { "every" } else { "no" },
                if nominal == 0.0 {
                    "no pore space"
                } else {
                    "an empty cell has no medium (check geometry.solid and geometry.threshold)"
                }
            ),
        ));
    }
    let parts = volume.pore_components();
    let closed: Vec<bool> = parts.wraps.iter().map(|w| !w.iter().any(|s| *s)).collect();
    let closed_voxels: usize = parts
        .size
        .iter()
        .zip(&closed)
        .filter(|(_, c)| **c)
        .map(|(s, _)| s)
        .sum();
    let spans: [bool; 3] = std::array::from_fn(|a| parts.wraps.iter().any(|w| w[a]));
    if !spans.iter().any(|s| *s) {
        return Err(bad(
            name,
            format!(
                "no pore space connects across the cell in x, y or z ({} closed pores): nothing can flow or diffuse through it",
                parts.size.len()
            ),
        ));
    }
    let phi = volume.voxel_distance();
    let throat = volume.critical_throats(&phi);
    let n = volume.solid.len() as f64;
    let report = VolumeReport {
        dims: volume.dims,
        voxel_size: voxel,
        nominal_porosity: nominal,
        effective_porosity: nominal - closed_voxels as f64 / n,
        spans,
        closed_pores: closed.iter().filter(|c| **c).count(),
        closed_pore_volume: closed_voxels as f64 * voxel.powi(3),
        throat,
        crop: cut.crop,
        mirrored: cut.mirror,
    };
    Ok((volume, report))
}

/// How to read a volume for a scene.
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeSpec {
    pub name: String,
    pub voxel_size: f64,
    pub dims: Option<[usize; 3]>,
    pub solid: SolidRule,
    pub threshold: Option<f64>,
    pub cut: VolumeCut,
}

/// A checked voxel medium ready for placement: closed pores filled with solid (no fluid
/// reaches them), the signed distance the particles are placed by and the walls read.
#[derive(Debug, Clone)]
pub struct VoxelMedium {
    pub name: String,
    pub volume: Volume,
    pub field: Arc<DistanceField<3>>,
    pub report: VolumeReport,
    /// The file's bytes (recordings carry them).
    pub bytes: Arc<Vec<u8>>,
}

/// Reads, checks and fills a volume's closed pores (the file from disk, or registered under
/// its name by a recording).
pub fn load_voxel_medium(spec: &VolumeSpec) -> Result<VoxelMedium, SceneError> {
    let bytes = volume_file_bytes(&spec.name)?;
    let (mut volume, report) = check_volume(
        &spec.name,
        &bytes,
        spec.dims,
        &spec.solid,
        spec.threshold,
        spec.voxel_size,
        spec.cut,
    )?;
    volume.fill_closed_pores();
    let field = Arc::new(volume.signed_distance());
    Ok(VoxelMedium {
        name: spec.name.clone(),
        volume,
        field,
        report,
        bytes,
    })
}

/// [`load_voxel_medium`] once per spec in a process (a scene resolves several times: its
/// loads, a sweep's tasks, replays).
pub fn load_voxel_medium_cached(spec: &VolumeSpec) -> Result<Arc<VoxelMedium>, SceneError> {
    static CACHE: OnceLock<super::media::SpecCache<VolumeSpec, VoxelMedium>> = OnceLock::new();
    // a verify run's cases hold up to seven volumes
    super::media::cached(&CACHE, spec, 8, load_voxel_medium)
}

/// A volume's file bytes by the name's extension: `.npy` as PoreSpy's `np.save` writes it (bool,
/// True = pore, C order, `im[x, y, z]`), `.raw` as uint8 (solid 0, pore 255, x fastest),
/// `.tif` as a stack of 8-bit slices (page z, solid 0, pore 255; [`decode_tiff_stack`]).
pub fn volume_bytes(v: &Volume, name: &str) -> Result<Vec<u8>, SceneError> {
    let [nx, ny, _] = v.dims;
    let grey: Vec<u8> = v.solid.iter().map(|&s| if s { 0 } else { 255 }).collect();
    if name.to_ascii_lowercase().ends_with(".raw") {
        return Ok(grey);
    }
    if is_tiff(name) {
        use tiff::encoder::{colortype::Gray8, TiffEncoder};
        let mut out = std::io::Cursor::new(Vec::new());
        let tiff_error = |e: tiff::TiffError| bad(name, e);
        let mut e = TiffEncoder::new(&mut out).map_err(tiff_error)?;
        for slice in grey.chunks(nx * ny) {
            e.write_image::<Gray8>(nx as u32, ny as u32, slice)
                .map_err(tiff_error)?;
        }
        return Ok(out.into_inner());
    }
    if !name.to_ascii_lowercase().ends_with(".npy") {
        return Err(bad(name, "a volume is written as .npy, .raw or .tif"));
    }
    npy_bytes(v.dims, name, |i| !v.solid[i])
}

/// A volume's `.npy` bytes in C order (`im[x, y, z]`, z fastest), voxel `at(i)` for the voxel
/// of index i stored x fastest.
fn npy_bytes<T: npyz::AutoSerialize + npyz::Serialize>(
    [nx, ny, nz]: [usize; 3],
    name: &str,
    at: impl Fn(usize) -> T,
) -> Result<Vec<u8>, SceneError> {
    use npyz::WriterBuilder;
    let mut c_order = Vec::with_capacity(nx * ny * nz);
    for x in 0..nx {
        for y in 0..ny {
            for z in 0..nz {
                c_order.push(at((z * ny + y) * nx + x));
            }
        }
    }
    let mut out = vec![];
    let io = |e: std::io::Error| bad(name, e);
    let mut w = npyz::WriteOptions::<T>::new()
        .default_dtype()
        .shape(&[nx as u64, ny as u64, nz as u64])
        .writer(&mut out)
        .begin_nd()
        .map_err(io)?;
    w.extend(c_order).map_err(io)?;
    w.finish().map_err(io)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::volume::sphere_array_volume;

    fn npy_of(v: &Volume) -> Vec<u8> {
        volume_bytes(v, "v.npy").unwrap()
    }

    #[test]
    fn npy_raw_and_tiff_read_the_same_volume_with_x_fastest() {
        // a volume with no symmetry between its axes: a sphere array with one extra solid voxel
        let mut v = sphere_array_volume(10, 0.1, 1e-6);
        v.solid[(7 * 10 + 3) * 10 + 1] = true; // (x, y, z) = (1, 3, 7)
        let rule = SolidRule::default();
        let from_npy = to_volume(
            &decode_volume("v.npy", &npy_of(&v), None).unwrap(),
            &rule,
            None,
            1e-6,
        )
        .unwrap();
        assert_eq!(from_npy, v);
        let raw: Vec<u8> = v.solid.iter().map(|&s| if s { 0 } else { 255 }).collect();
        let from_raw = to_volume(
            &decode_volume("v.raw", &raw, Some([10, 10, 10])).unwrap(),
            &rule,
            None,
            1e-6,
        )
        .unwrap();
        assert_eq!(from_raw, v);
        let from_tiff = to_volume(
            &decode_volume("v.tif", &volume_bytes(&v, "v.tif").unwrap(), None).unwrap(),
            &rule,
            None,
            1e-6,
        )
        .unwrap();
        assert_eq!(from_tiff, v);
        assert_eq!(
            crate::scene::media::tiff_pages(&volume_bytes(&v, "v.tif").unwrap()),
            Some(10)
        );
    }

    #[test]
    fn an_extruded_picture_holds_its_pixels_with_y_up_and_bad_names_are_refused() {
        // an L-shaped solid in the picture's lower left, so a flip of either axis shows
        let raster = crate::geometry::Raster::from_top_rows(12, 8, 1.0, |i, row| {
            row >= 5 && (i < 3 || row == 7 && i < 6)
        });
        super::super::media::register_picture(
            "test-extrude-l.png",
            super::super::media::encode_png(&raster),
        );
        let name = "make:extrude?depth=5&image=test-extrude-l.png";
        let bytes = volume_file_bytes(name).unwrap();
        let values = decode_volume(name, &bytes, None).unwrap();
        assert_eq!(values.dims, [12, 8, 5]);
        let v = to_volume(&values, &SolidRule::default(), None, 1.0).unwrap();
        for z in 0..5 {
            for y in 0..8 {
                for x in 0..12 {
                    assert_eq!(
                        v.solid[(z * 8 + y) * 12 + x],
                        raster.solid[y * 12 + x],
                        "voxel ({x}, {y}, {z})"
                    );
                }
            }
        }
        assert!(v.solid[0] && !v.solid[11] && !v.solid[7 * 12]);
        for (bad, says) in [
            (
                "make:extrude?depth=0&image=test-extrude-l.png",
                "depth 0 out of range",
            ),
            (
                "make:extrude?image=test-extrude-l.png",
                "image and depth are both needed",
            ),
            (
                "make:extrude?depth=4&image=test-extrude-l.png&solid=white",
                "unknown parameter",
            ),
            (
                "make:extrude?depth=4&image=no-such-picture.png",
                "cannot read the picture",
            ),
            (
                "make:extrude?depth=4096&image=media/overlapping-disks-1024.png",
                "a depth of at most 128",
            ),
        ] {
            let e = volume_file_bytes(bad).unwrap_err().to_string();
            assert!(
                e.contains("geometry.image") && e.contains(says),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn bad_volumes_are_refused_naming_the_field() {
        let err = |r: Result<VolumeValues, SceneError>| r.unwrap_err().to_string();
        let e = err(decode_volume("v.raw", &[0u8; 1000], None));
        assert!(
            e.contains("geometry.dims") && e.contains("1000 bytes"),
            "{e}"
        );
        let e = err(decode_volume("v.raw", &[0u8; 1000], Some([10, 10, 11])));
        assert!(
            e.contains("geometry.dims") && e.contains("1100") && e.contains("1000 bytes"),
            "{e}"
        );
        let e = err(decode_volume("v.npy", b"not a numpy file at all", None));
        assert!(
            e.contains("geometry.image") && e.contains("not a NumPy"),
            "{e}"
        );
        // a closed cavity in solid spans nothing
        let mut solid = vec![true; 27];
        solid[13] = false;
        let closed = Volume {
            dims: [3, 3, 3],
            solid,
            voxel: 1.0,
        };
        let e = check_volume(
            "c.npy",
            &npy_of(&closed),
            None,
            &SolidRule::default(),
            None,
            1.0,
            VolumeCut::default(),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("no pore space connects"), "{e}");
    }

    #[test]
    fn a_random_packing_by_name_is_the_made_one_and_bad_parameters_are_named() {
        let name = "make:random-spheres?porosity=0.7&radius=4&radius_max=6&seed=7&size=48";
        let spec = random_spheres_name(name).unwrap().unwrap();
        let made = spec.make().unwrap();
        assert_eq!(
            *volume_file_bytes(name).unwrap(),
            volume_bytes(&made, "generated.npy").unwrap()
        );
        assert!(is_volume(name));
        for (bad, field) in [
            (
                "make:random-spheres?porosity=1.2&radius=4",
                "porosity must lie in (0, 1)",
            ),
            (
                "make:random-spheres?porosity=0.7&radius=40&size=48",
                "radius-max < size/4",
            ),
            (
                "make:random-spheres?porosity=0.7&radius=4&refine=0.5",
                "refine must be at least 1",
            ),
            (
                "make:random-spheres?porosity=0.7",
                "porosity and radius are both needed",
            ),
            (
                "make:random-spheres?porosity=0.7&radius=4&shape=cube",
                "unknown parameter",
            ),
        ] {
            let e = random_spheres_name(bad).unwrap().unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("geometry.image"), "{e}");
        }
    }

    #[test]
    fn a_sphere_array_checks_with_its_porosity_and_window() {
        let v = sphere_array_volume(32, 0.216, 1e-5);
        let (_, r) = check_volume(
            "s.npy",
            &npy_of(&v),
            None,
            &SolidRule::default(),
            None,
            1e-5,
            VolumeCut::default(),
        )
        .unwrap();
        assert_eq!(r.spans, [true; 3]);
        assert_eq!(r.closed_pores, 0);
        assert!(
            (r.nominal_porosity - 0.784).abs() < 0.005,
            "{}",
            r.nominal_porosity
        );
        let radius = (3.0 * 0.216 / (4.0 * std::f64::consts::PI)).cbrt() * 32e-5;
        let window = 2f64.sqrt() * 32e-5 - 2.0 * radius;
        for t in r.throat {
            assert!(
                (t.unwrap() - window).abs() < 1.5e-5,
                "{t:?} against {window}"
            );
        }
    }
}
