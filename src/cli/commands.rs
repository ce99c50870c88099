//! `info` and `analyze`: subcommands that read only a recording.

use crate::plot::{Line, LineKind, Panel};
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use polars::prelude::*;
use poresph::analysis;
use poresph::record::Recording;
use std::path::{Path, PathBuf};

/// Input the command cannot work with (exit code 2): a recording that lacks what an analysis
/// needs, a time window outside the data.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// The window given holds too little of what an analysis needs.
fn window_error(c: &Common, what: &str) -> anyhow::Error {
    let w = |v: Option<f64>| {
        v.map_or("(open)".to_string(), |v| {
            format!("{} s", poresph::data::short_number(v))
        })
    };
    BadInput(format!("{}: no {what} in the time window --from {} --to {} (see `poresph info` for the time range)", c.recording.display(), w(c.from), w(c.to))).into()
}

/// Options every analysis takes.
#[derive(Args, Debug, Clone)]
pub struct Common {
    /// The recording (.mcap) to read.
    pub recording: PathBuf,
    /// Print one JSON object (SI units) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the time series to a CSV file.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write the time series to a Parquet file.
    #[arg(long, value_name = "FILE")]
    pub parquet: Option<PathBuf>,
    /// Start of the time window, s.
    #[arg(long)]
    pub from: Option<f64>,
    /// End of the time window, s.
    #[arg(long)]
    pub to: Option<f64>,
    /// Draw the analysed series, with the fits the results come from, to a PNG or SVG file.
    #[arg(long, value_name = "FILE.png|FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Figure size in pixels, WIDTHxHEIGHT (a PNG's resolution, an SVG's nominal size).
    #[arg(long, value_name = "WxH", default_value = "1000x620", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Scale every font of the figure (2 for a slide).
    #[arg(long, default_value_t = 1.0)]
    pub font_scale: f64,
    /// Dispersion: windows of the running coefficient D_L(t) over the plume phase, in [3, 1000].
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(3..=1000))]
    pub windows: u32,
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let bad = || {
        format!(
            "--size: give WIDTHxHEIGHT in pixels, each in [200, 10000], e.g. 1600x900; got '{s}'"
        )
    };
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (u32, u32) = (
        w.trim().parse().map_err(|_| bad())?,
        h.trim().parse().map_err(|_| bad())?,
    );
    if !(200..=10000).contains(&w) || !(200..=10000).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

/// The charts' style from --size and --font-scale, the scale checked.
fn chart_style(size: (u32, u32), font_scale: f64) -> Result<crate::plot::Style> {
    if !(font_scale.is_finite() && (0.25..=8.0).contains(&font_scale)) {
        return Err(BadInput(format!(
            "--font-scale must lie in [0.25, 8]; got {font_scale}"
        ))
        .into());
    }
    Ok(crate::plot::Style { size, font_scale })
}

impl Common {
    fn style(&self) -> Result<crate::plot::Style> {
        chart_style(self.size, self.font_scale)
    }
}

#[derive(Subcommand, Debug)]
pub enum Analysis {
    /// Darcy velocity, k, k_H, drag, Re, Ma, Darcy check and time to steady state, from /diagnostics.
    Flow(Common),
    /// Tortuosity (eq 5.16) and T(t), from /tracers.
    Tortuosity(Common),
    /// Seepage velocity (eq 5.4) in L and T and effective porosity (eq 5.17).
    Seepage(Common),
    /// Moments (eqs 5.2-5.5), D_L and D_T (eq 5.6) and the log-log slope of M2_L (eq 5.18).
    Dispersion(Common),
    /// Diffusivity tensor d*, principal values and angle (eqs 2.49-2.50) and its convergence
    /// history, from /transport of a diffusion run.
    Diffusivity(Common),
    /// How evenly the carriers are spread in each /particles snapshot: nearest-neighbour
    /// distance over dx (mean, 1st and 5th percentile), close pairs, carriers standing still.
    Carriers(Common),
    /// The recorded cell problem (/cell_problem): the long-time dispersion tensor, D_L, D_T,
    /// and with --csv/--parquet the closure fields b_x, b_y at every carrier.
    Cell(Common),
    /// The extrapolation of a resolution ladder redone from its recordings (`converge`'s rungs,
    /// or any runs of one scene at several resolutions): k (with each recording's -load2
    /// sibling, the tensor) or d*, Richardson over the three finest, error estimates.
    Ladder {
        /// The rungs' recordings, in any order.
        #[arg(required = true, num_args = 1..)]
        recordings: Vec<PathBuf>,
        /// Relative error to judge the estimates against, e.g. 1% or 0.01.
        #[arg(long, default_value = "1%", value_parser = crate::parse_fraction)]
        target_error: f64,
        /// Print one JSON object (SI units) instead of text.
        #[arg(long)]
        json: bool,
    },
}

/// One rung of a ladder read back: across, dx, particles and the results of its recording.
fn ladder_rung(path: &Path) -> Result<analysis::LadderRung> {
    let rec = open(path)?;
    let scene = rec.scene()?;
    let across = match scene.across {
        Some(n) => n as f64,
        None => scene.across_length() / scene.dx,
    };
    let counts = rec.particle_counts();
    // the same replay `sweep collect` reads results with, and the same names `converge` keeps
    let results = poresph::sweep::collect::replay(path)?;
    let values = poresph::study::converge::ladder_values(&results);
    if values.is_empty() {
        return Err(BadInput(format!("{}: no k or d* to extrapolate", path.display())).into());
    }
    Ok(analysis::LadderRung {
        across,
        dx: scene.dx,
        particles: counts.0 + counts.1,
        wall_seconds: f64::NAN,
        values,
        recording: Some(path.display().to_string()),
    })
}

