//! Golden outputs: what `run --json`, `analyze --json` and `info --json` print, and the
//! payloads a short recording holds, compared with files under `tests/data/golden/`.
//! A refactoring must leave every one of them byte-identical.
//!
//! The files are written, never updated silently: after a deliberate change of numerics or
//! output, regenerate them with
//!
//! ```sh
//! PORESPH_BLESS=1 cargo test --release --test suite golden::
//! ```
//!
//! which also writes what moved (file, key, old value, new value) into
//! `tests/data/golden/MOVED.md` (anew at each bless): commit it with the files and say in the
//! commit why each figure moved. CI refuses to bless. Every case runs on one thread (the outputs are bitwise
//! equal at 1 and 2 threads, which `invariants` holds).

use std::path::{Path, PathBuf};
use std::process::Command;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/golden")
}

fn bless() -> bool {
    let asked = std::env::var_os("PORESPH_BLESS").is_some_and(|v| v == "1");
    assert!(
        !(asked && std::env::var_os("CI").is_some()),
        "CI refuses PORESPH_BLESS=1: golden files are blessed by a person, who reviews MOVED.md"
    );
    asked
}

/// What a bless moved, appended to tests/data/golden/MOVED.md: per file, each JSON key whose
/// value changed (old -> new), or for text files the lines that differ.
fn record_moves(name: &str, old: &str, new: &str) {
    use std::io::Write;
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let mut lines = vec![];
    if old.is_empty() {
        lines.push("- a new golden file".to_string());
    }
    match (
        serde_json::from_str::<serde_json::Value>(old),
        serde_json::from_str::<serde_json::Value>(new),
    ) {
        (Ok(a), Ok(b)) => {
            let (fa, fb) = (flatten(&a), flatten(&b));
            for (k, va) in &fa {
                match fb.get(k) {
                    Some(vb) if vb == va => {}
                    Some(vb) => lines.push(format!("- `{k}`: {va} -> {vb}")),
                    None => lines.push(format!("- `{k}`: {va} -> (gone)")),
                }
            }
            for (k, vb) in &fb {
                if !fa.contains_key(k) {
                    lines.push(format!("- `{k}`: (new) -> {vb}"));
                }
            }
        }
        _ => {
            let (a, b): (Vec<&str>, Vec<&str>) = (old.lines().collect(), new.lines().collect());
            for i in 0..a.len().max(b.len()) {
                let (x, y) = (a.get(i).copied(), b.get(i).copied());
                if x != y {
                    lines.push(format!(
                        "- line {}: `{}` -> `{}`",
                        i + 1,
                        x.unwrap_or("(none)"),
                        y.unwrap_or("(none)")
                    ));
                }
            }
        }
    }
    // the first move of a bless run starts the file anew: it holds the last bless, and the
    // commit that blesses carries it
    static STARTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let path = golden_dir().join("MOVED.md");
    let fresh = !STARTED.swap(true, std::sync::atomic::Ordering::SeqCst);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .write(true)
        .append(!fresh)
        .truncate(fresh)
        .open(&path)
        .unwrap();
    if fresh {
        writeln!(f, "# What the last bless moved\n\nWritten by `PORESPH_BLESS=1 cargo test --release --test suite golden::` (each bless starts it anew); commit it with the golden files it describes and say in the commit why each figure moved.\n").unwrap();
    }
    writeln!(f, "## {name}\n\n{}\n", lines.join("\n")).unwrap();
}

