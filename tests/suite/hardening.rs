//! What a long unattended study needs: every scene key takes out-of-range, non-finite,
//! wrong-type and extreme values without a panic (a run or a named refusal); the MCAP reader
//! survives truncations and byte flips of a real recording; SIGTERM closes a run's recording
//! cleanly and a resume keeps the recorded step cap; a full disk stops a run with a clear
//! error and a readable recording; a scene too big for the machine is refused at once.

use poresph::record::Recording;
use proptest::prelude::*;
use std::path::PathBuf;
use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_poresph");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("poresph-hard-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The scene a key is tried on: one whose physics reads it.
fn scene_for(key: &str) -> &'static str {
    if key.starts_with("transport.") {
        "diffusivity-square"
    } else if key.starts_with("tracers.") {
        "convection-square"
    } else if key.starts_with("geometry.image")
        || key == "geometry.pixel_size"
        || key == "geometry.solid"
        || key == "geometry.threshold"
        || key == "geometry.periodic"
    {
        "image"
    } else {
        "square-lattice"
    }
}

const BAD_VALUES: &[&str] = &[
    "-1",
    "0",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "-inf",
    "1e-300",
    "4294967296",
    "-9223372036854775808",
    "\"text\"",
    "true",
    "[1, 2]",
    "{ a = 1 }",
    "\"\"",
    "0.5",
];

/// A value resolves or is refused with a SceneError naming a key; never a panic; a resolved
/// scene has a finite size estimate.
fn try_value(key: &str, value: &str) -> Result<(), String> {
    let set = format!("{key}={value}");
    let scene = scene_for(key);
    let got =
        std::panic::catch_unwind(|| poresph::scene::load_scene(scene, std::slice::from_ref(&set)));
    match got {
        Err(_) => Err(format!("{scene} --set {set}: panicked")),
        Ok(Err(e)) => {
            let m = e.to_string();
            // the message names the key, or its table (a wrong type inside a table), or says
            // what cannot parse
            let table = key.split('.').next().unwrap_or(key);
            if m.contains(key)
                || m.contains(table)
                || m.contains("malformed")
                || m.contains("bad --set")
            {
                Ok(())
            } else {
                Err(format!(
                    "{scene} --set {set}: refused without naming {key}: {m}"
                ))
            }
        }
        Ok(Ok(s)) => {
            let f = s.footprint();
            if f.bytes.is_finite() {
                Ok(())
            } else {
                Err(format!(
                    "{scene} --set {set}: resolved with a size estimate of {f:?}"
                ))
            }
        }
    }
}

/// Every key of the scene schema against a fixed list of bad values (exhaustive, not random).
#[test]
fn every_scene_key_takes_bad_values_without_a_panic() {
    let keys = poresph::scene::scene_keys();
    let mut failures = vec![];
    let mut tried = 0;
    for k in &keys {
        for v in BAD_VALUES {
            tried += 1;
            if let Err(e) = try_value(&k.key, v) {
                failures.push(e);
            }
        }
    }
    eprintln!("{tried} key-value cases over {} keys", keys.len());
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, failure_persistence: None, ..ProptestConfig::default() })]
    /// Random keys with random numbers of any magnitude and sign, and random strings.
    #[test]
    fn random_values_on_random_keys_never_panic(index in 0usize..1000, x in proptest::num::f64::ANY, s in "[a-z0-9 ._-]{0,12}", pick in 0u8..3) {
        let keys = poresph::scene::scene_keys();
        let key = &keys[index % keys.len()].key;
        let value = match pick {
            0 => format!("{x:e}").replace("NaN", "nan"),
            1 => format!("{:?}", s),
            _ => format!("{}", (x as i64)),
        };
        prop_assert!(try_value(key, &value).is_ok(), "{}", try_value(key, &value).unwrap_err());
    }
}

