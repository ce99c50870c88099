//! `poresph characterize`: the transport properties of one medium (a voxel volume or a picture)
//! from one command. Three recorded runs of the medium's built-in scenes: the flow with the full
//! permeability tensor (three loads in space, two in the plane), the diffusivity tensor with the
//! formation factor and the diffusive tortuosity, and the long-time dispersion tensor of the
//! cell problem at a Peclet number. Each result is the run's own summary, computed by the code
//! `run` and `analyze` use; nothing is derived here beyond the d0 that gives the Pe asked for.

use crate::data::{DiffusionSummary, RunSummary};
use crate::error::SceneError;
use crate::run::session::{execute, Progress, SessionError, Start, Summary};
use serde::Serialize;
use std::path::PathBuf;

/// What to characterize and how.
#[derive(Debug, Clone)]
pub struct Request {
    /// A volume (.npy, .raw, a TIFF stack, a `make:` name) or a picture (PNG, TIFF).
    pub image: String,
    /// The side of one voxel (pixel), m.
    pub voxel_size: f64,
    /// Scene overrides given to all three runs (geometry.crop, resolution.across, ...).
    pub sets: Vec<String>,
    /// The Peclet number of the dispersion tensor (v_s l / d0, l the scene's Peclet length);
    /// None skips the dispersion run.
    pub peclet: Option<f64>,
    /// Folder for the three recordings; None records nothing.
    pub out_dir: Option<PathBuf>,
}

/// The three runs' summaries.
#[derive(Debug, Clone, Serialize)]
pub struct Characterization {
    pub image: String,
    /// "volume" or "picture".
    pub medium: &'static str,
    /// The permeability tensor, porosity, seepage and the medium's report.
    pub flow: RunSummary,
    /// d*, the formation factor and the diffusive tortuosity.
    pub diffusion: DiffusionSummary,
    /// The cell problem's dispersion tensor, D_L and D_T (None without a Peclet number).
    pub dispersion: Option<RunSummary>,
    /// The Peclet number asked for; the dispersion run reports its own (its carriers' mean
    /// velocity), within 0.5% of it (a suite test).
    pub peclet_asked: Option<f64>,
    /// Wall time of the three runs, s.
    pub wall_seconds: f64,
}

/// The flow and diffusion scenes of a medium: the volume's or the picture's.
fn scenes_of(image: &str) -> (&'static str, &'static str, &'static str, &'static str) {
    use crate::scene::{media, voxels};
    let stack = voxels::is_tiff(image)
        && media::picture_bytes(image)
            .ok()
            .and_then(|b| media::tiff_pages(&b))
            .is_some_and(|p| p > 1);
    if voxels::is_volume(image) || stack {
        (
            "volume",
            "volume",
            "volume-diffusivity",
            "geometry.voxel_size",
        )
    } else {
        (
            "picture",
            "image",
            "image-diffusivity",
            "geometry.pixel_size",
        )
    }
}