fn ladder(recordings: &[PathBuf], target: f64, json: bool) -> Result<()> {
    let mut rungs = recordings
        .iter()
        .map(|p| ladder_rung(p))
        .collect::<Result<Vec<_>>>()?;
    rungs.sort_by(|a, b| a.across.total_cmp(&b.across));
    let scene = open(&recordings[0])?.scene()?;
    let length = scene.across_kind.name();
    let result = analysis::extrapolate_ladder(&rungs, target);
    let l = poresph::study::converge::Ladder {
        scene: scene.name.clone(),
        length,
        rungs,
        result,
    };
    print(&l, json, crate::report::ladder)
}

/// recordings/SCENE-YYYYMMDD-HHMMSS.mcap, the time in UTC.
pub fn default_recording_path(scene: &str) -> PathBuf {
    PathBuf::from("recordings").join(format!(
        "{scene}-{}.mcap",
        chrono::Utc::now().format("%Y%m%d-%H%M%S")
    ))
}

/// A recording, with a warning when it was cut short.
pub fn open(path: &Path) -> Result<Recording> {
    let rec = Recording::open(path)?;
    if !rec.complete {
        eprintln!(
            "warning: {} has no summary (the run was cut short); reading what it holds",
            path.display()
        );
    }
    Ok(rec)
}

pub fn info(path: &Path, json: bool) -> Result<()> {
    let rec = open(path)?;
    let scene = rec
        .scene()
        .context("the scene stored in the recording does not resolve")?;
    let (nf, nb) = rec.particle_counts();
    if json {
        let v = serde_json::json!({
            "path": rec.path,
            "complete": rec.complete,
            "schema_version": rec.metadata.get("schema_version"),
            "program_version": rec.metadata.get("version"),
            "scene": scene.name,
            "particles": {"fluid": nf, "boundary": nb},
            "channels": rec.channels,
            "time_range": [rec.channels.iter().map(|c| c.first_time).fold(f64::INFINITY, f64::min),
                           rec.channels.iter().map(|c| c.last_time).fold(0.0, f64::max)],
            "events": rec.events,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "recording   {}{}",
        rec.path,
        if rec.complete {
            ""
        } else {
            " (cut short: no summary)"
        }
    );
    println!(
        "written by  poresph {} (recording schema {})",
        rec.metadata
            .get("version")
            .map(String::as_str)
            .unwrap_or("?"),
        rec.metadata
            .get("schema_version")
            .map(String::as_str)
            .unwrap_or("?")
    );
    println!("scene       {}: {}", scene.name, scene.description);
    let cell = match scene.lz {
        Some(lz) => format!("{:.4e} x {:.4e} x {:.4e}", scene.lx, scene.ly, lz),
        None => format!("{:.4e} x {:.4e}", scene.lx, scene.ly),
    };
    println!("            {} cell {cell} m, porosity {:.4}, dx {:.3e} m, {} fluid + {} boundary particles", scene.lattice, scene.nominal_porosity, scene.dx, nf, nb);
    println!("channels:");
    for c in &rec.channels {
        println!(
            "  {:<16} {:>7} messages  t = {} .. {} s  ({}, {})",
            c.topic,
            c.messages,
            crate::report::sci(c.first_time),
            crate::report::sci(c.last_time),
            c.schema,
            c.encoding
        );
    }
    for e in &rec.events {
        // older recordings repeat the kind at the start of the message
        let message = e.message.strip_prefix("steady: ").unwrap_or(&e.message);
        println!(
            "  event at t = {} s, step {}: [{}] {}",
            crate::report::sci(e.time),
            e.step,
            e.kind.label(),
            message
        );
    }
    Ok(())
}

fn write_outputs(df: &mut DataFrame, c: &Common) -> Result<()> {
    if let Some(p) = &c.csv {
        let mut f =
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?;
        CsvWriter::new(&mut f).finish(df)?;
    }
    if let Some(p) = &c.parquet {
        let f =
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?;
        ParquetWriter::new(f).finish(df)?;
    }
    Ok(())
}

/// The result as JSON for programs, or as a [`crate::report::Report`] for people.
fn print<T: serde::Serialize>(
    v: &T,
    json: bool,
    text: impl FnOnce(&T) -> crate::report::Report,
) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(v)?);
    } else {
        text(v).print();
    }
    Ok(())
}

