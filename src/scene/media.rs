//! Pixel media: a PNG or TIFF picture of one periodic cell read into a
//! [`Raster`](crate::geometry::Raster), checked (percolation, isolated pores, tiny solid
//! islands, the critical throat) and turned into the signed distance the particles are placed
//! by. The picture's x axis runs along its columns, y up its rows: row 0 is the top.

pub use crate::data::MediumReport;
use crate::error::SceneError;
use crate::geometry::raster::Components;
use crate::geometry::{DistanceField, Raster};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// Which pixels are solid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(untagged)]
pub enum SolidRule {
    /// "black" (grey value below geometry.threshold: the default) or "white" (at or above it).
    Tone(Tone),
    /// The grey values (labels) that are solid, e.g. [0] or [2, 3]: for segmented images with
    /// more than two phases.
    Labels(Vec<u32>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Tone {
    /// Grey values below geometry.threshold are solid (dark grains, light pore).
    Black,
    /// Grey values at or above geometry.threshold are solid.
    White,
}

impl Default for SolidRule {
    fn default() -> Self {
        SolidRule::Tone(Tone::Black)
    }
}

/// How the picture is made periodic.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema,
)]
pub enum Periodic {
    /// The picture is one periodic cell as it is.
    #[default]
    #[serde(rename = "as-is")]
    AsIs,
    /// Reflect the sample in x and in y (a cell twice as wide and high): for a cut sample whose
    /// opposite edges do not match.
    #[serde(rename = "mirror")]
    Mirror,
}

/// A picture's grey values, row 0 at the top.
#[derive(Debug, Clone)]
pub struct Picture {
    pub width: usize,
    pub height: usize,
    pub grey: Vec<u16>,
    /// The largest value the format holds (1, 255 or 65535).
    pub max: u16,
}

/// Pictures given by name rather than read from disk: the samples compiled into the binary and
/// the pictures a recording carries (so that a recording reads back without its source file).
fn registry() -> &'static Mutex<HashMap<String, Arc<Vec<u8>>>> {
    static R: OnceLock<Mutex<HashMap<String, Arc<Vec<u8>>>>> = OnceLock::new();
    R.get_or_init(|| {
        let mut m = HashMap::new();
        for (name, bytes) in SAMPLES {
            m.insert(name.to_string(), Arc::new(bytes.to_vec()));
        }
        Mutex::new(m)
    })
}

/// The sample media shipped in the repository (`media/`), compiled in.
const SAMPLES: &[(&str, &[u8])] = &[
    (
        "media/random-disks-256.png",
        include_bytes!("../../media/random-disks-256.png"),
    ),
    // the random media of the verify cases against finite elements (tools/fem/periodic_disks.py)
    // the picture the extrusion cases of verify take to a volume (`make:extrude`)
    (
        "media/square-array-n0.8-256.png",
        include_bytes!("../../media/square-array-n0.8-256.png"),
    ),
    (
        "media/spaced-disks-1024.png",
        include_bytes!("../../media/spaced-disks-1024.png"),
    ),
    (
        "media/overlapping-disks-1024.png",
        include_bytes!("../../media/overlapping-disks-1024.png"),
    ),
    // the built-in volume scene's sample: `image make sphere-array --solid-fraction 0.216
    // --size 48`
    (
        "media/sphere-sc-48.npy",
        include_bytes!("../../media/sphere-sc-48.npy"),
    ),
];

/// Makes a picture's bytes known under `name` (the recording reader does this before it
/// resolves a recording's scene).
pub fn register_picture(name: &str, bytes: Vec<u8>) {
    registry()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .insert(name.to_string(), Arc::new(bytes));
}

/// The bytes of a picture or volume file: registered under its name, else read from disk.
pub fn picture_bytes(name: &str) -> Result<Arc<Vec<u8>>, SceneError> {
    if let Some(b) = registry()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .get(name)
    {
        return Ok(b.clone());
    }
    std::fs::read(name).map(Arc::new).map_err(|e| {
        SceneError::invalid(
            "geometry.image",
            format!("cannot read the picture {name}: {e}"),
        )
    })
}

