//! The `poresph` command line. Library errors are typed; they become exit codes here:
//! 2 for bad input, 3 for a run that went unstable, 4 for a recording that could not be
//! written, 128 + the signal for a run stopped by SIGTERM or SIGINT, 1 for anything else
//! (`sweep task` adds 75: the task is running in another process).

use anyhow::Result;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
mod commands;
mod image_cli;
mod plot;
mod report;
mod sweep_cli;
mod verify_cli;

use poresph::data::EventKind;
use poresph::run::session::{execute, resume_point, Progress, SessionError, Start, Summary};
use poresph::run::Observer;
use poresph::scene::{builtin_names, load_scene, DEFAULT_SCENE};
use poresph::{RunError, SceneError, Simulation};

#[derive(Parser)]
#[command(
    name = "poresph",
    version,
    about = "SPH for pore-scale flow through spatially periodic porous media"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene (a built-in name or a path to a .toml file; default: square-lattice).
    Run {
        /// A built-in scene name (`poresph scenes`) or a path to a .toml file.
        scene: Option<String>,
        /// Override a scene value by its dotted path, e.g. --set resolution.across=20
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Stop after this many steps.
        #[arg(long)]
        max_steps: Option<u64>,
        /// Print the final results as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Recording to write (default: recordings/SCENE-YYYYMMDD-HHMMSS.mcap).
        #[arg(long, value_name = "FILE.mcap")]
        out: Option<std::path::PathBuf>,
        /// Do not write a recording.
        #[arg(long, conflicts_with = "out")]
        no_record: bool,
        /// Continue the run recorded in REC from its last /particles snapshot (same scene, same
        /// numbers as an uninterrupted run). The new recording holds REC's messages up to that
        /// snapshot, then the continuation.
        #[arg(long, value_name = "REC", conflicts_with_all = ["scene", "set"])]
        resume: Option<std::path::PathBuf>,
    },
    /// Summarise a recording: channels, message counts, time range, scene.
    Info {
        /// The recording (.mcap) to read.
        recording: std::path::PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Rewrite a recording cut short by a crash or kill into a complete file (summary, indexes).
    Recover {
        /// The recording cut short.
        recording: std::path::PathBuf,
        /// The complete copy to write.
        out: std::path::PathBuf,
    },
    /// Compute results from a recording (reads only the file).
    Analyze {
        #[command(subcommand)]
        what: commands::Analysis,
    },
    /// Write a recording's snapshots in another tool's format.
    Export {
        #[command(subcommand)]
        format: ExportFormat,
    },
    /// Pictures of media: check one before a run, or make a sample.
    Image {
        #[command(subcommand)]
        action: image_cli::ImageAction,
    },
    /// Results to a requested accuracy: a ladder of resolutions (factors of sqrt 2 from the
    /// cheapest that shows convergence), Richardson extrapolation with the observed order and
    /// an error estimate for k (or its tensor), d* and the dispersion results.
    Converge {
        /// A built-in scene name or a path to a .toml file (default: square-lattice).
        scene: Option<String>,
        /// Override a scene value by its dotted path, e.g. --set geometry.porosity=0.4
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Relative error to reach, e.g. 1% or 0.01.
        #[arg(long, value_parser = parse_fraction)]
        target_error: f64,
        /// Most rungs to run, in [3, 8].
        #[arg(long, default_value_t = 5)]
        max_rungs: usize,
        #[command(flatten)]
        runs: ManyRuns,
    },
    /// A medium's transport properties from one command: the permeability tensor, the
    /// diffusivity tensor with the formation factor and tortuosity, and the long-time
    /// dispersion tensor at a Peclet number (three recorded runs of the medium's built-in
    /// scenes: volume or image, volume-diffusivity or image-diffusivity, and the cell problem).
    Characterize {
        /// A volume (.npy as np.save writes im[x, y, z], .raw with --set geometry.dims=[..], a
        /// TIFF stack, or a make: name) or a picture (PNG or TIFF) of one periodic cell.
        image: String,
        /// Side of one voxel (pixel), m.
        #[arg(long, visible_alias = "pixel-size")]
        voxel_size: f64,
        /// Peclet number v_s l / d0 of the dispersion tensor (l the scene's Peclet length: for
        /// a volume half its critical throat).
        #[arg(long, default_value_t = 10.0)]
        peclet: f64,
        /// Skip the dispersion run.
        #[arg(long)]
        no_dispersion: bool,
        /// Override a scene value in all three runs, e.g. --set resolution.across=20 or
        /// --set 'geometry.crop=[[0, 100], [0, 100], [0, 100]]'
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        runs: ManyRuns,
    },
    /// List the built-in scenes.
    Scenes,
    /// Scene files.
    Scene {
        #[command(subcommand)]
        action: SceneAction,
    },
    /// Studies over many runs: speed against accuracy, stability where methods fail.
    Study {
        #[command(subcommand)]
        what: commands::Study,
    },
    /// List the built-in sweeps (parameter studies of the report's tables).
    Sweeps,
    /// Parameter studies: plan a sweep file into tasks, run them here or as a Slurm job array,
    /// collect every result into one table.
    Sweep {
        #[command(subcommand)]
        action: sweep_cli::SweepAction,
    },
    /// Check the program against exact solutions and the report's tables: the quick tier
    /// (every physics, minutes), or --full (every published figure); exit status 1 when a case
    /// fails.
    Verify(verify_cli::VerifyArgs),
    /// Measure pair interactions and particle-steps per second.
    Bench {
        /// A built-in scene name or a path to a .toml file (default: square-lattice).
        scene: Option<String>,
        /// Override a scene value by its dotted path, e.g. --set resolution.across=20
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Timed steps per thread count.
        #[arg(long, default_value_t = 300)]
        steps: u64,
        /// Time the steps this many times in a row and report the median (with each time
        /// and the fastest), 1 to 100; not with --settle, which times one plume in each flow.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100))]
        repeat: u32,
        /// Thread counts to measure, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Dispersion scenes: run the flow this many simulated seconds first, then time the
        /// plume in the live flow and in the frozen flow (numerics.transport_flow) from there.
        #[arg(long, default_value_t = 0.0)]
        settle: f64,
        /// With --settle: simulated seconds of plume to time in each (the same for both, so
        /// that both spread over the same cells).
        #[arg(long, default_value_t = 0.4)]
        plume: f64,
    },
}

