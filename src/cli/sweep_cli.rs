//! `poresph sweeps` and `poresph sweep ...`: parameter studies planned, run here a few tasks
//! at a time or as a Slurm job array, and collected into one table.

use anyhow::{Context, Result};
use clap::Subcommand;
use indicatif::{ProgressBar, ProgressStyle};
use polars::prelude::*;
use poresph::sweep::{self, collect, slurm, task, Status};
use std::path::{Path, PathBuf};

#[derive(Subcommand)]
pub enum SweepAction {
    /// Print a sweep file: a built-in one (a starting point for your own) or a file.
    Show {
        /// A built-in sweep name (`poresph sweeps`) or a path to a .toml file.
        sweep: String,
    },
    /// Expand a sweep into one resolved scene per task and a manifest (every task's scene is
    /// checked first: a bad value stops the plan before anything is written).
    Plan {
        /// A built-in sweep name or a path to a sweep .toml file.
        sweep: String,
        /// The folder to plan into (created; a folder holding the same plan is kept).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Run the tasks not yet done here, --jobs at a time (the cores split among them); a task
    /// cut short resumes from its recording.
    Run {
        /// The planned sweep folder.
        dir: PathBuf,
        /// Tasks running at once, >= 1.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
    },
    /// Run one task of a planned sweep (what each Slurm array index runs).
    Task {
        /// The planned sweep folder.
        dir: PathBuf,
        /// The task id (0-based, as in the manifest).
        id: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Write a Slurm job-array script over the tasks not yet done (DIR/slurm.sh); with
    /// --submit, submit it with sbatch and print the job id.
    Slurm {
        /// The planned sweep folder (on a file system the compute nodes share).
        dir: PathBuf,
        /// Slurm partition (default: the cluster's).
        #[arg(long)]
        partition: Option<String>,
        /// Time limit per task, in Slurm's format (e.g. 30:00 or 1-00:00:00).
        #[arg(long)]
        time: Option<String>,
        /// CPUs per task (its worker threads), >= 1.
        #[arg(long, default_value_t = 1)]
        cpus_per_task: u32,
        /// Most tasks running at once.
        #[arg(long)]
        max_running: Option<u32>,
        /// Submit the script with sbatch.
        #[arg(long)]
        submit: bool,
    },
    /// Gather every task into one table: status, message, the axis values and the results
    /// replayed from each recording (the `run --json` names, nested keys joined by dots).
    Collect {
        /// The planned sweep folder.
        dir: PathBuf,
        /// Write the table to a CSV file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Write the table to a Parquet file.
        #[arg(long, value_name = "FILE")]
        parquet: Option<PathBuf>,
        /// Draw one result against one axis (one line per value of the other axes, the exact
        /// curve where there is one) to a PNG or SVG file.
        #[arg(long, value_name = "FILE.png|FILE.svg")]
        plot: Option<PathBuf>,
        /// The axis along x of --plot (default: the sweep file's [plot] x, else the first
        /// numeric axis, else a crop's sub-volume side).
        #[arg(long, value_name = "KEY")]
        x: Option<String>,
        /// The results along y of --plot, one panel each (comma-separated; default: the sweep
        /// file's [plot] y, else permeability, d_star.xx or D_L, whichever the table has).
        #[arg(long, value_name = "KEY[,KEY...]", value_delimiter = ',')]
        y: Vec<String>,
    },
}

pub fn sweeps() -> Result<()> {
    let w = sweep::builtin_names().map(str::len).max().unwrap_or(0);
    println!("{:<w$}  {:>5}  description", "sweep", "tasks");
    for name in sweep::builtin_names() {
        let (description, tasks) = sweep::outline(sweep::builtin_text(name).unwrap_or_default())?;
        println!("{name:<w$}  {tasks:>5}  {description}");
    }
    Ok(())
}

pub fn sweep(action: SweepAction) -> Result<()> {
    match action {
        SweepAction::Show { sweep } => {
            print!("{}", sweep::load_sweep_text(&sweep)?.1);
            Ok(())
        }
        SweepAction::Plan { sweep, out } => {
            let m = sweep::plan(&sweep, &out)?;
            let pending = sweep::pending(&out, &m).len();
            eprintln!(
                "{}: {} tasks planned in {} ({} not done); axes {}",
                m.name,
                m.tasks.len(),
                out.display(),
                pending,
                m.axes.join(", ")
            );
            eprintln!(
                "next: poresph sweep run {} --jobs 2   or   poresph sweep slurm {} --submit",
                out.display(),
                out.display()
            );
            Ok(())
        }
        SweepAction::Run { dir, jobs } => {
            if !run(&dir, jobs)? {
                eprintln!("see each task's log (tasks/NNNN/log.txt); run `poresph sweep run {}` again to resume the unfinished", dir.display());
                std::process::exit(3);
            }
            Ok(())
        }
        SweepAction::Task { dir, id, threads } => {
            let pool = crate::pool(threads)?;
            crate::stop_on_signals()?;
            match pool.install(|| task::run_task(&dir, id))? {
                task::Ran::Skipped => {
                    eprintln!("task {id}: done already");
                    Ok(())
                }
                task::Ran::Busy => {
                    eprintln!("task {id}: another process is running it (it holds the task's lock); left to it");
                    std::process::exit(BUSY)
                }
                task::Ran::Ran(o) => {
                    eprintln!(
                        "task {id}: {} ({:.1} s){}",
                        o.status.name(),
                        o.wall_seconds,
                        if o.message.is_empty() {
                            String::new()
                        } else {
                            format!(": {}", o.message)
                        }
                    );
                    match o.status {
                        Status::Ok => Ok(()),
                        s => std::process::exit(exit_code(s)),
                    }
                }
            }
        }
        SweepAction::Slurm {
            dir,
            partition,
            time,
            cpus_per_task,
            max_running,
            submit,
        } => {
            if cpus_per_task == 0 {
                return Err(
                    crate::commands::BadInput("--cpus-per-task must be >= 1".into()).into(),
                );
            }
            if max_running == Some(0) {
                return Err(crate::commands::BadInput("--max-running must be >= 1".into()).into());
            }
            let dir = std::fs::canonicalize(&dir)
                .with_context(|| format!("no sweep folder {}", dir.display()))?;
            let m = sweep::read_manifest(&dir)?;
            let pending = sweep::pending(&dir, &m);
            if pending.is_empty() {
                eprintln!(
                    "{}: every task is done; nothing to submit (collect: poresph sweep collect {})",
                    m.name,
                    dir.display()
                );
                return Ok(());
            }
            let exe = std::env::current_exe()?;
            let opts = slurm::ArrayOptions {
                partition,
                time,
                cpus_per_task,
                max_running,
            };
            let script = slurm::script(&dir, &m.name, &pending, &exe, &opts);
            std::fs::create_dir_all(dir.join("logs"))?;
            let path = dir.join("slurm.sh");
            std::fs::write(&path, &script)?;
            eprintln!(
                "{}: job array over {} of {} tasks written to {}",
                m.name,
                pending.len(),
                m.tasks.len(),
                path.display()
            );
            if submit {
                let jobs_file = dir.join("slurm-jobs.txt");
                if let Some(active) = active_jobs(&jobs_file) {
                    return Err(crate::commands::BadInput(format!("job {active} of this sweep is still queued or running: wait for it (squeue -j {active}) or cancel it (scancel {active}) before submitting again")).into());
                }
                let out = std::process::Command::new("sbatch")
                    .arg("--parsable")
                    .arg(&path)
                    .current_dir(&dir)
                    .output()
                    .context("cannot run sbatch (is Slurm installed here?)")?;
                if !out.status.success() {
                    anyhow::bail!(
                        "sbatch refused the job array: {}",
                        String::from_utf8_lossy(&out.stderr).trim()
                    );
                }
                let id = String::from_utf8_lossy(&out.stdout)
                    .trim()
                    .split(';')
                    .next()
                    .unwrap_or_default()
                    .to_string();
                let mut jobs = std::fs::read_to_string(&jobs_file).unwrap_or_default();
                jobs += &format!("{id}\n");
                std::fs::write(&jobs_file, jobs)?;
                println!("{id}");
                eprintln!("submitted job {id}: {} array tasks (squeue -j {id}; then poresph sweep collect {})", pending.len(), dir.display());
            }
            Ok(())
        }
        SweepAction::Collect {
            dir,
            csv,
            parquet,
            plot,
            x,
            y,
        } => {
            let mut df = collect::collect(&dir)?;
            if let Some(p) = &csv {
                let mut f = std::fs::File::create(p)
                    .with_context(|| format!("cannot create {}", p.display()))?;
                CsvWriter::new(&mut f).finish(&mut df)?;
            }
            if let Some(p) = &parquet {
                let f = std::fs::File::create(p)
                    .with_context(|| format!("cannot create {}", p.display()))?;
                ParquetWriter::new(f).finish(&mut df)?;
            }
            if let Some(p) = &plot {
                let m = sweep::read_manifest(&dir)?;
                let spec = m
                    .plot
                    .clone()
                    .unwrap_or(sweep::PlotSpec { x: None, y: vec![] });
                let x = x.or(spec.x);
                let ys: Vec<Option<String>> = match (y.is_empty(), spec.y.is_empty()) {
                    (false, _) => y.into_iter().map(Some).collect(),
                    (true, false) => spec.y.into_iter().map(Some).collect(),
                    (true, true) => vec![None],
                };
                let mut panels = ys
                    .iter()
                    .map(|y| panel(&df, &dir, &m, x.as_deref(), y.as_deref()))
                    .collect::<Result<Vec<_>>>()?;
                if panels.len() > 1 {
                    // side by side, a panel has no room for the sweep's line of description
                    panels.iter_mut().for_each(|p| p.subtitle.clear());
                }
                crate::plot::figure(p, &crate::plot::Style::default(), &panels)?;
            }
            if csv.is_none() && parquet.is_none() && plot.is_none() {
                std::env::set_var("POLARS_FMT_MAX_COLS", "12");
                std::env::set_var("POLARS_FMT_MAX_ROWS", "50");
                println!("{df}");
            }
            let statuses = df.column("status")?.str()?.iter().flatten().fold(
                std::collections::BTreeMap::<String, usize>::new(),
                |mut m, s| {
                    *m.entry(s.to_string()).or_default() += 1;
                    m
                },
            );
            eprintln!(
                "{} tasks: {}",
                df.height(),
                statuses
                    .iter()
                    .map(|(s, n)| format!("{n} {s}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            Ok(())
        }
    }
}

/// The exit code of `sweep task` when another process holds the task (EX_TEMPFAIL).
const BUSY: i32 = 75;

/// The exit code of `sweep task` per outcome, as `run` would give it.
fn exit_code(s: Status) -> i32 {
    match s {
        Status::Ok => 0,
        Status::BadInput => 2,
        Status::Unstable => 3,
        Status::Failed => 4,
        Status::Killed => 143,
        Status::Running => 1,
    }
}

/// A job of this sweep still known to the scheduler, if any.
fn active_jobs(jobs_file: &Path) -> Option<String> {
    let ids: Vec<String> = std::fs::read_to_string(jobs_file)
        .ok()?
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(String::from)
        .collect();
    if ids.is_empty() {
        return None;
    }
    let out = std::process::Command::new("squeue")
        .args(["-h", "-o", "%F", "-j", &ids.join(",")])
        .output()
        .ok()?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .map(String::from)
}

/// The tasks not done, --jobs at a time, each a `poresph sweep task` process writing its log;
/// SIGINT/SIGTERM stop the children cleanly (their recordings closed) and end the sweep.
/// True when every task ended ok.
pub fn run(dir: &Path, jobs: usize) -> Result<bool> {
    if jobs == 0 {
        return Err(crate::commands::BadInput("--jobs must be >= 1".into()).into());
    }
    let m = sweep::read_manifest(dir)?;
    let pending = sweep::pending(dir, &m);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // fewer tasks than jobs: the cores go to the tasks there are (results do not depend on it)
    let jobs = jobs.min(pending.len().max(1));
    let threads = (cores / jobs).max(1);
    let exe = std::env::current_exe()?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let bar = ProgressBar::new(m.tasks.len() as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} tasks [{elapsed_precise}, eta {eta}] {msg}",
        )
        .unwrap(),
    );
    bar.set_position((m.tasks.len() - pending.len()) as u64);
    eprintln!(
        "{}: {} of {} tasks to run, {jobs} at a time with {threads} threads each",
        m.name,
        pending.len(),
        m.tasks.len()
    );
    let mut queue = pending.into_iter();
    let mut running: Vec<(usize, std::process::Child)> = vec![];
    let mut ended: std::collections::BTreeMap<&'static str, usize> = Default::default();
    let mut signalled = false;
    loop {
        let stopping = stop.load(std::sync::atomic::Ordering::SeqCst);
        if stopping && !signalled {
            for (_, c) in &running {
                // SAFETY: kill(2) on a child's pid with a valid signal number
                unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            }
            signalled = true;
        }
        while !stopping && running.len() < jobs {
            let Some(id) = queue.next() else { break };
            running.push((id, spawn_task(&exe, dir, &m.tasks[id], threads)?));
        }
        if running.is_empty() {
            break;
        }
        let mut i = 0;
        while i < running.len() {
            if let Some(status) = running[i].1.try_wait()? {
                let (id, _) = running.remove(i);
                let t = &m.tasks[id];
                let outcome = sweep::read_outcome(dir, t);
                let name = match (
                    &outcome,
                    std::os::unix::process::ExitStatusExt::signal(&status),
                ) {
                    _ if status.code() == Some(BUSY) => "busy elsewhere",
                    (Some(o), None) if o.status != Status::Running => o.status.name(),
                    (_, sig) => {
                        let (status, why) = match sig {
                            Some(s) => (Status::Killed, format!("killed by signal {s}")),
                            None => (
                                Status::Failed,
                                format!(
                                    "ended with {status} before writing its outcome (see {})",
                                    t.log
                                ),
                            ),
                        };
                        task::write_outcome(dir, t, status, why, 0.0)?;
                        status.name()
                    }
                };
                *ended.entry(name).or_default() += 1;
                bar.inc(1);
                bar.set_message(
                    ended
                        .iter()
                        .map(|(s, n)| format!("{n} {s}"))
                        .collect::<Vec<_>>()
                        .join(", "),
                );
            } else {
                i += 1;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    bar.finish_and_clear();
    let not_ok: usize = ended
        .iter()
        .filter(|(s, _)| **s != "ok")
        .map(|(_, n)| n)
        .sum();
    let left = sweep::pending(dir, &m).len();
    eprintln!(
        "{}: {} ran ({}); {left} of {} tasks not done",
        m.name,
        ended.values().sum::<usize>(),
        ended
            .iter()
            .map(|(s, n)| format!("{n} {s}"))
            .collect::<Vec<_>>()
            .join(", "),
        m.tasks.len()
    );
    Ok(not_ok == 0 && left == 0)
}

fn spawn_task(
    exe: &Path,
    dir: &Path,
    t: &sweep::Task,
    threads: usize,
) -> Result<std::process::Child> {
    let log_path = dir.join(&t.log);
    let log = std::fs::File::create(&log_path)
        .with_context(|| format!("cannot create {}", log_path.display()))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(["sweep", "task"])
        .arg(dir)
        .arg(t.id.to_string())
        .args(["--threads", &threads.to_string()])
        .stdin(std::process::Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    {
        use std::os::unix::process::CommandExt;
        // a group of its own: a Ctrl-C at the terminal reaches the sweep alone, which passes on
        // one SIGTERM (a second signal would end a task before it closes its recording)
        cmd.process_group(0);
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::process::CommandExt;
        // SAFETY: prctl is async-signal-safe; a task dies with the sweep that started it
        // (a SIGKILLed `sweep run` leaves no orphan writing its task's files)
        unsafe {
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                Ok(())
            });
        }
    }
    Ok(cmd.spawn()?)
}

/// The exact value of result `y` for a task whose scene is `s` at porosity `n`, where the
/// project has one: d* of square and staggered arrays of circles (Rayleigh), of hexagonal ones
/// (Perrins); k of the square array (Sangani-Acrivos, k = L^2 / drag, n >= 0.25).
fn exact_value(s: &poresph::Resolved, y: &str, n: f64) -> Option<(f64, &'static str)> {
    use poresph::scene::{Lattice, Shape};
    let circles = !s.inclusions.is_empty()
        && s.inclusions
            .iter()
            .all(|c| matches!(c.shape, Shape::Circle { .. }));
    if !circles {
        return None;
    }
    match (y, s.lattice) {
        (
            "d_star.xx" | "d_star.yy" | "principal.0" | "principal.1",
            Lattice::Square | Lattice::Staggered,
        ) => Some((poresph::exact::rayleigh_square_d_star(n), "Rayleigh")),
        ("d_star.xx" | "d_star.yy" | "principal.0" | "principal.1", Lattice::Hexagonal) => {
            Some((poresph::exact::perrins_hexagonal_d_star(n), "Perrins"))
        }
        ("permeability" | "permeability_tensor.xx" | "permeability_tensor.yy", Lattice::Square) => {
            Some((
                s.lx * s.lx / poresph::exact::sangani_acrivos_square_drag(1.0 - n)?,
                "Sangani-Acrivos",
            ))
        }
        _ => None,
    }
}

/// One result against one axis, a line per value of the other axes, the exact curve where the
/// project has one: Rayleigh / Perrins for d* of the arrays, Sangani-Acrivos for k of the
/// square array (against porosity), eq 5.14 for Taylor dispersion.
fn panel(
    df: &DataFrame,
    dir: &Path,
    m: &sweep::Manifest,
    x: Option<&str>,
    y: Option<&str>,
) -> Result<crate::plot::Panel> {
    use crate::plot::Line;
    let has = |k: &str| df.column(k).is_ok();
    let numeric = |k: &str| df.column(k).is_ok_and(|c| c.dtype() == &DataType::Float64);
    let crop_side = format!("{}.side", collect::CROP_AXIS);
    let x = match x {
        Some(k) => k.to_string(),
        None => m
            .axes
            .iter()
            .find(|k| numeric(k))
            .cloned()
            .or_else(|| numeric(&crop_side).then(|| crop_side.clone()))
            .ok_or_else(|| {
                crate::commands::BadInput(
                    "--plot: no numeric axis to draw against; give --x KEY".into(),
                )
            })?,
    };
    let y = match y {
        Some(k) => k.to_string(),
        None => ["permeability", "d_star.xx", "D_L"]
            .into_iter()
            .find(|k| has(k))
            .map(String::from)
            .ok_or_else(|| {
                crate::commands::BadInput(
                    "--plot: give --y KEY (a numeric column of the table)".into(),
                )
            })?,
    };
    for k in [&x, &y] {
        if !numeric(k) {
            let cols: Vec<String> = df
                .get_column_names()
                .iter()
                .filter(|c| numeric(c))
                .map(|c| c.to_string())
                .collect();
            return Err(crate::commands::BadInput(format!(
                "--plot: '{k}' is not a numeric column of the table; numeric columns: {}",
                cols.join(", ")
            ))
            .into());
        }
    }
    let xs = poresph::analysis::values(df, &x)?;
    let ys = poresph::analysis::values(df, &y)?;
    // an axis drawn through a column derived from it (a crop through its side) is no line
    let others: Vec<&String> = m
        .axes
        .iter()
        .filter(|k| **k != x && !x.starts_with(&format!("{k}.")))
        .collect();
    let label = |i: usize| -> String {
        others
            .iter()
            .map(|k| {
                df.column(k)
                    .ok()
                    .and_then(|c| c.get(i).ok())
                    .map_or(String::new(), |v| {
                        format!("{k} = {}", v.to_string().trim_matches('"'))
                    })
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut groups: Vec<(String, Vec<(f64, f64)>, Vec<usize>)> = vec![];
    for i in 0..df.height() {
        if !(xs[i].is_finite() && ys[i].is_finite()) {
            continue;
        }
        let l = label(i);
        match groups.iter_mut().find(|g| g.0 == l) {
            Some(g) => {
                g.1.push((xs[i], ys[i]));
                g.2.push(i);
            }
            None => groups.push((l, vec![(xs[i], ys[i])], vec![i])),
        }
    }
    let mut lines = vec![];
    for (name, mut pts, rows) in groups {
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (px, py): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
        let shown = if name.is_empty() {
            y.clone()
        } else {
            name.clone()
        };
        lines.push(Line::data(&shown, &px, &py));
        // the exact values where the project has them, from each task's resolved scene
        if x == "geometry.porosity" {
            let mut e: Vec<(f64, f64)> = vec![];
            let mut which = "";
            for &i in &rows {
                let t = &m.tasks[i];
                let Ok(text) = std::fs::read_to_string(dir.join(&t.scene_file)) else {
                    continue;
                };
                let Ok(scene) = poresph::scene::parse_scene(&text, &[]) else {
                    continue;
                };
                if let Some((v, w)) = exact_value(&scene, &y, xs[i]) {
                    e.push((xs[i], v));
                    which = w;
                }
            }
            if !e.is_empty() {
                e.sort_by(|a, b| a.0.total_cmp(&b.0));
                lines.push(Line::guide(
                    &format!(
                        "{which}{}",
                        if name.is_empty() {
                            String::new()
                        } else {
                            format!(" ({name})")
                        }
                    ),
                    e,
                ));
            }
        }
        if y == "plume_scales.D_L_over_d0" && has("plume_scales.peclet") {
            let pe = poresph::analysis::values(df, "plume_scales.peclet")?;
            let mut e: Vec<(f64, f64)> = rows
                .iter()
                .map(|&i| (xs[i], poresph::exact::taylor_dispersion(pe[i])))
                .collect();
            e.sort_by(|a, b| a.0.total_cmp(&b.0));
            lines.push(Line::guide("eq 5.14: 1 + Pe^2 / 210", e));
        }
    }
    let loglog = y == "permeability" && x == "geometry.porosity";
    Ok(crate::plot::Panel {
        title: format!("{}: {y} against {x}", m.name),
        subtitle: m.description.clone(),
        x_label: with_unit(&x),
        y_label: with_unit(&y),
        loglog,
        lines,
    })
}

/// An axis label: the key, with its unit where the key says it.
fn with_unit(key: &str) -> String {
    let unit = match key {
        "permeability" => "m^2",
        "D_L" | "D_T" => "m^2/s",
        k if k.starts_with("permeability_tensor.")
            && !k.ends_with("theta_deg")
            && !k.ends_with("asymmetry") =>
        {
            "m^2"
        }
        "hydraulic_conductivity" | "u_max" => "m/s",
        k if k.starts_with("seepage_velocity.") || k.starts_with("darcy_velocity.") => "m/s",
        "drive.force" => "m/s^2",
        "fluid.sound_speed" => "m/s",
        "wall_seconds" => "s",
        "geometry.crop.side" => "voxels",
        _ => "",
    };
    if unit.is_empty() {
        key.to_string()
    } else {
        format!("{key} ({unit})")
    }
}