/// Is `name` one of the compiled-in samples (or otherwise registered)?
pub fn is_registered(name: &str) -> bool {
    registry()
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .contains_key(name)
}

/// The pages of a TIFF file (1 for a picture, more for a stack of slices: a volume), or None
/// if it is not a TIFF.
pub fn tiff_pages(bytes: &[u8]) -> Option<usize> {
    let mut d = tiff::decoder::Decoder::new(std::io::Cursor::new(bytes)).ok()?;
    let mut pages = 1;
    while d.more_images() {
        d.next_image().ok()?;
        pages += 1;
    }
    Some(pages)
}

/// Decodes PNG or TIFF bytes into grey values; colour pictures are refused unless every pixel is
/// grey (equal channels); an alpha channel is ignored.
pub fn decode(name: &str, bytes: &[u8]) -> Result<Picture, SceneError> {
    use image::DynamicImage as D;
    let bad = |m: String| SceneError::invalid("geometry.image", format!("{name}: {m}"));
    let format = image::guess_format(bytes)
        .map_err(|_| bad("not a PNG or TIFF picture (unknown format)".into()))?;
    if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Tiff) {
        return Err(bad(format!(
            "{format:?} pictures are not read: give a PNG or TIFF"
        )));
    }
    if format == image::ImageFormat::Tiff {
        if let Some(pages) = tiff_pages(bytes).filter(|p| *p > 1) {
            return Err(bad(format!("a TIFF stack of {pages} pages is a volume: give lattice = \"volume\" and geometry.voxel_size (image check reads it as one)")));
        }
    }
    let img = image::load_from_memory_with_format(bytes, format)
        .map_err(|e| bad(format!("cannot be decoded: {e}")))?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    if width == 0 || height == 0 {
        return Err(bad(format!(
            "the picture is empty ({width} x {height} pixels)"
        )));
    }
    let colour = |rgb: Vec<[u16; 3]>, max: u16| -> Result<Picture, SceneError> {
        if let Some(k) = rgb.iter().position(|p| p[0] != p[1] || p[1] != p[2]) {
            return Err(bad(format!(
                "a colour picture (pixel {} of row {} is {:?}): segment it into grey levels first (solid and pore as two grey values, or labels for geometry.solid)",
                k % width,
                k / width,
                rgb[k]
            )));
        }
        Ok(Picture {
            width,
            height,
            grey: rgb.iter().map(|p| p[0]).collect(),
            max,
        })
    };
    match img {
        D::ImageLuma8(b) => Ok(Picture {
            width,
            height,
            grey: b.pixels().map(|p| p.0[0] as u16).collect(),
            max: 255,
        }),
        D::ImageLumaA8(b) => Ok(Picture {
            width,
            height,
            grey: b.pixels().map(|p| p.0[0] as u16).collect(),
            max: 255,
        }),
        D::ImageLuma16(b) => Ok(Picture {
            width,
            height,
            grey: b.pixels().map(|p| p.0[0]).collect(),
            max: 65535,
        }),
        D::ImageLumaA16(b) => Ok(Picture {
            width,
            height,
            grey: b.pixels().map(|p| p.0[0]).collect(),
            max: 65535,
        }),
        D::ImageRgb8(b) => colour(
            b.pixels()
                .map(|p| [p.0[0] as u16, p.0[1] as u16, p.0[2] as u16])
                .collect(),
            255,
        ),
        D::ImageRgba8(b) => colour(
            b.pixels()
                .map(|p| [p.0[0] as u16, p.0[1] as u16, p.0[2] as u16])
                .collect(),
            255,
        ),
        D::ImageRgb16(b) => colour(
            b.pixels().map(|p| [p.0[0], p.0[1], p.0[2]]).collect(),
            65535,
        ),
        D::ImageRgba16(b) => colour(
            b.pixels().map(|p| [p.0[0], p.0[1], p.0[2]]).collect(),
            65535,
        ),
        other => Err(bad(format!(
            "pixel type {:?} is not read: give 1, 8 or 16-bit grey",
            other.color()
        ))),
    }
}