pub fn analyze(what: Analysis) -> Result<()> {
    match what {
        Analysis::Flow(c) => {
            let rec = open(&c.recording)?;
            let scene = rec.scene()?;
            let diag = analysis::diagnostics_frame(&rec.diagnostics)?;
            let in_window: Vec<_> = rec
                .diagnostics
                .iter()
                .filter(|d| c.from.is_none_or(|f| d.time >= f) && c.to.is_none_or(|t| d.time <= t))
                .cloned()
                .collect();
            let last_snapshot = rec.last_particles()?;
            // the profile error needs the particles at the record's last time
            let profile_error = match (&last_snapshot, in_window.last(), scene.channel()) {
                (Some(p), Some(d), Some(channel)) => {
                    analysis::snapshot_profile_error(p, channel, d.time)
                }
                _ => None,
            };
            let Some(mut result) = analysis::flow(
                &in_window,
                &scene.flow_setup(),
                rec.particle_counts(),
                profile_error,
                analysis::steady_event(&rec.events),
            ) else {
                return Err(window_error(&c, "/diagnostics records"));
            };
            // the tensor from the other loads' recordings beside this one, over the whole run
            if scene.tensor && c.from.is_none() && c.to.is_none() {
                result.permeability_tensor =
                    poresph::sweep::collect::replay_tensor(&c.recording, &scene, &result)?;
            }
            let mut w = analysis::window(&diag, c.from, c.to)?;
            write_outputs(&mut w, &c)?;
            if let Some(p) = &c.plot {
                let (t, vx, vy) = (
                    analysis::values(&w, "time")?,
                    analysis::values(&w, "v_x")?,
                    analysis::values(&w, "v_y")?,
                );
                let e = scene.drive_direction();
                let along: Vec<f64> = vx
                    .iter()
                    .zip(&vy)
                    .map(|(x, y)| x * e[0] + y * e[1])
                    .collect();
                let mut lines = vec![Line::data("along the drive", &t, &along)];
                if e[1].abs() > 1e-12 {
                    lines.push(Line::data("x component", &t, &vx));
                    lines.push(Line::data("y component", &t, &vy));
                }
                if let Some(ts) = result.steady_time {
                    let (lo, hi) = along
                        .iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                            (a.min(v), b.max(v))
                        });
                    lines.push(Line::guide(
                        &format!("steady state, t = {} s", poresph::data::short_number(ts)),
                        vec![(ts, lo), (ts, hi)],
                    ));
                }
                let angle = e[1].atan2(e[0]).to_degrees();
                let panel = Panel {
                    title: "Darcy velocity".into(),
                    subtitle: format!(
                        "superficial velocity of the cell, eqs 3.62-3.63; drive at {} deg",
                        poresph::data::short_number(angle)
                    ),
                    x_label: "time t (s)".into(),
                    y_label: "Darcy velocity (m/s)".into(),
                    loglog: false,
                    lines,
                };
                crate::plot::figure(p, &c.style()?, &[panel])?;
            }
            print(&result, c.json, crate::report::flow)
        }
        Analysis::Diffusivity(c) => {
            let rec = open(&c.recording)?;
            let scene = rec.scene()?;
            if rec.transport.is_empty() {
                return Err(BadInput(format!("{} has no /transport records: it is not a diffusion run (physics = \"diffusion\")", c.recording.display())).into());
            }
            let frame = analysis::transport_frame(&rec.transport)?;
            let mut w = analysis::window(&frame, c.from, c.to)?;
            write_outputs(&mut w, &c)?;
            let direct = scene
                .transport
                .as_ref()
                .is_some_and(|t| t.method == poresph::data::SolveMethod::Direct);
            let finished = rec
                .events
                .iter()
                .any(|e| e.kind == poresph::data::EventKind::Finished);
            let steady = rec
                .events
                .iter()
                .any(|e| e.kind == poresph::data::EventKind::Steady);
            let converged = steady || (direct && finished);
            let mut result = analysis::diffusivity(&w, converged, scene.steady_window)?
                .ok_or_else(|| window_error(&c, "d* records (is this a diffusivity problem?)"))?;
            if direct {
                result.last_change = None; // a direct solve has no history to converge over
            }
            if let Some(p) = &c.plot {
                let t = analysis::values(&w, "time")?;
                let lines = [
                    ("d*_xx", "d_xx"),
                    ("d*_yy", "d_yy"),
                    ("d*_xy", "d_xy"),
                    ("d*_yx", "d_yx"),
                ]
                .iter()
                .map(|(name, k)| Ok(Line::data(name, &t, &analysis::values(&w, k)?)))
                .collect::<Result<Vec<_>>>()?;
                let panel = Panel {
                    title: "Effective diffusivity".into(),
                    subtitle: "d* = effective over molecular diffusivity, eq 4.16, as the solution settles".into(),
                    x_label: "time t (s)".into(),
                    y_label: "d* (dimensionless)".into(),
                    loglog: false,
                    lines,
                };
                crate::plot::figure(p, &c.style()?, &[panel])?;
            }
            print(&result, c.json, crate::report::diffusivity)
        }
        Analysis::Ladder {
            recordings,
            target_error,
            json,
        } => ladder(&recordings, target_error, json),
        Analysis::Tortuosity(c) => tracer_analysis(TracerAnalysis::Tortuosity, c),
        Analysis::Seepage(c) => tracer_analysis(TracerAnalysis::Seepage, c),
        Analysis::Dispersion(c) => tracer_analysis(TracerAnalysis::Dispersion, c),
        Analysis::Cell(c) => {
            let rec = open(&c.recording)?;
            let m = rec.cell_problem.as_ref().ok_or_else(|| BadInput(format!("{} has no /cell_problem record: run a scene with transport.problem = \"cell\", or a plume with transport.asymptote = true", c.recording.display())))?;
            write_outputs(&mut analysis::cell_problem_frame(m)?, &c)?;
            let scene = rec.scene()?;
            let summary = analysis::cell_summary(m, scene.cell_peclet_length(), scene.is_channel());
            print(&summary, c.json, crate::report::cell)
        }
        Analysis::Carriers(c) => {
            let rec = open(&c.recording)?;
            let dx = rec.scene()?.dx;
            let mut rows = vec![];
            poresph::record::for_each_snapshot(&c.recording, c.from, c.to, |s| {
                if let poresph::record::Snapshot::Particles(p) = s {
                    rows.push(analysis::carrier_spacing(&p, dx));
                }
                Ok(())
            })?;
            if c.json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!("| t (s) | step | carriers | mean NN / dx | 1% | 5% | < dx/2 | still |");
                println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
                for r in &rows {
                    println!(
                        "| {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.2}% | {:.2}% |",
                        crate::report::sci(r.time),
                        r.step,
                        r.carriers,
                        r.mean,
                        r.p01,
                        r.p05,
                        100.0 * r.below_half,
                        100.0 * r.still
                    );
                }
            }
            Ok(())
        }
    }
}

#[derive(Clone, Copy)]
enum TracerAnalysis {
    Tortuosity,
    Seepage,
    Dispersion,
}