/// A short real recording of a flow run, made once.
fn sample_recording() -> PathBuf {
    static ONCE: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    ONCE.get_or_init(|| {
        let d = scratch("sample");
        let rec = d.join("sample.mcap");
        let out = Command::new(EXE)
            .args([
                "run",
                "square-lattice",
                "--set",
                "resolution.length=\"cell\"",
                "--set",
                "resolution.across=40",
                "--set",
                "record.particles_every=20",
                "--set",
                "numerics.flow_solver=explicit",
                "--max-steps",
                "200",
                "--out",
                rec.to_str().unwrap(),
                "--json",
                "--threads",
                "1",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        rec
    })
    .clone()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]
    /// Truncated anywhere: no panic; what reads is a prefix of the whole file's diagnostics.
    #[test]
    fn truncated_recordings_read_up_to_the_cut(cut in 0.0f64..1.0) {
        let src = sample_recording();
        let bytes = std::fs::read(&src).unwrap();
        let whole = Recording::open(&src).unwrap();
        let n = (cut * bytes.len() as f64) as usize;
        let p = src.with_file_name(format!("cut-{n}.mcap"));
        std::fs::write(&p, &bytes[..n]).unwrap();
        let got = std::panic::catch_unwind(|| Recording::open(&p).map(|r| r.diagnostics));
        let _ = std::fs::remove_file(&p);
        match got {
            Err(_) => prop_assert!(false, "panicked on a cut at {n} of {} bytes", bytes.len()),
            Ok(Ok(d)) => {
                prop_assert!(d.len() <= whole.diagnostics.len());
                for (a, b) in d.iter().zip(&whole.diagnostics) {
                    prop_assert_eq!(a.step, b.step);
                }
            }
            Ok(Err(e)) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    /// Bytes flipped anywhere: no panic, no hang; an error that says what, or a read.
    #[test]
    fn flipped_bytes_never_panic(flips in proptest::collection::vec((0.0f64..1.0, 1u8..=255), 1..6)) {
        let src = sample_recording();
        let mut bytes = std::fs::read(&src).unwrap();
        for (at, x) in &flips {
            let i = (at * bytes.len() as f64) as usize % bytes.len();
            bytes[i] ^= x;
        }
        let p = src.with_file_name(format!("flip-{}.mcap", flips.len() * 1000 + (flips[0].0 * 1e6) as usize));
        std::fs::write(&p, &bytes).unwrap();
        let got = std::panic::catch_unwind(|| Recording::open(&p).map(|r| r.diagnostics.len()));
        let _ = std::fs::remove_file(&p);
        prop_assert!(got.is_ok(), "panicked on flips {:?}", flips);
    }
}

/// SIGTERM mid-run: exit 143, the recording complete with an `interrupted` event; `run
/// --resume` without --max-steps keeps the recorded cap, says so, and ends where an
/// uninterrupted run with that cap ends, with its numbers.
#[test]
fn sigterm_closes_the_recording_and_resume_keeps_the_step_cap() {
    let d = scratch("sigterm");
    let rec = d.join("cut.mcap");
    let args = [
        "run",
        "square-lattice",
        "--set",
        "numerics.flow_solver=explicit",
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=40",
        "--set",
        "record.particles_every=50",
        "--set",
        "time.steady_tol=1e-15",
        "--max-steps",
        "1500",
        "--threads",
        "1",
    ];
    let child = Command::new(EXE)
        .args(args)
        .args(["--out", rec.to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // wait for the run to be stepping (a second of recording on disk), then stop it
    let t0 = std::time::Instant::now();
    while Recording::open(&rec).map_or(true, |r| r.diagnostics.len() < 3) {
        assert!(
            t0.elapsed().as_secs() < 60,
            "the run never started recording"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    // SAFETY: kill(2) on our child's pid
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{stderr}");
    assert!(
        stderr.contains("SIGTERM") && stderr.contains("--resume"),
        "{stderr}"
    );
    let r = Recording::open(&rec).unwrap();
    assert!(r.complete, "the interrupted recording has no summary");
    let last = r.events.last().unwrap();
    assert_eq!(
        last.kind,
        poresph::data::EventKind::Interrupted,
        "{:?}",
        r.events
    );
    let cut_at = last.step;
    assert!(cut_at < 1500, "the run ended before the signal: {cut_at}");
    // resume without the flag: the recorded cap of 1500 steps, not the scene's 10,000
    let rec2 = d.join("resumed.mcap");
    let out = Command::new(EXE)
        .args([
            "run",
            "--resume",
            rec.to_str().unwrap(),
            "--out",
            rec2.to_str().unwrap(),
            "--json",
            "--threads",
            "1",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("recorded run's --max-steps 1500"),
        "the start line does not say so: {stderr}"
    );
    let resumed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let whole = {
        let out = Command::new(EXE)
            .args(args)
            .args(["--no-record", "--json"])
            .output()
            .unwrap();
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    assert_eq!(resumed["steps"], 1500);
    assert_eq!(resumed["steps"], whole["steps"]);
    assert_eq!(
        resumed["darcy_velocity"], whole["darcy_velocity"],
        "the resumed run's numbers differ from an uninterrupted one (cut at step {cut_at})"
    );
}

/// A recording onto a file system that fills up (a 2 MiB tmpfs): the run stops with exit 4
/// and a message that says so; the part written reads, and `recover` completes it.
#[test]
#[cfg_attr(
    not(poresph_root),
    ignore = "SKIPPED: mounting the small tmpfs takes root (CI runs as root)"
)]
fn a_full_disk_stops_the_run_with_a_readable_recording() {
    let d = scratch("full");
    let mnt = d.join("small");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=2m",
            "tmpfs",
            mnt.to_str().unwrap(),
        ])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        mounted,
        "mount -t tmpfs failed although the tests run as root"
    );
    let rec = mnt.join("run.mcap");
    let out = Command::new(EXE)
        .args([
            "run",
            "square-lattice",
            "--set",
            "numerics.flow_solver=explicit",
            "--set",
            "resolution.length=\"cell\"",
            "--set",
            "resolution.across=60",
            "--set",
            "record.particles_every=25",
            "--max-steps",
            "20000",
            "--threads",
            "1",
            "--out",
            rec.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let read = Recording::open(&rec).map(|r| (r.complete, r.diagnostics.len()));
    let recovered = d.join("recovered.mcap");
    let rec_out = Command::new(EXE)
        .args([
            "recover",
            rec.to_str().unwrap(),
            recovered.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let _ = Command::new("umount").arg(&mnt).status();
    assert_eq!(out.status.code(), Some(4), "{stderr}");
    assert!(stderr.contains("can no longer be written"), "{stderr}");
    let (complete, records) = read.unwrap();
    assert!(
        !complete && records > 0,
        "the part written should read: {records} records"
    );
    assert!(
        rec_out.status.success(),
        "{}",
        String::from_utf8_lossy(&rec_out.stderr)
    );
    assert!(Recording::open(&recovered).unwrap().complete);
}

/// A resolution far beyond the machine: exit 2 at once, naming the key, the estimate and the
/// memory available (it used to sit silent allocating).
#[test]
fn a_scene_too_big_for_the_machine_is_refused_at_once() {
    let t0 = std::time::Instant::now();
    let out = Command::new(EXE)
        .args(["run", "--set", "resolution.across=100000", "--no-record"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    for n in ["resolution.across", "particles", "GiB", "available"] {
        assert!(stderr.contains(n), "lacks '{n}': {stderr}");
    }
    assert!(t0.elapsed().as_secs() < 10, "took {:?}", t0.elapsed());
    let out = Command::new(EXE)
        .args(["sweep", "plan", "/no/such/sweep.toml", "--out", "/tmp/x"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// The cell problem's carriers count in the memory estimate, before anything is allocated:
/// with the memory between what the explicit flow of a sphere array needs and what the same
/// flow with its cell problem needs, the flow is let through and the cell problem refused,
/// naming the key that set the spacing.
#[test]
fn a_cell_problem_too_big_for_the_memory_is_refused_before_the_flow() {
    let scene = |name: &str| {
        poresph::load_scene(
            name,
            &[
                "resolution.across=40".into(),
                "numerics.flow_solver=\"explicit\"".into(),
            ],
        )
        .unwrap()
    };
    let (flow, cell) = (scene("sphere-sc"), scene("sphere-sc-dispersion"));
    let (f, c) = (flow.footprint(), cell.footprint());
    assert_eq!(f.particles, c.particles);
    // the cell problem's pairs (both rows, within the support) outweigh the flow's half list
    assert!(c.bytes > 1.5 * f.bytes, "{f:?} against {c:?}");
    let between = Some(0.5 * (f.bytes + c.bytes));
    let check = |s: &poresph::Resolved| {
        poresph::run::session::check_footprint(s, between, &mut poresph::run::Quiet)
    };
    assert!(check(&flow).is_ok());
    let refusal = check(&cell).unwrap_err().to_string();
    for n in ["resolution.across", "GiB", "available"] {
        assert!(refusal.contains(n), "lacks '{n}': {refusal}");
    }
}