/// The solid pixels of a picture under a rule; `threshold` splits black from white (default:
/// half the format's range).
pub fn to_raster(
    pic: &Picture,
    rule: &SolidRule,
    threshold: Option<f64>,
    pixel: f64,
) -> Result<Raster, SceneError> {
    let t = threshold.unwrap_or(0.5 * pic.max as f64 + 0.5);
    if !(t.is_finite() && t > 0.0 && t <= pic.max as f64) {
        return Err(SceneError::invalid(
            "geometry.threshold",
            format!(
                "must lie in (0, {}] (the picture's grey range); got {t}",
                pic.max
            ),
        ));
    }
    let solid_value = |g: u16| match rule {
        SolidRule::Tone(Tone::Black) => (g as f64) < t,
        SolidRule::Tone(Tone::White) => (g as f64) >= t,
        SolidRule::Labels(l) => l.contains(&(g as u32)),
    };
    Ok(Raster::from_top_rows(
        pic.width,
        pic.height,
        pixel,
        |i, j| solid_value(pic.grey[j * pic.width + i]),
    ))
}

/// A checked pixel medium ready for placement.
#[derive(Debug, Clone)]
pub struct PixelMedium {
    pub name: String,
    pub raster: Raster,
    pub field: Arc<DistanceField>,
    pub report: MediumReport,
    /// The solid's ridges (its medial axis) with the thickness there, m, thinnest first
    /// ([`Raster::solid_ridges`]): what `thin_solid` reads.
    pub ridges: Vec<(f64, usize)>,
    /// The source picture's bytes (recordings carry them).
    pub bytes: Arc<Vec<u8>>,
}

/// Solid walls thinner than a limit in a picture: how many, and the thinnest (its thickness,
/// m, its length along the ridge, m, and where: column and row from the top, as the picture
/// shows it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThinSolid {
    pub walls: usize,
    pub thickness: f64,
    pub length: f64,
    pub column: usize,
    pub row_from_top: usize,
}

impl PixelMedium {
    /// The solid walls thinner than `limit`, m, over a length of at least twice the limit
    /// (None: none is). A corner's ridge also thins to nothing at its tip, but over a length
    /// of about the limit at a right angle: only slivers sharper than about 28 degrees and
    /// walls count.
    pub fn thin_solid(&self, limit: f64) -> Option<ThinSolid> {
        let (nx, ny) = (self.raster.nx, self.raster.ny);
        let thin = || self.ridges.iter().take_while(|r| r.0 < limit);
        let mut thickness = vec![f64::INFINITY; nx * ny];
        for &(t, k) in thin() {
            thickness[k] = t;
        }
        // walls: the thin ridge pixels joined by 8-connection (with the periodic wrap), each
        // named by its thinnest pixel (the ridges come thinnest first)
        let parts = self.raster.components_of(|k| thickness[k] < limit, true);
        let mut named = vec![false; parts.size.len()];
        let mut walls = vec![];
        for &(t, k) in thin() {
            let l = parts.label[k] as usize;
            let length = parts.size[l] as f64 * self.raster.pixel;
            if !std::mem::replace(&mut named[l], true) && length >= 2.0 * limit {
                walls.push(((t, k), length));
            }
        }
        let &((thickness, k), length) = walls.iter().min_by(|a, b| a.0 .0.total_cmp(&b.0 .0))?;
        Some(ThinSolid {
            walls: walls.len(),
            thickness,
            length,
            column: k % nx,
            row_from_top: ny - 1 - k / nx,
        })
    }
}

/// How to read and clean a picture.
#[derive(Debug, Clone, PartialEq)]
pub struct MediumSpec {
    pub name: String,
    pub pixel_size: f64,
    pub solid: SolidRule,
    pub threshold: Option<f64>,
    pub periodic: Periodic,
    /// Fill pores that span nothing with solid (flow, and diffusion through impermeable solids,
    /// where no solute or fluid can reach them); kept for solids that conduct.
    pub fill_isolated: bool,
    /// Solid islands smaller than this area are dropped, m^2 (a particle's area).
    pub min_island: f64,
}