/// The analyses of /tracers: tortuosity, seepage, dispersion.
fn tracer_analysis(kind: TracerAnalysis, c: Common) -> Result<()> {
    let rec = open(&c.recording)?;
    let scene = rec.scene()?;
    let e = scene.drive_direction();
    let plume = rec.tracers.is_empty() && rec.diagnostics.iter().any(|d| d.plume.is_some());
    let (mom, from) = if plume {
        // a dispersion run: the concentration plume's moments (eqs 5.7-5.9), by default over
        // the second half of the plume phase, as `run --json` reports them
        if matches!(kind, TracerAnalysis::Tortuosity) {
            return Err(BadInput(format!("{}: tortuosity needs tracer trajectories; a dispersion run carries a concentration instead", c.recording.display())).into());
        }
        let f = analysis::plume_frame(&rec.diagnostics, e)?;
        let from = c.from.or(analysis::plume_default_from(&f)?);
        (f, from)
    } else if rec.tracers.is_empty() {
        return Err(BadInput(format!(
            "{} has no /tracers records: the scene tagged no tracers (give it a [tracers] table)",
            c.recording.display()
        ))
        .into());
    } else {
        (analysis::moments_frame(&rec.tracers)?, c.from)
    };
    let mut w = analysis::window(&mom, from, c.to)?;
    write_outputs(&mut w, &c)?;
    let t = analysis::values(&w, "time")?;
    let col = |name: &str| analysis::values(&w, name);
    const TOO_FEW: &str = "pair of /tracers records";
    match kind {
        TracerAnalysis::Tortuosity => {
            if let Some(p) = &c.plot {
                let panel = Panel {
                    title: "Tortuosity of the tracer paths".into(),
                    subtitle: "eq 5.16: mean path length over mean displacement along the drive"
                        .into(),
                    x_label: "time t (s)".into(),
                    y_label: "tortuosity (dimensionless)".into(),
                    loglog: false,
                    lines: vec![Line::data("tortuosity", &t, &col("tortuosity")?)],
                };
                crate::plot::figure(p, &c.style()?, &[panel])?;
            }
            print(
                &analysis::tortuosity(&w)?.ok_or_else(|| window_error(&c, "moved tracers"))?,
                c.json,
                crate::report::tortuosity,
            )
        }
        TracerAnalysis::Seepage => {
            if let Some(p) = &c.plot {
                let mut lines = Vec::new();
                let mut directions = vec![
                    ("along the drive, M1_L", "m1_L"),
                    ("across the drive, M1_T", "m1_T"),
                ];
                if w.column("m1_T2").is_ok() {
                    directions.push(("across the drive, M1_T2", "m1_T2"));
                }
                for (name, key) in directions {
                    let m = col(key)?;
                    lines.push(Line::data(name, &t, &m));
                    if let Some((v, b, _)) = analysis::linear_fit(&t, &m) {
                        lines.push(Line::fit(
                            &format!("fit: v_s = {} m/s", crate::report::sci(v)),
                            &t,
                            |x| v * x + b,
                        ));
                    }
                }
                let panel = Panel {
                    title: format!("Mean displacement of the {}", what(plume)),
                    subtitle: "first moment, eq 5.3; dashed: least-squares lines, whose slopes are the seepage velocity (eq 5.4)".into(),
                    x_label: "time t (s)".into(),
                    y_label: "first moment M1 (m)".into(),
                    loglog: false,
                    lines,
                };
                crate::plot::figure(p, &c.style()?, &[panel])?;
            }
            let diag = analysis::diagnostics_frame(&rec.diagnostics)?;
            print(
                &analysis::seepage(&w, &diag, &scene.drive_components(), scene.nominal_porosity)?
                    .ok_or_else(|| window_error(&c, TOO_FEW))?,
                c.json,
                crate::report::seepage,
            )
        }
        TracerAnalysis::Dispersion => {
            let mut d = analysis::dispersion(&w)?.ok_or_else(|| window_error(&c, TOO_FEW))?;
            let setup = scene.flow_setup();
            let source = setup.plume.filter(|_| plume);
            d.notes = analysis::dispersion_notes(&d, source.as_ref());
            let d_t = analysis::measured_d_t(&d, source.as_ref());
            // a withheld result is null in the JSON (NaN), with its note, as in the text
            d.d_t = d_t.unwrap_or(f64::NAN);
            // the running coefficient over the whole phase (to --to), against the cell problem
            let running = analysis::running_dispersion(
                &analysis::window(&mom, None, c.to)?,
                c.windows as usize,
            )?;
            let cell = rec.cell_problem.as_ref().map(|m| {
                analysis::cell_dispersion(m, scene.cell_peclet_length(), scene.is_channel()).d_l
            });
            let approach = analysis::approach(&running, cell, LEVELLED);
            if let Some(a) = &approach {
                d.notes.push(analysis::approach_note(a, LEVELLED));
            }
            if running.is_empty() {
                d.notes.push(format!(
                    "no running D_L(t): none of the {} windows holds 3 records (record more often, record.tracers_every, or ask for fewer windows, --windows)",
                    c.windows
                ));
            }
            if let Some(p) = &c.plot {
                let mut panels = dispersion_panels(&w, &d, d_t, plume)?;
                if !running.is_empty() {
                    panels.push(running_panel(&running, cell));
                }
                crate::plot::figure(p, &c.style()?, &panels)?;
            }
            // a plume's Pe, D/d0 and dispersivity, with v_s over the same window
            let diag = analysis::diagnostics_frame(&rec.diagnostics)?;
            let scales = match (
                source,
                analysis::seepage(&w, &diag, &scene.drive_components(), scene.nominal_porosity)?,
            ) {
                (Some(p), Some(v)) => analysis::plume_scales(&d, &v, &p),
                _ => None,
            };
            #[derive(serde::Serialize)]
            struct WithScales<'a> {
                #[serde(flatten)]
                dispersion: &'a analysis::Dispersion,
                #[serde(skip_serializing_if = "Option::is_none")]
                plume_scales: Option<poresph::data::PlumeScales>,
                running: &'a [analysis::RunningWindow],
                #[serde(skip_serializing_if = "Option::is_none")]
                approach: Option<analysis::Approach>,
            }
            let out = WithScales {
                dispersion: &d,
                plume_scales: scales,
                running: &running,
                approach,
            };
            print(&out, c.json, |x| {
                crate::report::dispersion(
                    x.dispersion,
                    x.plume_scales.as_ref(),
                    d_t,
                    x.running,
                    x.approach.as_ref(),
                )
            })
        }
    }
}

