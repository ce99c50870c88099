//! Recordings into other tools' formats, from the replay layer only: the `/particles` and
//! `/concentration` snapshots as VTK XML PolyData (`.vtp`, one file a snapshot) with a `.pvd`
//! time series that ParaView opens as one animated dataset, and a voxel scene's volume (the
//! cell the run saw, from the recording's own copy) as VTK XML ImageData (`.vti`).

use crate::data::{ConcentrationMsg, ParticlesMsg};
use crate::record::RecordError;
use crate::record::{for_each_snapshot, Snapshot};
use quick_xml::events::{BytesDecl, BytesText, Event};
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error(transparent)]
    Io(#[from] crate::error::IoError),
    #[error("{path} has no /particles or /concentration snapshot{window}: record some with record.particles_every, or widen --from / --to")]
    NothingToExport { path: String, window: String },
}

/// One file written, and the simulated time it shows.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Exported {
    pub time: f64,
    pub file: PathBuf,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct VtkExport {
    pub particles: Vec<Exported>,
    pub concentration: Vec<Exported>,
    /// The `.pvd` collections: particles.pvd, and concentration.pvd when there are fields.
    pub collections: Vec<PathBuf>,
    /// `volume.vti`, for a scene of voxels.
    pub volume: Option<PathBuf>,
}

/// Writes every snapshot of `recording` logged within [`from`, `to`] under `out`:
/// `particles-STEP.vtp` (points at the particles' positions in the unit cell, z = 0; arrays
/// velocity, pressure, density, mass, kind, id) and `concentration-STEP.vtp` (one point per
/// carrier and cell of the concentration domain, at its position in that cell; one array per
/// field), and the `.pvd` series of each.
pub fn vtk(
    recording: &Path,
    from: Option<f64>,
    to: Option<f64>,
    out: &Path,
) -> Result<VtkExport, ExportError> {
    // the unit cell, which the concentration snapshots do not carry, from the recorded scene
    let scene = crate::record::Recording::open_metadata(recording)?
        .scene()
        .map_err(|e| RecordError::NotARecording {
            path: recording.display().to_string(),
            message: format!("its stored scene does not resolve: {e}"),
        })?;
    let cell = (scene.lx, scene.ly);
    std::fs::create_dir_all(out).map_err(|source| {
        ExportError::Io(crate::error::IoError {
            action: "create the folder",
            path: out.display().to_string(),
            source,
        })
    })?;
    let mut result = VtkExport {
        particles: vec![],
        concentration: vec![],
        collections: vec![],
        volume: None,
    };
    let mut failure: Option<ExportError> = None;
    for_each_snapshot(recording, from, to, |s| {
        let written = match s {
            Snapshot::Particles(p) => write_piece(out, "particles", p.step, particles_piece(&p))
                .map(|file| result.particles.push(Exported { time: p.time, file })),
            Snapshot::Concentration(c) => {
                write_piece(out, "concentration", c.step, concentration_piece(&c, cell))
                    .map(|file| result.concentration.push(Exported { time: c.time, file }))
            }
        };
        // the stream's error type is the recorder's: keep the export's own error aside
        written.map_err(|e| {
            failure = Some(e);
            RecordError::Decode {
                path: recording.display().to_string(),
                topic: "(export)".into(),
                message: "stopped".into(),
            }
        })
    })
    .map_err(|e| match failure.take() {
        Some(f) => f,
        None => ExportError::Record(e),
    })?;
    if let Some(v) = &scene.volume {
        result.volume = Some(write_volume(out, &v.volume)?);
    }
    if result.particles.is_empty() && result.concentration.is_empty() && result.volume.is_none() {
        let window = match (from, to) {
            (None, None) => String::new(),
            (f, t) => format!(
                " between t = {} and {} s",
                f.map_or("the start".into(), |v| v.to_string()),
                t.map_or("the end".into(), |v| v.to_string())
            ),
        };
        return Err(ExportError::NothingToExport {
            path: recording.display().to_string(),
            window,
        });
    }
    for (name, series) in [
        ("particles", &result.particles),
        ("concentration", &result.concentration),
    ] {
        if !series.is_empty() {
            let path = out.join(format!("{name}.pvd"));
            write_collection(&path, series)?;
            result.collections.push(path);
        }
    }
    Ok(result)
}

/// A point array of a piece: its name, components, and values (VTK type Float64 or Int64).
struct Array {
    name: String,
    components: usize,
    values: Values,
}

enum Values {
    Float(Vec<f64>),
    Int(Vec<i64>),
}

impl Array {
    fn float(name: &str, components: usize, values: Vec<f64>) -> Self {
        Array {
            name: name.to_string(),
            components,
            values: Values::Float(values),
        }
    }
    fn int(name: &str, values: Vec<i64>) -> Self {
        Array {
            name: name.to_string(),
            components: 1,
            values: Values::Int(values),
        }
    }
}