/// Reads, checks and cleans a pixel medium. Isolated pores are filled when asked, solid islands
/// under `min_island` become pore; the distance field and throats describe the cleaned medium.
pub fn load_medium(spec: &MediumSpec) -> Result<PixelMedium, SceneError> {
    let bytes = picture_bytes(&spec.name)?;
    let pic = decode(&spec.name, &bytes)?;
    let mut raster = to_raster(&pic, &spec.solid, spec.threshold, spec.pixel_size)?;
    if spec.periodic == Periodic::Mirror {
        raster = raster.mirrored();
    }
    let nominal = raster.porosity();
    let area_px = spec.pixel_size * spec.pixel_size;
    if nominal == 0.0 {
        return Err(SceneError::invalid(
            "geometry.image",
            format!(
                "{}: every pixel is solid under geometry.solid = {:?}: no pore space",
                spec.name, spec.solid
            ),
        ));
    }
    if nominal == 1.0 {
        return Err(SceneError::invalid("geometry.image", format!("{}: no pixel is solid under geometry.solid = {:?}: an empty cell has no medium (check geometry.solid and geometry.threshold)", spec.name, spec.solid)));
    }
    // solid islands smaller than a particle carry no boundary layer worth the name: dropped
    let solid_parts = raster.components(true);
    let (mut islands, mut island_px) = (0usize, 0usize);
    let small: Vec<bool> = solid_parts
        .size
        .iter()
        .map(|&s| (s as f64) * area_px < spec.min_island)
        .collect();
    if small.iter().any(|s| *s) {
        for k in 0..raster.solid.len() {
            let l = solid_parts.label[k];
            if l != u32::MAX && small[l as usize] {
                raster.solid[k] = false;
                island_px += 1;
            }
        }
        islands = small.iter().filter(|s| **s).count();
    }
    let pores = raster.components(false);
    let isolated = |c: &Components, l: u32| {
        l != u32::MAX && !c.wraps[l as usize][0] && !c.wraps[l as usize][1]
    };
    let isolated_count = pores.wraps.iter().filter(|w| !w[0] && !w[1]).count();
    let isolated_px = (0..raster.solid.len())
        .filter(|&k| isolated(&pores, pores.label[k]))
        .count();
    let spans = [
        pores.wraps.iter().any(|w| w[0]),
        pores.wraps.iter().any(|w| w[1]),
    ];
    if !spans[0] && !spans[1] && spec.fill_isolated {
        return Err(SceneError::invalid(
            "geometry.image",
            format!("{}: no pore space connects across the cell in x or in y ({isolated_count} closed pores): nothing can flow or diffuse through it", spec.name),
        ));
    }
    if spec.fill_isolated && isolated_px > 0 {
        for k in 0..raster.solid.len() {
            if isolated(&pores, pores.label[k]) {
                raster.solid[k] = true;
            }
        }
    }
    let smallest_solid = raster
        .components(true)
        .size
        .iter()
        .min()
        .map_or(0.0, |&s| s as f64 * area_px);
    let raw = raster.pixel_distance();
    let throat = raster.critical_throats(&raw);
    let field = raster.signed_distance();
    let effective = raster.porosity()
        - if spec.fill_isolated {
            0.0
        } else {
            isolated_px as f64 / raster.solid.len() as f64
        };
    let report = MediumReport {
        width_px: raster.nx,
        height_px: raster.ny,
        pixel_size: spec.pixel_size,
        mirrored: spec.periodic == Periodic::Mirror,
        nominal_porosity: nominal,
        effective_porosity: effective,
        spans,
        isolated_pores: isolated_count,
        isolated_pore_area: isolated_px as f64 * area_px,
        islands_dropped: islands,
        islands_area: island_px as f64 * area_px,
        throat,
        smallest_solid,
    };
    let ridges = raster.solid_ridges(&raw);
    Ok(PixelMedium {
        name: spec.name.clone(),
        ridges,
        raster,
        field: field.shared(),
        report,
        bytes,
    })
}

/// Media already read, by spec: studies and replays resolve the same scene many times.
pub fn load_medium_cached(spec: &MediumSpec) -> Result<Arc<PixelMedium>, SceneError> {
    static CACHE: OnceLock<SpecCache<MediumSpec, PixelMedium>> = OnceLock::new();
    cached(&CACHE, spec, 8, load_medium)
}