/// The running D_L is levelled off when its last three windows agree within this share.
const LEVELLED: f64 = 0.02;

/// The running D_L(t) over windows, with the cell problem's long-time value.
fn running_panel(running: &[analysis::RunningWindow], cell: Option<f64>) -> Panel {
    let mid: Vec<f64> = running.iter().map(|w| 0.5 * (w.from + w.to)).collect();
    let d: Vec<f64> = running.iter().map(|w| w.d_l).collect();
    let mut lines = vec![Line::data("D_L over each window", &mid, &d)];
    if let (Some(c), Some(a), Some(b)) = (cell, running.first(), running.last()) {
        lines.push(Line::guide(
            &format!("cell problem: {} m^2/s", crate::report::sci(c)),
            vec![(a.from, c), (b.to, c)],
        ));
    }
    Panel {
        title: "Running dispersion coefficient".into(),
        subtitle:
            "eq 5.6 over consecutive windows; levelled off when the last three agree within 2%"
                .into(),
        x_label: "time since release t - t0 (s)".into(),
        y_label: "D_L (m^2/s)".into(),
        loglog: false,
        lines,
    }
}

fn what(plume: bool) -> &'static str {
    if plume {
        "plume"
    } else {
        "tracers"
    }
}

/// The two views of a dispersion result on one time axis (time since tagging or release):
/// M2 with the least-squares lines whose half-slopes are D_L and D_T (eq 5.6), and the growth
/// of the spread on log-log axes with the eq 5.18 fit and the Fickian and ballistic slopes.
fn dispersion_panels(
    w: &polars::prelude::DataFrame,
    d: &analysis::Dispersion,
    d_t: Option<f64>,
    plume: bool,
) -> Result<Vec<Panel>> {
    let tr = analysis::values(w, "t_rel")?;
    let mut left = Vec::new();
    // D_T only where the source measures it (not a slab)
    let across = d_t.map(|d_t| ("across the drive, M2_T", "m2_T", d_t, "D_T"));
    // in 3D the second direction across (T2 of vector::drive_frame)
    let across_2 = d
        .d_t2
        .map(|d_t2| ("across the drive, M2_T2", "m2_T2", d_t2, "D_T2"));
    for (name, key, coeff, label) in
        std::iter::once(("along the drive, M2_L", "m2_L", d.d_l, "D_L"))
            .chain(across)
            .chain(across_2)
    {
        let m = analysis::values(w, key)?;
        left.push(Line::data(name, &tr, &m));
        if let Some((_, b, _)) = analysis::linear_fit(&tr, &m) {
            // the slope is 2 D by construction (d_from_m2 is half the same least-squares slope)
            left.push(Line::fit(
                &format!("fit: {label} = {} m^2/s", crate::report::sci(coeff)),
                &tr,
                |x| 2.0 * coeff * x + b,
            ));
        }
    }
    let since = if plume { "release" } else { "tagging" };
    let growth = analysis::values(w, "dm2_L")?;
    let positive: Vec<(f64, f64)> = tr
        .iter()
        .copied()
        .zip(growth.iter().copied())
        .filter(|(a, b)| *a > 0.0 && *b > 0.0)
        .collect();
    let mut right = vec![Line {
        name: format!("M2_L minus its value at {since}"),
        points: positive.clone(),
        kind: LineKind::Data,
    }];
    if let (Some(&(ta, ma)), Some(&(tb, _))) = (positive.first(), positive.last()) {
        // eq 5.18 through the same points it was fitted to: ln M = slope ln t + b
        let (lx, ly): (Vec<f64>, Vec<f64>) = positive.iter().map(|(a, b)| (a.ln(), b.ln())).unzip();
        if let Some((slope, b, _)) = analysis::linear_fit(&lx, &ly) {
            right.push(Line {
                name: format!("fit, eq 5.18: slope {slope:.2}"),
                points: positive
                    .iter()
                    .map(|&(t, _)| (t, (b + slope * t.ln()).exp()))
                    .collect(),
                kind: LineKind::Fit,
            });
        }
        for (k, label) in [(1.0, "slope 1: Fickian"), (2.0, "slope 2: ballistic")] {
            right.push(Line::guide(
                label,
                vec![(ta, ma), (tb, ma * (tb / ta).powf(k))],
            ));
        }
    }
    Ok(vec![
        Panel {
            title: format!("Spread of the {}", what(plume)),
            subtitle: format!(
                "eq 5.5; dashed: least squares over {} to {} s, slope 2 D (eq 5.6)",
                poresph::data::short_number(tr[0]),
                poresph::data::short_number(tr[tr.len() - 1])
            ),
            x_label: format!("time since {since} (s)"),
            y_label: "second moment M2 (m^2)".into(),
            loglog: false,
            lines: left,
        },
        Panel {
            title: "Growth of the spread".into(),
            subtitle: "eq 5.18 on log-log axes".into(),
            x_label: format!("time since {since} (s)"),
            y_label: "growth of M2_L (m^2)".into(),
            loglog: true,
            lines: right,
        },
    ])
}