#[derive(Subcommand)]
enum ExportFormat {
    /// VTK XML PolyData for ParaView: DIR/particles-STEP.vtp for every /particles snapshot
    /// (velocity, pressure, density, mass, kind, id), DIR/concentration-STEP.vtp for every
    /// /concentration snapshot (one point per carrier and domain cell), and particles.pvd /
    /// concentration.pvd, the time series to open in ParaView; a voxel scene's cell as
    /// DIR/volume.vti (ImageData, cell array solid: 1 solid, 0 pore, as the run saw it).
    Vtk {
        /// The recording (.mcap) to read.
        recording: std::path::PathBuf,
        /// Only snapshots at or after this simulated time, s.
        #[arg(long)]
        from: Option<f64>,
        /// Only snapshots at or before this simulated time, s.
        #[arg(long)]
        to: Option<f64>,
        /// Folder to write (created if missing).
        #[arg(long, value_name = "DIR")]
        out: std::path::PathBuf,
    },
}

#[derive(Subcommand)]
enum SceneAction {
    /// Print a scene's TOML: a built-in one (a starting point for your own) or a file.
    Show {
        /// A built-in scene name (see `poresph scenes`) or a path to a .toml file.
        scene: String,
        /// Override a value by its dotted path (implies --resolved).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print the scene as the run will see it: validated, every default filled in.
        #[arg(long)]
        resolved: bool,
    },
    /// Every key a scene file takes: meaning, unit, type or choices, default.
    Keys {
        /// A Markdown table (as in docs/scenes.md) instead of text.
        #[arg(long)]
        markdown: bool,
    },
}

fn main() {
    // Rust ignores SIGPIPE, so printing into a closed pipe would panic; end quietly instead
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal before any thread starts
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    if let Err(e) = dispatch(cli) {
        let session = e.downcast_ref::<SessionError>();
        let bad_input = e.downcast_ref::<SceneError>().is_some()
            || e.downcast_ref::<poresph::record::RecordError>().is_some()
            || e.downcast_ref::<commands::BadInput>().is_some()
            || e.downcast_ref::<poresph::export::ExportError>().is_some()
            || e.downcast_ref::<poresph::sweep::collect::ReplayError>()
                .is_some()
            || e.downcast_ref::<poresph::sweep::SweepError>()
                .is_some_and(|s| !matches!(s, poresph::sweep::SweepError::Io(_)))
            || session.is_some_and(|s| !matches!(s, SessionError::Run(_)));
        let code = if let Some(c) = run_error(&e).and_then(RunError::exit_code) {
            c
        } else if bad_input {
            2
        } else if e.downcast_ref::<RunError>().is_some()
            || matches!(session, Some(SessionError::Run(_)))
        {
            3
        } else {
            1
        };
        // thiserror messages often quote their source already: print each cause once
        let mut text = e.to_string();
        for cause in e.chain().skip(1) {
            let c = cause.to_string();
            if !text.contains(&c) {
                text = format!("{text}: {c}");
            }
        }
        eprintln!("error: {text}");
        std::process::exit(code);
    }
}