/// Runs the three scenes of `r` in turn, each recorded into `r.out_dir` (flow.mcap,
/// diffusivity.mcap, dispersion.mcap).
pub fn characterize(
    r: &Request,
    progress: &mut dyn Progress,
) -> Result<Characterization, SessionError> {
    if !(r.voxel_size.is_finite() && r.voxel_size > 0.0) {
        return Err(SceneError::invalid(
            "--voxel-size",
            format!(
                "must be a length > 0, m (the side of one voxel or pixel); got {}",
                r.voxel_size
            ),
        )
        .into());
    }
    if let Some(pe) = r.peclet {
        if !(pe.is_finite() && pe > 0.0 && pe <= 1e5) {
            return Err(SceneError::invalid(
                "--peclet",
                format!("must lie in (0, 1e5] (v_s l / d0); got {pe}"),
            )
            .into());
        }
    }
    let started = std::time::Instant::now();
    let (medium, flow_scene, diffusion_scene, size_key) = scenes_of(&r.image);
    let base = |extra: &[&str]| -> Vec<String> {
        let mut sets = vec![
            format!("geometry.image={}", toml_string(&r.image)),
            format!("{size_key}={:e}", r.voxel_size),
        ];
        sets.extend(extra.iter().map(|s| s.to_string()));
        sets.extend(r.sets.iter().cloned());
        sets
    };
    // every scene resolves before any runs: bad input is refused before minutes of work (the
    // cell problem's with a stand-in d0, which sets nothing of its Peclet length)
    let flow = crate::load_scene(flow_scene, &base(&["drive.tensor=true"]))?;
    let diffusion = crate::load_scene(diffusion_scene, &base(&[]))?;
    let cell_sets = |d0: f64| {
        base(&[
            "transport.problem=\"cell\"",
            &format!("transport.d0={d0:e}"),
            "drive.tensor=false",
        ])
    };
    let peclet_length = match r.peclet {
        Some(_) => Some(crate::load_scene(flow_scene, &cell_sets(1e-9))?.cell_peclet_length()),
        None => None,
    };
    let recording = |name: &str| r.out_dir.as_ref().map(|d| d.join(name));
    if let Some(d) = &r.out_dir {
        std::fs::create_dir_all(d).map_err(|e| {
            SceneError::invalid("--out-dir", format!("cannot create {}: {e}", d.display()))
        })?;
    }
    progress.line(&format!(
        "{}: the flow, {} loads for the permeability tensor",
        r.image,
        flow.dimension()
    ));
    let Summary::Flow(flow) = execute(
        Start::Fresh(flow),
        None,
        recording("flow.mcap").as_deref(),
        progress,
    )?
    else {
        unreachable!("a flow scene runs as a flow")
    };
    progress.line(&format!("{}: the diffusivity tensor", r.image));
    let Summary::Diffusion(diffusion) = execute(
        Start::Fresh(diffusion),
        None,
        recording("diffusivity.mcap").as_deref(),
        progress,
    )?
    else {
        unreachable!("a diffusion scene runs as diffusion")
    };
    let dispersion = match r.peclet.zip(peclet_length) {
        None => None,
        Some((pe, l)) => {
            let d0 = d0_for_peclet(&flow, l, pe)?;
            let scene = crate::load_scene(flow_scene, &cell_sets(d0))?;
            progress.line(&format!(
                "{}: the dispersion tensor by the cell problem at Pe = {pe} (d0 = {d0:.4e} m^2/s)",
                r.image
            ));
            match execute(
                Start::Fresh(scene),
                None,
                recording("dispersion.mcap").as_deref(),
                progress,
            )? {
                Summary::Flow(s) => Some(s),
                Summary::Diffusion(_) => unreachable!("a cell problem runs in a flow"),
            }
        }
    };
    Ok(Characterization {
        image: r.image.clone(),
        medium,
        flow,
        diffusion,
        dispersion,
        peclet_asked: r.peclet,
        wall_seconds: started.elapsed().as_secs_f64(),
    })
}

/// d0 = v_s l / Pe: v_s the flow run's mean pore velocity (its Darcy velocity over the
/// nominal porosity: the cell problem's carriers tile the whole pore, and their mean velocity
/// is that one), l the cell problem's Peclet length of the scene.
fn d0_for_peclet(flow: &RunSummary, l: f64, pe: f64) -> Result<f64, SceneError> {
    let q = flow
        .darcy_velocity
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    let d0 = q / flow.porosity.nominal * l / pe;
    if !(d0.is_finite() && d0 > 0.0) {
        return Err(SceneError::invalid(
            "--peclet",
            format!("the flow gave no mean velocity (|q| = {q:e} m/s), so no d0 gives Pe = {pe}: check drive.force"),
        ));
    }
    Ok(d0)
}

/// A TOML string literal of `s` (a path may hold backslashes or quotes).
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}