/// `poresph study ...`: sweeps over many runs, each on one thread, `--jobs` at a time.
#[derive(Subcommand, Debug)]
pub enum Study {
    /// Error against wall time over resolution and the choices that trade cost for accuracy;
    /// writes speed-accuracy-CASE.csv, .png and .svg (error against wall time, log-log, the
    /// Pareto front circled).
    SpeedAccuracy {
        /// Which case; poiseuille, square-diffusivity and square-permeability by default.
        #[arg(long, value_enum)]
        case: Option<poresph::study::speed_accuracy::Case>,
        /// Runs of another code on the same case to chart beside ours, a CSV with columns
        /// series, across, particles, steps, wall_seconds, value ('#' starts a comment), e.g.
        /// benches/lbmpy/overlapping-disks.csv for --case image-permeability.
        #[arg(long, value_name = "CSV")]
        also: Option<PathBuf>,
        #[command(flatten)]
        opts: StudyOpts,
    },
    /// The known failure modes for a bounded number of steps, classified stable, noisy or
    /// unstable; writes stability.csv, stability-grid.csv and stability-grid.png/.svg (eq 3.47
    /// coefficient against kernel, coloured by outcome).
    Stability {
        /// Skip the coefficient-against-kernel grid.
        #[arg(long)]
        no_grid: bool,
        #[command(flatten)]
        opts: StudyOpts,
    },
    /// The long-time dispersion coefficients D_L/d0 and D_T/d0 of one cell against the Peclet
    /// number v_s l / d0 (l: the inclusion radius, or the plate spacing): one flow solve, then
    /// one cell problem per Pe; writes dispersion-pe-SCENE.csv, .png and .svg (log-log, with
    /// the pure-diffusion limit d* and the Taylor Pe^2 scaling drawn in).
    DispersionPe {
        /// A flow or dispersion scene, built-in or a file (the cell problem is added to it).
        #[arg(default_value = "dispersion-tensor-square")]
        scene: String,
        /// Peclet numbers, LO..HI, log-spaced.
        #[arg(long, default_value = "0.1..1000", value_parser = parse_pe_range)]
        pe: (f64, f64),
        /// Points of the curve, in [2, 200].
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(2..=200))]
        points: u32,
        /// Override a scene key (repeatable), as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Advection scheme of the cell problem (default: the scene's numerics.cell_advection).
        #[arg(long, value_enum)]
        advection: Option<AdvectionArg>,
        #[command(flatten)]
        opts: StudyOpts,
    },
}

/// `--advection` of `study dispersion-pe`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum AdvectionArg {
    Central,
    Positive,
}

/// `--pe LO..HI`: a range of Peclet numbers.
fn parse_pe_range(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("expected LO..HI (e.g. 0.1..1000); got {s}"))?;
    let lo: f64 = a
        .trim()
        .parse()
        .map_err(|_| format!("LO of --pe is not a number: {a}"))?;
    let hi: f64 = b
        .trim()
        .parse()
        .map_err(|_| format!("HI of --pe is not a number: {b}"))?;
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo && hi <= 1e6) {
        return Err(format!(
            "--pe must satisfy 0 < LO < HI <= 1e6; got {lo}..{hi}"
        ));
    }
    Ok((lo, hi))
}

/// Other codes' runs for `study speed-accuracy --also` (see its help for the columns).
fn read_other_runs(
    path: &std::path::Path,
) -> Result<Vec<poresph::study::speed_accuracy::OtherRun>> {
    use polars::prelude::{
        Column, CsvParseOptions, CsvReadOptions, DataType, Float64Chunked, SerReader,
    };
    let df = CsvReadOptions::default()
        .with_has_header(true)
        .with_parse_options(CsvParseOptions::default().with_comment_prefix(Some("#")))
        .try_into_reader_with_file_path(Some(path.to_path_buf()))
        .and_then(|r| r.finish())
        .map_err(anyhow::Error::from)
        .with_context(|| format!("--also {}: cannot read it as a CSV", path.display()))?;
    let col = |name: &str| -> Result<Column> {
        let c = df.column(name).map_err(anyhow::Error::from).with_context(|| {
            format!("--also {}: no column {name} (series, across, particles, steps, wall_seconds, value)", path.display())
        })?;
        Ok(if name == "series" {
            c.clone()
        } else {
            c.cast(&DataType::Float64)?
        })
    };
    let (series, across, particles, steps, wall, value) = (
        col("series")?,
        col("across")?,
        col("particles")?,
        col("steps")?,
        col("wall_seconds")?,
        col("value")?,
    );
    let (series, across, particles, steps, wall, value) = (
        series.str()?,
        across.f64()?,
        particles.f64()?,
        steps.f64()?,
        wall.f64()?,
        value.f64()?,
    );
    (0..df.height())
        .map(|i| {
            let num = |c: &Float64Chunked, name: &str| {
                c.get(i)
                    .filter(|v| v.is_finite() && *v >= 0.0)
                    .with_context(|| {
                        format!(
                            "--also {}: row {}: {name} must be a number >= 0",
                            path.display(),
                            i + 1
                        )
                    })
            };
            Ok(poresph::study::speed_accuracy::OtherRun {
                series: series
                    .get(i)
                    .with_context(|| {
                        format!("--also {}: row {}: no series", path.display(), i + 1)
                    })?
                    .to_string(),
                across: num(across, "across")? as u32,
                particles: num(particles, "particles")? as usize,
                steps: num(steps, "steps")? as u64,
                wall_seconds: num(wall, "wall_seconds")?,
                value: num(value, "value")?,
            })
        })
        .collect()
}