/// SIGTERM (a scheduler's time limit) and SIGINT (Ctrl-C) stop the run before its next step,
/// its recording closed with a summary; a second SIGINT ends the process at once.
pub(crate) fn stop_on_signals() -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let flag = poresph::run::stop_flag();
    let asked = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGTERM, SIGINT] {
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, asked.clone())?;
        signal_hook::flag::register(sig, asked.clone())?;
        signal_hook::flag::register_usize(sig, flag.clone(), sig as usize)?;
    }
    Ok(())
}

/// The run error under `e`, if a run failed.
fn run_error(e: &anyhow::Error) -> Option<&RunError> {
    e.downcast_ref::<RunError>()
        .or(match e.downcast_ref::<SessionError>() {
            Some(SessionError::Run(r)) => Some(r),
            _ => None,
        })
}

fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(SceneError::invalid("--threads", "must be >= 1").into());
        }
        b = b.num_threads(n);
    }
    Ok(b.build()?)
}

/// "1%" or "0.01".
pub(crate) fn parse_fraction(s: &str) -> std::result::Result<f64, String> {
    let (v, scale) = match s.strip_suffix('%') {
        Some(p) => (p, 0.01),
        None => (s, 1.0),
    };
    v.trim()
        .parse::<f64>()
        .map(|x| x * scale)
        .map_err(|_| format!("expected a fraction (0.01) or a percentage (1%); got {s:?}"))
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Export {
            format:
                ExportFormat::Vtk {
                    recording,
                    from,
                    to,
                    out,
                },
        } => {
            let e = poresph::export::vtk(&recording, from, to, &out)?;
            let mut files: Vec<String> = e
                .collections
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            files.extend(e.volume.iter().map(|p| p.display().to_string()));
            eprintln!(
                "{}: {} particle and {} concentration snapshots{} written to {} (open {} in ParaView)",
                recording.display(),
                e.particles.len(),
                e.concentration.len(),
                if e.volume.is_some() { " and the volume" } else { "" },
                out.display(),
                files.join(" or ")
            );
            Ok(())
        }
        Command::Scenes => {
            let w = builtin_names().map(str::len).max().unwrap_or(0);
            println!("{:<w$}  {:<10}  description", "scene", "physics");
            for name in builtin_names() {
                let s = load_scene(name, &[])?;
                let physics = format!("{:?}", s.physics).to_lowercase();
                println!("{name:<w$}  {physics:<10}  {}", s.description);
            }
            Ok(())
        }
        Command::Scene {
            action:
                SceneAction::Show {
                    scene,
                    set,
                    resolved,
                },
        } => {
            if resolved || !set.is_empty() {
                print!("{}", load_scene(&scene, &set)?.to_toml());
            } else {
                print!("{}", poresph::scene::load_text(&scene)?);
            }
            Ok(())
        }
        Command::Scene {
            action: SceneAction::Keys { markdown },
        } => {
            print!(
                "{}",
                if markdown {
                    report::keys_markdown(&poresph::scene::scene_keys())
                } else {
                    report::keys_text(&poresph::scene::scene_keys())
                }
            );
            Ok(())
        }
        Command::Info { recording, json } => commands::info(&recording, json),
        Command::Sweeps => sweep_cli::sweeps(),
        Command::Sweep { action } => sweep_cli::sweep(action),
        Command::Verify(a) => verify_cli::verify(a),
        Command::Converge {
            scene,
            set,
            target_error,
            max_rungs,
            runs,
        } => {
            let name = scene.as_deref().unwrap_or(DEFAULT_SCENE);
            let out_dir = runs.folder(|| {
                format!(
                    "converge-{}",
                    load_scene(name, &set).map(|s| s.name).unwrap_or_default()
                )
            });
            let pool = pool(runs.threads)?;
            let mut progress = runs.progress();
            let ladder = pool.install(|| {
                poresph::study::converge::converge(
                    name,
                    &set,
                    target_error,
                    max_rungs,
                    out_dir.as_deref(),
                    &mut progress,
                )
            });
            progress.bar.finish_and_clear();
            let ladder = ladder?;
            if runs.json {
                println!("{}", serde_json::to_string_pretty(&ladder)?);
            } else {
                report::ladder(&ladder).print();
            }
            Ok(())
        }
        Command::Characterize {
            image,
            voxel_size,
            peclet,
            no_dispersion,
            set,
            runs,
        } => {
            let out_dir = runs.folder(|| {
                let stem = std::path::Path::new(image.split('?').next().unwrap_or(&image))
                    .file_stem()
                    .map_or("medium".to_string(), |s| {
                        s.to_string_lossy().replace(':', "-")
                    });
                format!("characterize-{stem}")
            });
            let request = poresph::study::characterize::Request {
                image,
                voxel_size,
                sets: set,
                peclet: (!no_dispersion).then_some(peclet),
                out_dir,
            };
            let pool = pool(runs.threads)?;
            let mut progress = runs.progress();
            stop_on_signals()?;
            let c = pool
                .install(|| poresph::study::characterize::characterize(&request, &mut progress));
            progress.bar.finish_and_clear();
            let c = c?;
            if runs.json {
                println!("{}", serde_json::to_string_pretty(&c)?);
            } else {
                report::characterization(&c);
            }
            Ok(())
        }
        Command::Image { action } => image_cli::image(action),
        Command::Analyze { what } => commands::analyze(what),
        Command::Study { what } => commands::study(what),
        Command::Recover { recording, out } => {
            let r = poresph::record::recover(&recording, &out)?;
            eprintln!(
                "{}: {} messages copied into {}{}",
                recording.display(),
                r.messages,
                out.display(),
                if r.source_complete {
                    " (the source was already complete)"
                } else {
                    " with a summary and indexes"
                }
            );
            Ok(())
        }
        Command::Run {
            scene,
            set,
            threads,
            max_steps,
            json,
            out,
            no_record,
            resume,
        } => {
            let start = match resume {
                Some(rec) => resume_point(&commands::open(&rec)?)?,
                None => {
                    let name = scene.as_deref().unwrap_or(DEFAULT_SCENE);
                    match (load_scene(name, &set), max_steps) {
                        // --max-steps is a stop condition too: a scene with none of its own
                        // takes it as time.max_steps (and records it). A scene that has one
                        // keeps its own, the flag only caps this run, so that a resumed run
                        // is not cut where the first one was.
                        (Err(SceneError::Invalid { field, .. }), Some(n)) if field == "time" => {
                            let mut set = set;
                            set.push(format!("time.max_steps={n}"));
                            Start::Fresh(load_scene(name, &set)?)
                        }
                        (scene, _) => Start::Fresh(scene?),
                    }
                }
            };
            let pool = pool(threads)?;
            let out = (!no_record).then(|| {
                out.unwrap_or_else(|| commands::default_recording_path(&start.scene().name))
            });
            let bar = ProgressBar::new_spinner();
            bar.set_style(
                ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").unwrap(),
            );
            let mut progress = CliProgress { bar, quiet: json };
            // a resumed run keeps the step cap its first part was given unless told otherwise
            let max_steps = match (max_steps, start.recorded_cap()) {
                (None, Some(cap)) => {
                    // said even under --json: the run is not the scene's whole run
                    progress.bar.suspend(|| eprintln!("{}: resuming with the recorded run's --max-steps {cap} (give --max-steps to change it)", start.scene().name));
                    Some(cap)
                }
                (given, _) => given,
            };
            stop_on_signals()?;
            let summary = pool.install(|| execute(start, max_steps, out.as_deref(), &mut progress));
            progress.bar.finish_and_clear();
            match summary? {
                Summary::Flow(s) if !json => report::flow(&s).print(),
                Summary::Diffusion(s) if !json => report::diffusion(&s).print(),
                s => println!("{}", serde_json::to_string_pretty(&s)?),
            }
            Ok(())
        }
        Command::Bench {
            scene,
            set,
            steps,
            repeat,
            threads,
            settle,
            plume,
        } => {
            if repeat > 1 && settle > 0.0 {
                return Err(commands::BadInput(format!(
                    "--repeat {repeat} with --settle {settle}: a --settle bench times one plume in the live and one in the frozen flow; give --repeat 1 (the default) or leave out --settle"
                ))
                .into());
            }
            let name = scene.as_deref().unwrap_or(DEFAULT_SCENE);
            let resolved = load_scene(name, &set)?;
            let timing = poresph::run::bench::Timing {
                steps,
                repeats: repeat,
            };
            for &t in &threads {
                let pool = pool(Some(t))?;
                print!(
                    "{}",
                    pool.install(|| poresph::run::bench::bench(
                        &resolved, timing, t, settle, plume
                    ))?
                );
            }
            Ok(())
        }
    }
}