/// Points with one value per point of each array: in the plane (z = 0) unless `z` is given
/// (a 3D run's snapshot).
struct Piece {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Option<Vec<f64>>,
    arrays: Vec<Array>,
}

fn particles_piece(p: &ParticlesMsg) -> Piece {
    let velocity = (0..p.vx.len())
        .flat_map(|i| [p.vx[i], p.vy[i], p.vz.as_ref().map_or(0.0, |w| w[i])])
        .collect();
    Piece {
        x: p.x.clone(),
        y: p.y.clone(),
        z: p.z.clone(),
        arrays: vec![
            Array::float("velocity", 3, velocity),
            Array::float("pressure", 1, p.pressure.clone()),
            Array::float("density", 1, p.rho.clone()),
            Array::float("mass", 1, p.mass.clone()),
            // 0 fluid, 1 boundary, 2 tracer (the /particles schema's codes)
            Array::int("kind", p.kind.iter().map(|&k| k as i64).collect()),
            Array::int("id", p.id.iter().map(|&i| i as i64).collect()),
        ],
    }
}

/// The concentration domain of I x J cells laid out as the run saw it: carrier a of cell
/// (i, j) at its unit-cell position plus (i lx, j ly); value (i + I j) n + a of each field.
fn concentration_piece(c: &ConcentrationMsg, (lx, ly): (f64, f64)) -> Piece {
    let n = c.id.len();
    let [ci, cj] = [c.cells[0] as usize, c.cells[1] as usize];
    let (mut x, mut y) = (
        Vec::with_capacity(n * ci * cj),
        Vec::with_capacity(n * ci * cj),
    );
    for q in 0..ci * cj {
        let (i, j) = (q % ci, q / ci);
        x.extend(c.x.iter().map(|&v| v + i as f64 * lx));
        y.extend(c.y.iter().map(|&v| v + j as f64 * ly));
    }
    let mut arrays: Vec<Array> =
        c.c.iter()
            .enumerate()
            .map(|(k, field)| {
                Array::float(
                    &if c.c.len() == 1 {
                        "concentration".to_string()
                    } else {
                        format!("concentration_{k}")
                    },
                    1,
                    field.clone(),
                )
            })
            .collect();
    arrays.push(Array::int(
        "kind",
        (0..ci * cj)
            .flat_map(|_| c.kind.iter().map(|&k| k as i64))
            .collect(),
    ));
    arrays.push(Array::int(
        "id",
        (0..ci * cj)
            .flat_map(|_| c.id.iter().map(|&i| i as i64))
            .collect(),
    ));
    Piece {
        x,
        y,
        z: None,
        arrays,
    }
}

/// Values as ASCII text, each float in the shortest form that reads back to the same bits.
fn ascii(values: &Values) -> String {
    let mut s = String::new();
    match values {
        Values::Float(v) => v.iter().for_each(|x| {
            s.push_str(&format!("{x:e} "));
        }),
        Values::Int(v) => v.iter().for_each(|x| {
            s.push_str(&format!("{x} "));
        }),
    }
    s.pop();
    s
}

/// A VTK XML PolyData file: the points, one vertex cell a point (ParaView draws them without
/// a Glyph filter), the arrays as point data.
fn write_piece(out: &Path, name: &str, step: u64, piece: Piece) -> Result<PathBuf, ExportError> {
    let path = out.join(format!("{name}-{step:09}.vtp"));
    let io = |source: std::io::Error| {
        ExportError::Io(crate::error::IoError {
            action: "write",
            path: path.display().to_string(),
            source,
        })
    };
    let n = piece.x.len();
    let file = std::fs::File::create(&path).map_err(io)?;
    let mut w = quick_xml::Writer::new_with_indent(std::io::BufWriter::new(file), b' ', 1);
    let array = |w: &mut quick_xml::Writer<_>,
                 name: &str,
                 kind: &str,
                 components: usize,
                 text: &str|
     -> std::io::Result<()> {
        let comps = components.to_string();
        let mut e = w
            .create_element("DataArray")
            .with_attributes([("type", kind), ("format", "ascii")]);
        if !name.is_empty() {
            e = e.with_attribute(("Name", name));
        }
        e.with_attribute(("NumberOfComponents", comps.as_str()))
            .write_text_content(BytesText::new(text))?;
        Ok(())
    };
    w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))
        .map_err(io)?;
    let count = n.to_string();
    w.create_element("VTKFile")
        .with_attributes([
            ("type", "PolyData"),
            ("version", "1.0"),
            ("byte_order", "LittleEndian"),
            ("header_type", "UInt64"),
        ])
        .write_inner_content(|w| {
            w.create_element("PolyData").write_inner_content(|w| {
                w.create_element("Piece")
                    .with_attributes([
                        ("NumberOfPoints", count.as_str()),
                        ("NumberOfVerts", count.as_str()),
                        ("NumberOfLines", "0"),
                        ("NumberOfStrips", "0"),
                        ("NumberOfPolys", "0"),
                    ])
                    .write_inner_content(|w| {
                        w.create_element("Points").write_inner_content(|w| {
                            let z = |i: usize| piece.z.as_ref().map_or(0.0, |z| z[i]);
                            let xyz: Vec<f64> = (0..piece.x.len())
                                .flat_map(|i| [piece.x[i], piece.y[i], z(i)])
                                .collect();
                            array(w, "", "Float64", 3, &ascii(&Values::Float(xyz)))
                        })?;
                        w.create_element("PointData").write_inner_content(|w| {
                            for a in &piece.arrays {
                                let kind = match a.values {
                                    Values::Float(_) => "Float64",
                                    Values::Int(_) => "Int64",
                                };
                                array(w, &a.name, kind, a.components, &ascii(&a.values))?;
                            }
                            Ok(())
                        })?;
                        w.create_element("Verts").write_inner_content(|w| {
                            array(
                                w,
                                "connectivity",
                                "Int64",
                                1,
                                &ascii(&Values::Int((0..n as i64).collect())),
                            )?;
                            array(
                                w,
                                "offsets",
                                "Int64",
                                1,
                                &ascii(&Values::Int((1..=n as i64).collect())),
                            )
                        })?;
                        Ok(())
                    })?;
                Ok(())
            })?;
            Ok(())
        })
        .map_err(io)?;
    w.into_inner().flush().map_err(io)?;
    Ok(path)
}