#[derive(Args, Debug)]
pub struct StudyOpts {
    /// Runs at a time (default: the core count).
    #[arg(long)]
    jobs: Option<usize>,
    /// Directory for the CSV files and charts.
    #[arg(long, default_value = "study")]
    out: PathBuf,
    /// A small version (three series, two coarse resolutions) for a quick look.
    #[arg(long)]
    quick: bool,
    /// Chart width and height in pixels, WIDTHxHEIGHT (the stability grid keeps its aspect).
    #[arg(long, value_name = "WxH", default_value = "1000x700", value_parser = parse_size)]
    size: (u32, u32),
    /// Scale every font of the charts (2 for a slide).
    #[arg(long, default_value_t = 1.0)]
    font_scale: f64,
}

impl StudyOpts {
    fn style(&self) -> Result<crate::plot::Style> {
        chart_style(self.size, self.font_scale)
    }
    fn jobs(&self) -> usize {
        self.jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
    }
    fn csv(&self, name: &str, df: &mut DataFrame) -> Result<PathBuf> {
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("cannot create {}", self.out.display()))?;
        let p = self.out.join(name);
        let mut f =
            std::fs::File::create(&p).with_context(|| format!("cannot create {}", p.display()))?;
        CsvWriter::new(&mut f).finish(df)?;
        Ok(p)
    }
}

pub fn study(s: Study) -> Result<()> {
    use poresph::study::{speed_accuracy as sa, stability as st};
    match s {
        Study::SpeedAccuracy { case, also, opts } => {
            let others = also.as_deref().map(read_other_runs).transpose()?;
            let cases = case.map_or_else(
                || {
                    vec![
                        sa::Case::Poiseuille,
                        sa::Case::SquareDiffusivity,
                        sa::Case::SquarePermeability,
                    ]
                },
                |c| vec![c],
            );
            for c in cases {
                let plan = sa::plan(c, opts.quick);
                let mut sweep = sa::run(c, &plan, opts.jobs(), &|m| eprintln!("{m}"));
                if let Some(o) = &others {
                    sa::add_other_runs(&mut sweep, o);
                }
                let csv = opts.csv(
                    &format!("speed-accuracy-{}.csv", c.name()),
                    &mut sa::speed_accuracy_frame(&sweep.rows)?,
                )?;
                let stem = opts.out.join(format!("speed-accuracy-{}", c.name()));
                let title = format!("{}: error against wall time", c.name());
                crate::plot::speed_accuracy(&stem, &title, &sweep.rows, &opts.style()?)?;
                println!(
                    "## {} (reference {:.6e} +- {:.1e}: {})",
                    c.name(),
                    sweep.reference,
                    sweep.reference_uncertainty,
                    sweep.reference_kind
                );
                println!(
                    "| series | across | particles | steps | wall s | value | error | Pareto |"
                );
                println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
                for r in &sweep.rows {
                    if r.failure.is_empty() {
                        println!(
                            "| {} | {} | {} | {} | {:.2} | {:.5e} | {:.3}% | {} |",
                            r.series,
                            r.across,
                            r.particles,
                            r.steps,
                            r.wall_seconds,
                            r.value,
                            100.0 * r.error,
                            if r.pareto { "yes" } else { "" }
                        );
                    } else {
                        println!(
                            "| {} | {} | | | | failed: {} | | |",
                            r.series, r.across, r.failure
                        );
                    }
                }
                println!(
                    "wrote {}, {}.png, {}.svg\n",
                    csv.display(),
                    stem.display(),
                    stem.display()
                );
            }
            Ok(())
        }
        Study::DispersionPe {
            scene,
            pe,
            points,
            sets,
            advection,
            opts,
        } => dispersion_pe(&scene, pe, points as usize, &sets, advection, &opts),
        Study::Stability { no_grid, opts } => {
            let modes = st::failure_modes();
            let results = st::run(&modes, opts.jobs(), &|r| {
                eprintln!("{}: {} at step {}", r.mode, r.outcome.name(), r.step)
            });
            let csv = opts.csv("stability.csv", &mut st::stability_frame(&results)?)?;
            println!("| failure mode | expected | outcome | step | detector |");
            println!("| --- | --- | --- | --- | --- |");
            for r in &results {
                println!(
                    "| {} | {} | {} | {} | {} |",
                    r.mode,
                    r.expected.name(),
                    r.outcome.name(),
                    r.step,
                    r.diagnostic.replace('|', "/")
                );
            }
            println!("wrote {}", csv.display());
            if !no_grid {
                let grid = st::coefficient_grid();
                let cases: Vec<st::Case> = grid.iter().map(|g| g.case.clone()).collect();
                let gr = st::run(&cases, opts.jobs(), &|r| {
                    eprintln!("{}: {} at step {}", r.overrides, r.outcome.name(), r.step)
                });
                let csv = opts.csv("stability-grid.csv", &mut st::stability_frame(&gr)?)?;
                let kernels = st::GRID_KERNELS;
                let cells: Vec<(f64, usize, st::Outcome)> = grid
                    .iter()
                    .zip(&gr)
                    .map(|(g, r)| (g.coeff, g.kernel, r.outcome))
                    .collect();
                let stem = opts.out.join("stability-grid");
                crate::plot::outcome_grid(
                    &stem,
                    "Poiseuille, 20 across, 0.5 s: eq 3.47 coefficient against kernel",
                    &cells,
                    &kernels,
                    &opts.style()?,
                )?;
                println!("\n| kernel | viscous_coeff | outcome | step | detector |");
                println!("| --- | --- | --- | --- | --- |");
                for (c, r) in cells.iter().zip(&gr) {
                    println!(
                        "| {} | {} | {} | {} | {} |",
                        kernels[c.1],
                        c.0,
                        r.outcome.name(),
                        r.step,
                        r.diagnostic.chars().take(90).collect::<String>()
                    );
                }
                println!(
                    "wrote {}, {}.png, {}.svg",
                    csv.display(),
                    stem.display(),
                    stem.display()
                );
            }
            Ok(())
        }
    }
}