/// Dotted key -> value of every leaf of a JSON value.
fn flatten(v: &serde_json::Value) -> std::collections::BTreeMap<String, serde_json::Value> {
    fn walk(
        prefix: &str,
        v: &serde_json::Value,
        out: &mut std::collections::BTreeMap<String, serde_json::Value>,
    ) {
        let join = |k: &str| {
            if prefix.is_empty() {
                k.to_string()
            } else {
                format!("{prefix}.{k}")
            }
        };
        match v {
            serde_json::Value::Object(m) => m.iter().for_each(|(k, x)| walk(&join(k), x, out)),
            serde_json::Value::Array(a) => a
                .iter()
                .enumerate()
                .for_each(|(i, x)| walk(&join(&i.to_string()), x, out)),
            x => {
                out.insert(prefix.to_string(), x.clone());
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk("", v, &mut out);
    out
}

fn poresph(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "poresph {args:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// Removes what differs between two runs of the same numbers: wall time and file paths.
fn strip(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            for k in ["wall_seconds", "solve_seconds", "recording", "path"] {
                m.remove(k);
            }
            m.values_mut().for_each(strip);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
        _ => {}
    }
}

/// Compares (or, blessing, writes) one golden file; returns a message on a difference.
fn check(name: &str, text: &str) -> Option<String> {
    let path = golden_dir().join(name);
    if bless() {
        std::fs::create_dir_all(golden_dir()).unwrap();
        match std::fs::read_to_string(&path) {
            Ok(old) if old == text => {}
            Ok(old) => record_moves(name, &old, text),
            Err(_) => record_moves(name, "", ""),
        }
        std::fs::write(&path, text).unwrap();
        return None;
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (regenerate with PORESPH_BLESS=1)", path.display()));
    if want == text {
        return None;
    }
    let line = want
        .lines()
        .zip(text.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(want.lines().count().min(text.lines().count()));
    Some(format!(
        "{name}: differs from the golden file at line {}:\n  golden: {}\n  now:    {}",
        line + 1,
        want.lines().nth(line).unwrap_or("<end>"),
        text.lines().nth(line).unwrap_or("<end>")
    ))
}

fn json_case(name: &str, args: &[&str]) -> Option<String> {
    let out = poresph(args);
    let v: serde_json::Value =
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: not JSON ({e}):\n{out}"));
    json_value_case(name, v)
}

fn json_value_case(name: &str, mut v: serde_json::Value) -> Option<String> {
    strip(&mut v);
    check(
        &format!("{name}.json"),
        &(serde_json::to_string_pretty(&v).unwrap() + "\n"),
    )
}

fn report(failures: Vec<Option<String>>) {
    let failures: Vec<String> = failures.into_iter().flatten().collect();
    assert!(
        failures.is_empty(),
        "{} golden outputs differ:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// `run --json` of every built-in scene for a few steps: flow and dispersion scenes at their
/// own resolution (dispersion with the source released at t = 0), diffusion scenes at a reduced
/// resolution, diffusivity problems to convergence.
#[test]
fn run_outputs_of_every_built_in_scene() {
    let list = poresph(&["scenes"]);
    let names: Vec<&str> = list
        .lines()
        .skip(1)
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert!(
        list.starts_with("scene "),
        "the listing starts with its header: {list}"
    );
    assert!(names.len() >= 20, "{list}");
    let mut failures = vec![];
    for name in names {
        let scene = poresph(&["scene", "show", name]);
        let mut args: Vec<String> = ["run", name, "--threads", "1", "--no-record", "--json"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let set =
            |args: &mut Vec<String>, kv: &str| args.extend(["--set".to_string(), kv.to_string()]);
        let three_d = [
            "\"sc\"",
            "\"bcc\"",
            "\"fcc\"",
            "\"plates\"",
            "\"duct\"",
            "\"volume\"",
        ]
        .iter()
        .any(|l| scene.contains(&format!("lattice = {l}")));
        if scene.contains("physics = \"diffusion\"") {
            if three_d {
                // a 3D array's diffusivity at 14 across the cell
                set(&mut args, "resolution.across=14");
            } else if scene.contains("problem = \"diffusivity\"") {
                // to convergence (direct solve), at a reduced resolution
                // (12 across the throat for a scene that counts across the throat or the smallest
                // feature: the goldens predate the feature rule of the diffusivity scenes)
                if scene.contains("length = \"throat\"") || scene.contains("length = \"feature\"") {
                    set(&mut args, "resolution.across=12");
                    set(&mut args, "resolution.length=\"throat\"");
                } else {
                    set(&mut args, "resolution.across=40");
                }
            } else {
                args.extend(["--max-steps".into(), "300".into()]);
            }
        } else {
            if scene.contains("physics = \"dispersion\"") {
                set(&mut args, "transport.start_at=0");
            }
            if three_d {
                // a 3D cell at 14 across (the sphere arrays' 24 take a minute on one thread)
                set(&mut args, "resolution.across=14");
                if scene.contains("lattice = \"volume\"") {
                    // (a volume counts across its critical throat)
                    set(&mut args, "resolution.length=\"cell\"");
                }
            }
            if name == "ellipse-lattice" {
                // its tensor at 10 across the feature (the default 20 take 80 s on one thread)
                set(&mut args, "resolution.across=10");
            }
            args.extend(["--max-steps".into(), "30".into()]);
        }
        let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        let started = std::time::Instant::now();
        failures.push(json_case(&format!("run-{name}"), &a));
        eprintln!("run-{name}: {:.1} s", started.elapsed().as_secs_f64());
    }
    report(failures);
}

/// Flows to their steady state at a small resolution (the run goldens above stop after 30
/// steps): the explicit run of a lattice and of a channel, and the steady solve's tensor.
#[test]
fn flows_at_steady_state() {
    let base = ["--threads", "1", "--no-record", "--json"];
    let cases: [(&str, &str, &[&str]); 3] = [
        (
            "steady-square-lattice",
            "square-lattice",
            // (the explicit run to its steady state; the steady solve is the third case)
            &["resolution.across=10", "numerics.flow_solver=\"explicit\""],
        ),
        ("steady-poiseuille", "poiseuille", &["resolution.across=20"]),
        (
            "steady-solve-square-tensor",
            "square-lattice",
            &[
                "resolution.across=10",
                "numerics.flow_solver=\"steady\"",
                "drive.tensor=true",
            ],
        ),
    ];
    let mut failures = vec![];
    for (name, scene, set) in cases {
        let mut args = vec!["run", scene];
        args.extend(base);
        for kv in set {
            args.extend(["--set", kv]);
        }
        let out = poresph(&args);
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        // a lattice stops at its steady-state test; a channel runs to its end, 1.5 s (t/t_nu = 1.5)
        let ended = v["time"].as_f64().is_some_and(|t| t >= 1.49);
        assert!(v["steady"] == true || ended, "{name}: not steady: {out}");
        failures.push(json_value_case(name, v));
    }
    report(failures);
}

/// `analyze` and `info` of the two sample recordings kept in the repository.
#[test]
fn analyses_of_the_sample_recordings() {
    let conv = "recordings/sample-convection-square.mcap";
    let diff = "recordings/sample-diffusivity-square.mcap";
    let mut failures = vec![];
    for what in ["flow", "tortuosity", "seepage", "dispersion"] {
        failures.push(json_case(
            &format!("analyze-{what}-sample-convection"),
            &["analyze", what, conv, "--json"],
        ));
    }
    failures.push(json_case(
        "analyze-diffusivity-sample-diffusivity",
        &["analyze", "diffusivity", diff, "--json"],
    ));
    failures.push(json_case(
        "info-sample-convection",
        &["info", conv, "--json"],
    ));
    failures.push(json_case(
        "info-sample-diffusivity",
        &["info", diff, "--json"],
    ));
    report(failures);
}

/// FNV-1a, 64 bit: a fingerprint of a message payload for the golden listing.
fn fnv1a(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Every message of a recording, one line each: topic, log time, size and fingerprint
/// (the /diagnostics JSON in full).
fn payload_listing(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap();
    let stream = mcap::MessageStream::new(&bytes).unwrap();
    let mut out = String::new();
    for m in stream {
        let m = m.unwrap();
        let topic = m.channel.topic.as_str();
        if topic == "/diagnostics" {
            out += &format!(
                "{topic} {} {}\n",
                m.log_time,
                String::from_utf8_lossy(&m.data)
            );
        } else {
            out += &format!(
                "{topic} {} {} {:016x}\n",
                m.log_time,
                m.data.len(),
                fnv1a(&m.data)
            );
        }
    }
    out
}

/// A fresh short tracer-convection recording: its payloads, and the analyses of it.
#[test]
fn a_fresh_convection_recording_and_its_analyses() {
    let dir = std::env::temp_dir().join(format!("poresph-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join("convection.mcap");
    let r = rec.to_str().unwrap();
    let args = [
        "run",
        "convection-square",
        "--threads",
        "1",
        "--json",
        "--max-steps",
        "400",
        "--set",
        "resolution.across=24",
        "--set",
        "tracers.when=time",
        "--set",
        "tracers.at=0.05",
        "--set",
        "record.diagnostics_every=20",
        "--set",
        "record.tracers_every=20",
        "--set",
        "record.particles_every=100",
        "--set",
        "record.viz_every=200",
        "--out",
        r,
    ];
    let mut failures = vec![json_case("run-convection-recorded", &args)];
    failures.push(check(
        "payloads-convection-recorded.txt",
        &payload_listing(&rec),
    ));
    for what in ["flow", "tortuosity", "seepage", "dispersion"] {
        failures.push(json_case(
            &format!("analyze-{what}-convection-recorded"),
            &["analyze", what, r, "--json"],
        ));
    }
    std::fs::remove_dir_all(&dir).ok();
    report(failures);
}

/// Diffusion runs the scene list above does not reach: d* by time stepping, and a recorded
/// slab run (its payloads and the replay of d*).
#[test]
fn diffusion_by_time_stepping_and_a_fresh_diffusion_recording() {
    let dir = std::env::temp_dir().join(format!("poresph-golden-diffusion-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures = vec![json_case(
        "run-diffusivity-square-time-stepping",
        &[
            "run",
            "diffusivity-square",
            "--threads",
            "1",
            "--no-record",
            "--json",
            "--set",
            "resolution.across=8",
            "--set",
            "resolution.length=\"throat\"",
            "--set",
            "transport.method=time",
            "--set",
            "time.steady_tol=1e-6",
        ],
    )];
    let slab = dir.join("slab.mcap");
    let s = slab.to_str().unwrap();
    let args = [
        "run",
        "diffusion-slab",
        "--threads",
        "1",
        "--json",
        "--max-steps",
        "400",
        "--set",
        "record.diagnostics_every=50",
        "--set",
        "record.particles_every=200",
        "--set",
        "record.viz_every=200",
        "--out",
        s,
    ];
    failures.push(json_case("run-diffusion-slab-recorded", &args));
    failures.push(check(
        "payloads-diffusion-slab-recorded.txt",
        &payload_listing(&slab),
    ));
    let d = dir.join("diffusivity.mcap");
    let dp = d.to_str().unwrap();
    let args = [
        "run",
        "diffusivity-square",
        "--threads",
        "1",
        "--json",
        "--set",
        "resolution.across=8",
        "--set",
        "resolution.length=\"throat\"",
        "--set",
        "transport.method=time",
        "--set",
        "time.steady_tol=1e-6",
        "--set",
        "record.diagnostics_every=200",
        "--out",
        dp,
    ];
    failures.push(json_case("run-diffusivity-square-recorded", &args));
    failures.push(json_case(
        "analyze-diffusivity-recorded",
        &["analyze", "diffusivity", dp, "--json"],
    ));
    failures.push(check(
        "payloads-diffusivity-square-recorded.txt",
        &payload_listing(&d),
    ));
    std::fs::remove_dir_all(&dir).ok();
    report(failures);
}

/// Every golden file is one a test here writes: a run of a built-in scene, or a name this file
/// spells out (a file no test reads would pass for a check it no longer is).
#[test]
fn every_golden_file_is_read_by_a_test() {
    let source = include_str!("golden.rs");
    let scenes = poresph(&["scenes"]);
    let names: Vec<&str> = scenes
        .lines()
        .skip(1)
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    let patterns = literal_patterns(source);
    let mut unread = vec![];
    for e in std::fs::read_dir(golden_dir()).unwrap() {
        let file = e.unwrap().file_name().to_string_lossy().to_string();
        if file == "MOVED.md" {
            continue;
        }
        let stem = file.trim_end_matches(".json").trim_end_matches(".txt");
        let by_scene = stem
            .strip_prefix("run-")
            .is_some_and(|s| names.contains(&s));
        if !by_scene && !patterns.iter().any(|p| matches(p, stem)) {
            unread.push(file);
        }
    }
    assert!(unread.is_empty(), "golden files no test reads: {unread:?}");
}

/// The string literals of a source whose text could name a golden file, `{...}` kept as
/// placeholders.
fn literal_patterns(source: &str) -> Vec<String> {
    source
        .split('"')
        .skip(1)
        .step_by(2)
        .filter(|l| !l.is_empty() && !l.contains(' ') && !l.contains('\\'))
        .map(|l| {
            l.trim_end_matches(".json")
                .trim_end_matches(".txt")
                .to_string()
        })
        .collect()
}

/// Whether `name` is `pattern` with each `{...}` standing for a non-empty run of characters.
fn matches(pattern: &str, name: &str) -> bool {
    let mut parts = vec![];
    let mut rest = pattern;
    while let Some(i) = rest.find('{') {
        parts.push(&rest[..i]);
        rest = rest[i..].find('}').map_or("", |j| &rest[i + j + 1..]);
        parts.push("\u{0}");
    }
    parts.push(rest);
    fn go(parts: &[&str], name: &str) -> bool {
        match parts.split_first() {
            None => name.is_empty(),
            Some((&"\u{0}", tail)) => (1..=name.len())
                .filter(|&k| name.is_char_boundary(k))
                .any(|k| go(tail, &name[k..])),
            Some((p, tail)) => name.strip_prefix(p).is_some_and(|r| go(tail, r)),
        }
    }
    go(&parts, name)
}