/// `volume.vti`: the cell's voxels as VTK ImageData in the particles' frame (origin 0, spacing
/// the voxel side; cropped, mirrored and its closed pores filled as the run saw it), one UInt8
/// cell array `solid` (1 solid, 0 pore) in x-fastest order, appended raw: a 512^3 volume is
/// 128 MiB, not the 256 MiB of text.
fn write_volume(out: &Path, v: &crate::geometry::volume::Volume) -> Result<PathBuf, ExportError> {
    let path = out.join("volume.vti");
    let io = |source: std::io::Error| {
        ExportError::Io(crate::error::IoError {
            action: "write",
            path: path.display().to_string(),
            source,
        })
    };
    let [nx, ny, nz] = v.dims;
    let extent = format!("0 {nx} 0 {ny} 0 {nz}");
    let s = v.voxel;
    let header = format!(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n\
         \x20<ImageData WholeExtent=\"{extent}\" Origin=\"0 0 0\" Spacing=\"{s:e} {s:e} {s:e}\">\n\
         \x20 <Piece Extent=\"{extent}\">\n\
         \x20  <CellData Scalars=\"solid\">\n\
         \x20   <DataArray type=\"UInt8\" Name=\"solid\" NumberOfComponents=\"1\" format=\"appended\" offset=\"0\"/>\n\
         \x20  </CellData>\n\
         \x20 </Piece>\n\
         \x20</ImageData>\n\
         \x20<AppendedData encoding=\"raw\">\n_"
    );
    let file = std::fs::File::create(&path).map_err(io)?;
    let mut w = std::io::BufWriter::new(file);
    w.write_all(header.as_bytes()).map_err(io)?;
    w.write_all(&(v.solid.len() as u64).to_le_bytes())
        .map_err(io)?;
    let bytes: Vec<u8> = v.solid.iter().map(|&solid| u8::from(solid)).collect();
    w.write_all(&bytes).map_err(io)?;
    w.write_all(b"\n </AppendedData>\n</VTKFile>\n")
        .map_err(io)?;
    w.flush().map_err(io)?;
    Ok(path)
}

/// The ParaView collection: one DataSet per file with its simulated time.
fn write_collection(path: &Path, series: &[Exported]) -> Result<(), ExportError> {
    let io = |source: std::io::Error| {
        ExportError::Io(crate::error::IoError {
            action: "write",
            path: path.display().to_string(),
            source,
        })
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut w = quick_xml::Writer::new_with_indent(std::io::BufWriter::new(file), b' ', 2);
    w.write_event(Event::Decl(BytesDecl::new("1.0", None, None)))
        .map_err(io)?;
    w.create_element("VTKFile")
        .with_attributes([
            ("type", "Collection"),
            ("version", "0.1"),
            ("byte_order", "LittleEndian"),
        ])
        .write_inner_content(|w| {
            w.create_element("Collection").write_inner_content(|w| {
                for e in series {
                    let file = e
                        .file
                        .file_name()
                        .map(|f| f.to_string_lossy().to_string())
                        .unwrap_or_default();
                    w.create_element("DataSet")
                        .with_attributes([
                            ("timestep", format!("{:e}", e.time).as_str()),
                            ("group", ""),
                            ("part", "0"),
                            ("file", file.as_str()),
                        ])
                        .write_empty()?;
                }
                Ok(())
            })?;
            Ok(())
        })
        .map_err(io)?;
    w.into_inner().flush().map_err(io)?;
    Ok(())
}