fn dispersion_pe(
    scene: &str,
    pe: (f64, f64),
    points: usize,
    sets: &[String],
    advection: Option<AdvectionArg>,
    opts: &StudyOpts,
) -> Result<()> {
    use poresph::study::dispersion_pe as dp;
    let resolved = dp::cell_scene(scene, sets)?;
    let scheme = match advection {
        Some(AdvectionArg::Central) => poresph::data::AdvectionScheme::Central,
        Some(AdvectionArg::Positive) => poresph::data::AdvectionScheme::Positive,
        None => resolved.numerics.cell_advection,
    };
    let name = resolved.name.clone();
    let pes = dp::log_range(pe.0, pe.1, points);
    let sweep = dp::run(resolved, &pes, scheme, &|m| eprintln!("{m}"))?;
    let csv = opts.csv(
        &format!("dispersion-pe-{name}.csv"),
        &mut dp::frame(&sweep)?,
    )?;
    let stem = opts.out.join(format!("dispersion-pe-{name}"));
    let style = opts.style()?;
    let drawn = sweep.rows.iter().any(|r| r.reliable);
    if drawn {
        for ext in ["png", "svg"] {
            crate::plot::figure(
                &stem.with_extension(ext),
                &style,
                &[dispersion_pe_panel(&sweep)],
            )?;
        }
    }
    println!("{name}: v_s = {:.4e} m/s, l = {:.4e} m, {} carriers, {} advection; flow {:.1} s, cell problems {:.1} s", sweep.seepage_velocity, sweep.peclet_length, sweep.carriers, scheme.name(), sweep.flow_seconds, sweep.rows.iter().map(|r| r.solve_seconds).sum::<f64>());
    println!(
        "pure diffusion (Pe -> 0): d*_L = {:.5}, d*_T = {:.5}",
        sweep.d_star_l, sweep.d_star_t
    );
    println!("| Pe | D_L/d0 | D_T/d0 | grid Pe | |");
    println!("| --- | --- | --- | --- | --- |");
    for r in &sweep.rows {
        let flag = if !r.reliable {
            "unreliable: not drawn"
        } else if r.grid_peclet > poresph::run::GRID_PECLET_LIMITED {
            "resolution-limited"
        } else {
            ""
        };
        println!(
            "| {} | {:.5} | {:.5} | {:.3} | {flag} |",
            poresph::data::short_number(r.peclet),
            r.d_l_over_d0,
            r.d_t_over_d0,
            r.grid_peclet
        );
    }
    if let Some(r) = sweep
        .rows
        .iter()
        .find(|r| r.grid_peclet > poresph::run::GRID_PECLET_LIMITED)
    {
        println!("note: from Pe = {} on the grid Peclet number max |u| dx / d0 exceeds {}: those points are resolution-limited (several percent), and beyond {} not to be trusted (raise resolution.across and compare)", poresph::data::short_number(r.peclet), poresph::run::GRID_PECLET_LIMITED, poresph::run::GRID_PECLET_UNRELIABLE);
    }
    if drawn {
        println!(
            "wrote {}, {}.png, {}.svg",
            csv.display(),
            stem.display(),
            stem.display()
        );
    } else {
        println!("wrote {}; no chart: no point is reliable (grid Peclet number above {} everywhere: raise resolution.across)", csv.display(), poresph::run::GRID_PECLET_UNRELIABLE);
    }
    Ok(())
}

/// D_L/d0 and D_T/d0 against Pe with the pure-diffusion limit and the Taylor scaling.
fn dispersion_pe_panel(s: &poresph::study::dispersion_pe::PeSweep) -> crate::plot::Panel {
    use crate::plot::Line;
    let ok: Vec<&poresph::study::dispersion_pe::PeRow> =
        s.rows.iter().filter(|r| r.reliable).collect();
    let pe: Vec<f64> = ok.iter().map(|r| r.peclet).collect();
    let l: Vec<f64> = ok.iter().map(|r| r.d_l_over_d0).collect();
    let t: Vec<f64> = ok.iter().map(|r| r.d_t_over_d0).collect();
    let (lo, hi) = (s.rows[0].peclet, s.rows.last().map_or(1.0, |r| r.peclet));
    let top = l.iter().cloned().fold(0.0, f64::max);
    let mut lines = vec![
        Line::data("D_L / d0 (along the flow)", &pe, &l),
        Line::data("D_T / d0 (across)", &pe, &t),
    ];
    lines.push(Line::guide(
        &format!("pure diffusion d*_L = {:.3}", s.d_star_l),
        vec![(lo, s.d_star_l), (hi, s.d_star_l)],
    ));
    // the Taylor (Pe^2) growth of the low-Pe end, from its first point
    let a = (l[0] - s.d_star_l) / (pe[0] * pe[0]);
    if a > 0.0 {
        let taylor: Vec<(f64, f64)> = poresph::study::dispersion_pe::log_range(lo, hi, 60)
            .into_iter()
            .map(|p| (p, s.d_star_l + a * p * p))
            .filter(|&(_, y)| y <= 3.0 * top)
            .collect();
        lines.push(Line::guide("Taylor scaling d*_L + a Pe^2", taylor));
    }
    crate::plot::Panel {
        title: format!("{}: long-time dispersion against the Peclet number", s.scene),
        subtitle: format!("cell problem, {} advection, Pe = v_s l / d0 with l = {:.3e} m; points with grid Peclet > {} left out", s.advection.name(), s.peclet_length, poresph::run::GRID_PECLET_UNRELIABLE),
        x_label: "Pe = v_s l / d0".into(),
        y_label: "D / d0".into(),
        loglog: true,
        lines,
    }
}
