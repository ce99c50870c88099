//! Sweeps: plans refused before any task for bad sweep files; a local run collected into the
//! same numbers `run --json` gives; a Slurm job array collected equal to a local run; sweeps
//! killed at random moments finish on a re-run with the table of an uninterrupted one; the
//! Table 4.2 sweep against Rayleigh and Perrins; a representative-volume sweep over a medium
//! whose every mirrored crop is the same medium.

use std::path::{Path, PathBuf};
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_poresph");

fn poresph(args: &[&str]) -> (i32, String) {
    let out = Command::new(EXE).args(args).output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    (out.status.code().unwrap_or(-1), text)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("poresph-sweep-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

/// The collected table as rows of (column, value) text, read back from its CSV.
fn table(dir: &Path) -> Vec<std::collections::BTreeMap<String, String>> {
    let csv = dir.join("table.csv");
    let (code, text) = poresph(&[
        "sweep",
        "collect",
        dir.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{text}");
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let head = fields(lines.next().unwrap());
    lines
        .map(|l| head.iter().cloned().zip(fields(l)).collect())
        .collect()
}

/// The fields of one CSV line; a quoted field may hold commas (a crop's ranges).
fn fields(line: &str) -> Vec<String> {
    let (mut out, mut field, mut quoted) = (vec![], String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut field)),
            c => field.push(c),
        }
    }
    out.push(field);
    out
}

/// Every column but the wall time and the message (which can quote a time).
fn without_wall_time(
    rows: &[std::collections::BTreeMap<String, String>],
) -> Vec<std::collections::BTreeMap<String, String>> {
    rows.iter()
        .map(|r| {
            r.iter()
                .filter(|(k, _)| *k != "wall_seconds")
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect()
        })
        .collect()
}

const SMALL_DIFFUSIVITY: &str = r#"
description = "d* of two arrays at four porosities, coarse"
mode = "product"
[set]
"resolution.across" = 10
[axes]
scene = ["diffusivity-square", "diffusivity-hexagonal"]
"geometry.porosity" = [0.5, 0.6, 0.7, 0.8]
"#;

#[test]
fn bad_sweep_files_are_refused_before_any_task() {
    let d = scratch("bad");
    let cases: &[(&str, &[&str])] = &[
        ("scene = \"diffusivity-square\"\ncolour = 3\n[axes]\n\"geometry.porosity\" = [0.5]\n", &["unknown field", "colour"]),
        ("scene = \"diffusivity-square\"\n[axes]\n\"geometry.porosity\" = []\n", &["axes.geometry.porosity", "empty"]),
        ("scene = \"diffusivity-square\"\n", &["axes", "no axes"]),
        ("scene = \"diffusivity-square\"\n[axes]\n\"geometry.porsity\" = [0.5, 0.6]\n", &["geometry.porsity", "task 0"]),
        ("scene = \"diffusivity-square\"\n[set]\n\"geometry.porosity\" = 0.5\n[axes]\n\"geometry.porosity\" = [0.6]\n", &["axes.geometry.porosity", "also in [set]"]),
        ("scene = \"diffusivity-square\"\nmode = \"zip\"\n[axes]\n\"geometry.porosity\" = [0.5, 0.6]\n\"resolution.across\" = [10]\n", &["has 1 values", "2"]),
        ("scene = \"diffusivity-square\"\n[axes]\n\"geometry.porosity\" = [0.5, 0.5]\n", &["tasks 0 and 1", "same run"]),
        ("scene = \"diffusivity-square\"\n[axes]\n\"geometry.porosity\" = [0.5, 1.5]\n", &["task 1", "geometry.porosity"]),
        ("scene = \"no-such-scene\"\n[axes]\n\"geometry.porosity\" = [0.5]\n", &["no-such-scene"]),
        ("mode = \"spiral\"\nscene = \"diffusivity-square\"\n[axes]\n\"geometry.porosity\" = [0.5]\n", &["spiral"]),
        ("[axes]\n\"geometry.porosity\" = [0.5]\n", &["scene", "missing"]),
    ];
    for (i, (text, needles)) in cases.iter().enumerate() {
        let f = write(&d, &format!("bad{i}.toml"), text);
        let out = d.join(format!("plan{i}"));
        let (code, msg) = poresph(&["sweep", "plan", &f, "--out", out.to_str().unwrap()]);
        assert_eq!(code, 2, "case {i}: {msg}");
        assert!(!msg.contains("panicked"), "{msg}");
        for n in *needles {
            assert!(msg.contains(n), "case {i}: the message lacks '{n}': {msg}");
        }
        assert!(
            !out.join("manifest.json").exists(),
            "case {i}: a refused plan wrote a manifest"
        );
    }
    // a folder holding another sweep is not overwritten; the same plan again is kept
    let f = write(&d, "good.toml", SMALL_DIFFUSIVITY);
    let out = d.join("plan-good");
    assert_eq!(
        poresph(&["sweep", "plan", &f, "--out", out.to_str().unwrap()]).0,
        0
    );
    assert_eq!(
        poresph(&["sweep", "plan", &f, "--out", out.to_str().unwrap()]).0,
        0
    );
    let other = write(
        &d,
        "other.toml",
        "scene = \"diffusivity-square\"\n[axes]\n\"geometry.porosity\" = [0.7]\n",
    );
    let (code, msg) = poresph(&["sweep", "plan", &other, "--out", out.to_str().unwrap()]);
    assert!(code == 2 && msg.contains("holds another sweep"), "{msg}");
}

/// A local sweep's table holds, task for task, the numbers `run --json` prints for the same
/// scene (the collection replays the recordings; it never reruns the solver).
#[test]
fn a_local_sweep_collects_what_run_prints() {
    let d = scratch("local");
    let f = write(&d, "s.toml", SMALL_DIFFUSIVITY);
    let dir = d.join("plan");
    assert_eq!(
        poresph(&["sweep", "plan", &f, "--out", dir.to_str().unwrap()]).0,
        0
    );
    let (code, msg) = poresph(&["sweep", "run", dir.to_str().unwrap(), "--jobs", "2"]);
    assert_eq!(code, 0, "{msg}");
    let rows = table(&dir);
    assert_eq!(rows.len(), 8);
    for r in &rows {
        assert_eq!(r["status"], "ok", "{r:?}");
        let run = common_json(&[
            "run",
            &r["scene"],
            "--set",
            "resolution.across=10",
            "--set",
            &format!("geometry.porosity={}", r["geometry.porosity"]),
            "--no-record",
            "--json",
            "--threads",
            "1",
        ]);
        for k in ["xx", "yy", "xy"] {
            let collected: f64 = r[&format!("d_star.{k}")].parse().unwrap();
            let printed = run["d_star"][k].as_f64().unwrap();
            assert_eq!(collected, printed, "task {}: d_star.{k}", r["task"]);
        }
    }
    // the chart of the table (d* against porosity, one line per scene); a bad column is named
    let png = dir.join("dstar.png");
    let (code, msg) = poresph(&[
        "sweep",
        "collect",
        dir.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{msg}");
    let (code, msg) = poresph(&[
        "sweep",
        "collect",
        dir.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
        "--y",
        "no.such.column",
    ]);
    assert!(
        code == 2 && msg.contains("no.such.column") && msg.contains("d_star.xx"),
        "{msg}"
    );
    // a second run has nothing left to do
    let (code, msg) = poresph(&["sweep", "run", dir.to_str().unwrap()]);
    assert!(code == 0 && msg.contains("0 of 8 tasks to run"), "{msg}");
}

/// The representative-volume study (crops as the axis, each mirrored periodic) on the one medium
/// whose answer is known for every crop: the simple cubic array's half cell mirrored is the
/// array, and so is a whole cell mirrored (two cells along x). k and F of each crop are those of
/// the uncropped cell (the direct solve for one cell, the iterative one for two: within 1e-6),
/// and the table's side column reads each crop's geometric-mean edge.
#[test]
fn a_rev_sweep_of_a_sphere_array_is_flat_at_the_cell_s_values() {
    let d = scratch("rev");
    let media = Path::new(env!("CARGO_MANIFEST_DIR")).join("media/sphere-sc-48.npy");
    let text = format!(
        r#"
description = "REV of the sc array: every mirrored crop is the array"
[set]
"geometry.image" = "{}"
"geometry.periodic" = "mirror"
"resolution.dx" = 7.5e-5
"drive.tensor" = false
[axes]
scene = ["volume", "volume-diffusivity"]
"geometry.crop" = [[[0, 24], [0, 24], [0, 24]], [[0, 48], [0, 24], [0, 24]]]
[plot]
x = "geometry.crop.side"
y = ["permeability", "formation_factor.0"]
"#,
        media.display()
    );
    let f = write(&d, "rev.toml", &text);
    let dir = d.join("plan");
    let (code, msg) = poresph(&["sweep", "plan", &f, "--out", dir.to_str().unwrap()]);
    assert_eq!(code, 0, "{msg}");
    let (code, msg) = poresph(&["sweep", "run", dir.to_str().unwrap(), "--jobs", "2"]);
    assert_eq!(code, 0, "{msg}");
    let whole = |scene: &str| {
        common_json(&[
            "run",
            scene,
            "--set",
            "resolution.dx=7.5e-5",
            "--set",
            "drive.tensor=false",
            "--no-record",
            "--json",
        ])
    };
    let k = whole("volume")["permeability"].as_f64().unwrap();
    let dstar = whole("volume-diffusivity");
    let f_x = dstar["formation_factor"][0].as_f64().unwrap();
    let rows = table(&dir);
    assert_eq!(rows.len(), 4);
    for r in &rows {
        assert_eq!(r["status"], "ok", "{r:?}");
        let side: f64 = r["geometry.crop.side"].parse().unwrap();
        let expected_side = if r["geometry.crop"].contains("[0,48]") {
            (48.0f64 * 24.0 * 24.0).cbrt()
        } else {
            24.0
        };
        assert!((side - expected_side).abs() < 1e-9, "{r:?}");
        let (got, want) = if r["scene"] == "volume" {
            (r["permeability"].parse::<f64>().unwrap(), k)
        } else {
            (r["formation_factor.0"].parse::<f64>().unwrap(), f_x)
        };
        eprintln!(
            "{} side {side:.2}: {got:.8e} vs the cell's {want:.8e}",
            r["scene"]
        );
        assert!((got / want - 1.0).abs() < 1e-6, "{r:?}: {got} vs {want}");
    }
    // the sweep's own figure: k and F against the side, one panel each
    let png = dir.join("rev.png");
    let (code, msg) = poresph(&[
        "sweep",
        "collect",
        dir.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
    ]);
    assert!(code == 0 && png.exists(), "{msg}");
}

fn common_json(args: &[&str]) -> serde_json::Value {
    let out = Command::new(EXE).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text[text.find('{').unwrap()..]).unwrap()
}

fn slurm_up() -> Result<(), String> {
    match Command::new("sinfo").args(["-h", "-o", "%t"]).output() {
        Ok(o) if o.status.success() && !String::from_utf8_lossy(&o.stdout).trim().is_empty() => {
            Ok(())
        }
        Ok(o) => Err(format!(
            "sinfo answered no nodes: {}",
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) => Err(format!("no sinfo here ({e})")),
    }
}

/// The scheduler test: 8 tasks through `sweep slurm --submit` on a real Slurm (.ci/slurm-up
/// starts a single-node cluster), collected equal, value for value, to `sweep run --jobs 2`.
#[test]
#[cfg_attr(
    not(poresph_slurm),
    ignore = "SKIPPED: no Slurm cluster answered sinfo when the tests were built; run .ci/slurm-up (as root), then touch build.rs"
)]
fn slurm_array_equals_a_local_run() {
    if let Err(why) = slurm_up() {
        panic!("the cluster found when the tests were built is gone: {why} (.ci/slurm-up)");
    }
    let d = scratch("slurm");
    let f = write(&d, "s.toml", SMALL_DIFFUSIVITY);
    let (local, array) = (d.join("local"), d.join("array"));
    for dir in [&local, &array] {
        assert_eq!(
            poresph(&["sweep", "plan", &f, "--out", dir.to_str().unwrap()]).0,
            0
        );
    }
    assert_eq!(
        poresph(&["sweep", "run", local.to_str().unwrap(), "--jobs", "2"]).0,
        0
    );
    let started = std::time::Instant::now();
    let out = Command::new(EXE)
        .args([
            "sweep",
            "slurm",
            array.to_str().unwrap(),
            "--submit",
            "--cpus-per-task",
            "1",
            "--time",
            "10:00",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let job = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert!(job.parse::<u64>().is_ok(), "sbatch gave no job id: {job:?}");
    loop {
        let q = Command::new("squeue")
            .args(["-h", "-j", &job, "-o", "%i %t"])
            .output()
            .unwrap();
        if String::from_utf8_lossy(&q.stdout).trim().is_empty() {
            break;
        }
        assert!(
            started.elapsed().as_secs() < 600,
            "job {job} still queued after 10 minutes: {}",
            String::from_utf8_lossy(&q.stdout)
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
    eprintln!(
        "Slurm job {job}: 8 array tasks in {:.1} s",
        started.elapsed().as_secs_f64()
    );
    let (a, b) = (table(&local), table(&array));
    assert!(b.iter().all(|r| r["status"] == "ok"), "{b:?}");
    assert_eq!(without_wall_time(&a), without_wall_time(&b));
    // everything is done: a re-submission has nothing to cover
    let (code, msg) = poresph(&["sweep", "slurm", array.to_str().unwrap(), "--submit"]);
    assert!(code == 0 && msg.contains("nothing to submit"), "{msg}");
}

/// A flow sweep (resumable tasks) SIGKILLed at random moments, whole process group: a re-run
/// finishes every task, and the table equals that of a sweep never interrupted.
#[test]
fn killed_sweeps_finish_with_the_table_of_an_uninterrupted_one() {
    use std::os::unix::process::CommandExt;
    let d = scratch("kill");
    let text = r#"
description = "square array, four porosities, coarse, capped"
scene = "square-lattice"
max_steps = 600
[set]
"resolution.length" = "cell"
"resolution.across" = 30
"record.particles_every" = 100
# the subject is resuming a cut time-stepped recording: the steady solve writes one state
"numerics.flow_solver" = "explicit"
[axes]
"geometry.porosity" = [0.5, 0.6, 0.7, 0.8]
"#;
    let f = write(&d, "s.toml", text);
    let whole = d.join("whole");
    assert_eq!(
        poresph(&["sweep", "plan", &f, "--out", whole.to_str().unwrap()]).0,
        0
    );
    let t0 = std::time::Instant::now();
    assert_eq!(
        poresph(&["sweep", "run", whole.to_str().unwrap(), "--jobs", "2"]).0,
        0
    );
    let full = t0.elapsed().as_millis() as u64;
    let reference = without_wall_time(&table(&whole));
    // a small linear congruential generator: the kill moments, reproducible by seed
    let mut state: u64 = 0x9e3779b97f4a7c15;
    let mut resumed = 0;
    for seed in 0..3 {
        let dir = d.join(format!("killed{seed}"));
        assert_eq!(
            poresph(&["sweep", "plan", &f, "--out", dir.to_str().unwrap()]).0,
            0
        );
        for _ in 0..2 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let at = 200 + (state >> 33) % full.max(400);
            let mut child = Command::new(EXE)
                .args(["sweep", "run", dir.to_str().unwrap(), "--jobs", "2"])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .process_group(0)
                .spawn()
                .unwrap();
            std::thread::sleep(std::time::Duration::from_millis(at));
            // SAFETY: killpg on the group the child leads
            unsafe { libc::killpg(child.id() as i32, libc::SIGKILL) };
            let _ = child.wait();
        }
        // each task run writes its log anew: count the resumes of the killed runs, then of the
        // final one
        let resumes = || -> usize {
            (0..4)
                .map(|i| {
                    std::fs::read_to_string(dir.join(format!("tasks/{i:04}/log.txt")))
                        .unwrap_or_default()
                        .matches("resuming from")
                        .count()
                })
                .sum()
        };
        resumed += resumes();
        let (code, msg) = poresph(&["sweep", "run", dir.to_str().unwrap(), "--jobs", "2"]);
        assert_eq!(code, 0, "seed {seed}: {msg}");
        resumed += resumes();
        assert_eq!(without_wall_time(&table(&dir)), reference, "seed {seed}");
    }
    eprintln!("uninterrupted sweep {full} ms; {resumed} task runs resumed from a cut recording");
    // the kills fall inside the uninterrupted sweep's duration, after its first snapshots: the
    // re-runs must have resumed some task rather than started every one again
    assert!(
        resumed > 0,
        "no task resumed from its cut recording over three seeds"
    );
}

/// Table 4.2 by its built-in sweep at the scenes' default resolution: d* of every row within
/// the tolerance the diffusion tests hold the default resolution to (0.5% of Rayleigh or
/// Perrins at n >= 0.4; 1% at n = 0.2-0.3, where docs/measurements.md shows the reference
/// formulas, not the runs, limit the agreement).
///
/// Slow (behind `--ignored`): the n = 0.3 and 0.2 rows hold 100k-200k carriers each; the
/// whole sweep takes about 6 minutes on 2 cores (BENCHMARKS.md, "Sweeps").
#[test]
#[ignore]
fn table_4_2_sweep_agrees_with_rayleigh_and_perrins() {
    let d = scratch("t42");
    let dir = d.join("plan");
    assert_eq!(
        poresph(&[
            "sweep",
            "plan",
            "diffusivity-arrays",
            "--out",
            dir.to_str().unwrap()
        ])
        .0,
        0
    );
    let (code, msg) = poresph(&["sweep", "run", dir.to_str().unwrap(), "--jobs", "2"]);
    assert_eq!(code, 0, "{msg}");
    let rows = table(&dir);
    assert_eq!(rows.len(), 22);
    for r in &rows {
        let n: f64 = r["geometry.porosity"].parse().unwrap();
        let exact = if r["scene"].contains("hexagonal") {
            poresph::exact::perrins_hexagonal_d_star(n)
        } else {
            poresph::exact::rayleigh_square_d_star(n)
        };
        let tol = if n >= 0.4 { 0.005 } else { 0.01 };
        for k in ["d_star.xx", "d_star.yy"] {
            let v: f64 = r[k].parse().unwrap();
            eprintln!(
                "{} n = {n}: {k} {v:.5} vs {exact:.5} ({:+.3}%)",
                r["scene"],
                100.0 * (v / exact - 1.0)
            );
            assert!(
                (v / exact - 1.0).abs() < tol,
                "{} n = {n}: {k} = {v} vs {exact}",
                r["scene"]
            );
        }
    }
}

/// A task already running elsewhere (a Slurm array and a local `sweep run` over one folder) is
/// left to it: the second process exits 75 without touching the outcome; a task whose run
/// finished but whose outcome was lost is marked ok without running again.
#[test]
fn a_task_runs_in_one_process_at_a_time() {
    let d = scratch("lock");
    let text = "scene = \"square-lattice\"\nmax_steps = 800\n[set]\n\"resolution.length\" = \"cell\"\n\"resolution.across\" = 40\n\"numerics.flow_solver\" = \"explicit\"\n[axes]\n\"geometry.porosity\" = [0.6]\n";
    let f = write(&d, "s.toml", text);
    let dir = d.join("plan");
    assert_eq!(
        poresph(&["sweep", "plan", &f, "--out", dir.to_str().unwrap()]).0,
        0
    );
    let mut first = Command::new(EXE)
        .args([
            "sweep",
            "task",
            dir.to_str().unwrap(),
            "0",
            "--threads",
            "1",
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let outcome = dir.join("tasks/0000/outcome.json");
    let t0 = std::time::Instant::now();
    while !std::fs::read_to_string(&outcome).is_ok_and(|t| t.contains("running")) {
        assert!(t0.elapsed().as_secs() < 30, "the first task never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let (code, msg) = poresph(&[
        "sweep",
        "task",
        dir.to_str().unwrap(),
        "0",
        "--threads",
        "1",
    ]);
    let busy_while_running = first.try_wait().unwrap().is_none();
    assert!(first.wait().unwrap().success());
    if busy_while_running {
        assert!(
            code == 75 && msg.contains("another process"),
            "{code}: {msg}"
        );
    }
    assert!(std::fs::read_to_string(&outcome)
        .unwrap()
        .contains("\"ok\""));
    // the outcome lost after the run finished: ok again without a second run
    std::fs::remove_file(&outcome).unwrap();
    let t1 = std::time::Instant::now();
    let (code, msg) = poresph(&[
        "sweep",
        "task",
        dir.to_str().unwrap(),
        "0",
        "--threads",
        "1",
    ]);
    assert!(code == 0 && msg.contains("ok (0.0 s)"), "{msg}");
    assert!(t1.elapsed().as_secs_f64() < 5.0);
}