/// The media loaded in a process, with the specs they were loaded by (newest last).
pub(crate) type SpecCache<S, M> = Mutex<Vec<(S, Arc<M>)>>;

/// `load(spec)`, or what it gave before for an equal spec; the cache keeps the `keep` newest.
pub(crate) fn cached<S: PartialEq + Clone, M>(
    cache: &OnceLock<SpecCache<S, M>>,
    spec: &S,
    keep: usize,
    load: impl FnOnce(&S) -> Result<M, SceneError>,
) -> Result<Arc<M>, SceneError> {
    let cache = cache.get_or_init(|| Mutex::new(Vec::new()));
    if let Some((_, m)) = cache
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .find(|(s, _)| s == spec)
    {
        return Ok(m.clone());
    }
    let m = Arc::new(load(spec)?);
    let mut c = cache.lock().unwrap_or_else(|e| e.into_inner());
    if c.len() >= keep {
        c.remove(0);
    }
    c.push((spec.clone(), m.clone()));
    Ok(m)
}

/// Encodes a raster as an 8-bit grey PNG: solid black, pore white.
pub fn encode_png(r: &Raster) -> Vec<u8> {
    let mut buf = image::GrayImage::new(r.nx as u32, r.ny as u32);
    for row in 0..r.ny {
        for (i, &s) in r.top_row(row).iter().enumerate() {
            buf.put_pixel(i as u32, row as u32, image::Luma([if s { 0 } else { 255 }]));
        }
    }
    let mut out = std::io::Cursor::new(Vec::new());
    buf.write_to(&mut out, image::ImageFormat::Png)
        .expect("PNG encoding into memory");
    out.into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 16-bit grey TIFF and an 8-bit PNG of the same medium read to the same raster, under
    /// each rule; label lists pick exact grey values.
    #[test]
    fn tiff_and_png_pictures_read_alike_under_every_rule() {
        let (w, h) = (6u32, 4u32);
        let value = |x: u32, y: u32| {
            if (x + y).is_multiple_of(3) {
                0u16
            } else if x == 5 {
                7
            } else {
                200
            }
        };
        let mut t = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(w, h);
        let mut p = image::GrayImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                t.put_pixel(x, y, image::Luma([value(x, y) * 256]));
                p.put_pixel(x, y, image::Luma([value(x, y) as u8]));
            }
        }
        let encode = |img: image::DynamicImage, f: image::ImageFormat| {
            let mut out = std::io::Cursor::new(Vec::new());
            img.write_to(&mut out, f).unwrap();
            out.into_inner()
        };
        let tiff = decode(
            "t.tif",
            &encode(
                image::DynamicImage::ImageLuma16(t),
                image::ImageFormat::Tiff,
            ),
        )
        .unwrap();
        let png = decode(
            "p.png",
            &encode(image::DynamicImage::ImageLuma8(p), image::ImageFormat::Png),
        )
        .unwrap();
        assert_eq!(
            (tiff.width, tiff.height, tiff.max, png.max),
            (6, 4, 65535, 255)
        );
        for rule in [SolidRule::Tone(Tone::Black), SolidRule::Tone(Tone::White)] {
            let a = to_raster(&tiff, &rule, None, 1.0).unwrap();
            let b = to_raster(&png, &rule, None, 1.0).unwrap();
            assert_eq!(a, b, "{rule:?}");
        }
        // black: grey 0 and 7 below half the range are solid; row 0 of the file is the top (j = 3)
        let black = to_raster(&png, &SolidRule::Tone(Tone::Black), None, 1.0).unwrap();
        assert!(black.top_row(0)[0] && black.solid[3 * 6]);
        let labels = to_raster(&png, &SolidRule::Labels(vec![7]), None, 1.0).unwrap();
        assert_eq!(
            labels.solid.iter().filter(|s| **s).count(),
            (0..4).filter(|&y| (5 + y) % 3 != 0).count()
        );
        // a threshold outside the format's range names the key
        let e = to_raster(&png, &SolidRule::Tone(Tone::Black), Some(300.0), 1.0).unwrap_err();
        assert!(e.to_string().contains("geometry.threshold"), "{e}");
    }
}