/// The progress line on stderr, and the lines a run reports (unless `--json`).
/// The options of a command that runs several recorded runs (`converge`, `characterize`).
#[derive(clap::Args, Debug)]
struct ManyRuns {
    /// Directory for the runs' recordings (default: recordings/COMMAND-NAME-TIME).
    #[arg(long)]
    out_dir: Option<std::path::PathBuf>,
    /// Do not record the runs.
    #[arg(long, conflicts_with = "out_dir")]
    no_record: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

impl ManyRuns {
    /// The recordings' folder: `--out-dir`, else recordings/`name`-TIME; None with `--no-record`.
    fn folder(&self, name: impl FnOnce() -> String) -> Option<std::path::PathBuf> {
        (!self.no_record).then(|| {
            self.out_dir
                .clone()
                .unwrap_or_else(|| commands::default_recording_path(&name()).with_extension(""))
        })
    }

    /// The progress line, quiet under `--json`.
    fn progress(&self) -> CliProgress {
        let bar = ProgressBar::new_spinner();
        bar.set_style(ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}").unwrap());
        CliProgress {
            bar,
            quiet: self.json,
        }
    }
}

struct CliProgress {
    bar: ProgressBar,
    quiet: bool,
}

impl<const D: usize> Observer<Simulation<D>> for CliProgress
where
    Simulation<D>: poresph::run::Solver<Record = poresph::data::Diagnostics>,
{
    fn step(&mut self, _sim: &Simulation<D>, d: Option<&poresph::data::Diagnostics>) {
        if let Some(d) = d {
            let v: Vec<String> = d
                .darcy_velocity
                .iter()
                .map(|c| format!("{c:.4e}"))
                .collect();
            self.bar.set_message(format!(
                "step {} t = {:.4e} s  v = ({}) m/s  u_max = {:.3e}  drho = {:.2}%",
                d.step,
                d.time,
                v.join(", "),
                d.u_max,
                100.0 * d.max_density_deviation
            ));
            self.bar.tick();
        }
    }
    fn status(&self) -> poresph::solver::Status {
        self.solve_status()
    }
    fn event(&mut self, sim: &Simulation<D>, kind: EventKind, message: &str) {
        if kind == EventKind::Warning {
            self.say(format!("warning: {message}"));
        } else if !self.quiet
            && matches!(
                kind,
                EventKind::Steady
                    | EventKind::TracersTagged
                    | EventKind::FlowFrozen
                    | EventKind::SourceReleased
            )
        {
            self.say(format!(
                "t = {} s: [{}] {message}",
                poresph::data::short_number(sim.time),
                kind.label()
            ));
        }
    }
}

impl CliProgress {
    /// A long solve's progress on the progress line.
    fn solve_status(&self) -> poresph::solver::Status {
        let bar = self.bar.clone();
        poresph::solver::Status::new(move |line| bar.set_message(line.to_string()))
    }
    /// A line above the progress bar; to stderr as it is when the bar is hidden (stderr not a
    /// terminal: a log file, a batch job), where indicatif would drop it.
    fn say(&self, line: String) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }
}

impl<const D: usize> Observer<poresph::solver::DiffusionSim<D>> for CliProgress {
    fn status(&self) -> poresph::solver::Status {
        self.solve_status()
    }
}

impl Progress for CliProgress {
    fn line(&mut self, text: &str) {
        if !self.quiet {
            self.bar.suspend(|| eprintln!("{text}"));
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// `--help` stands alone: every subcommand, argument and option says what it is.
    #[test]
    fn every_argument_and_option_is_described() {
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for a in cmd.get_arguments() {
                let id = a.get_id().as_str();
                if id != "help"
                    && id != "version"
                    && a.get_help().is_none()
                    && a.get_long_help().is_none()
                {
                    missing.push(format!("{path} {id}"));
                }
            }
            for sub in cmd.get_subcommands() {
                if sub.get_about().is_none() && sub.get_name() != "help" {
                    missing.push(format!("{path} {}", sub.get_name()));
                }
                walk(sub, &format!("{path} {}", sub.get_name()), missing);
            }
        }
        let mut missing = Vec::new();
        walk(&super::Cli::command(), "poresph", &mut missing);
        assert!(missing.is_empty(), "undescribed in --help: {missing:?}");
    }
}
