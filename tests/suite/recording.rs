//! Recording to MCAP and replaying offline (issue 3): run and replay agree, the files survive a
//! kill, unknown schema versions are refused, and tracer results do not depend on how often
//! the tracers were recorded.

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_poresph"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("poresph-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = bin().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text[text.find('{').unwrap()..])
        .unwrap_or_else(|e| panic!("{args:?}: {e}: {text}"))
}

fn run_to(path: &Path, scene: &str, sets: &[&str]) -> serde_json::Value {
    let mut args = vec!["run", scene, "--out", path.to_str().unwrap(), "--json"];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    json(&args)
}

#[test]
fn run_and_replay_agree_on_every_flow_number() {
    let rec = tmp("square.mcap");
    let live = run_to(
        &rec,
        "square-lattice",
        &[
            "resolution.length=\"cell\"",
            "resolution.across=30",
            "numerics.flow_solver=explicit",
        ],
    );
    let replay = json(&["analyze", "flow", rec.to_str().unwrap(), "--json"]);
    let live = live.as_object().unwrap();
    for (k, v) in live {
        if k == "wall_seconds" || k == "recording" {
            continue;
        }
        assert_eq!(
            Some(v),
            replay.get(k),
            "key {k}: run {v} vs replay {:?}",
            replay.get(k)
        );
    }
    // info lists the channels with their counts
    let info = json(&["info", rec.to_str().unwrap(), "--json"]);
    assert_eq!(info["complete"], true);
    let chans = info["channels"].as_array().unwrap();
    let count = |t: &str| {
        chans
            .iter()
            .find(|c| c["topic"] == t)
            .map(|c| c["messages"].as_u64().unwrap())
            .unwrap_or(0)
    };
    let steps = live["steps"].as_u64().unwrap();
    // one record at t = 0, one every 20 steps, and the last step
    let expected = 1 + steps / 20 + !steps.is_multiple_of(20) as u64;
    assert_eq!(count("/diagnostics"), expected);
    assert!(count("/particles") >= 2 && count("/events") >= 3 && count("/viz/particles") >= 1);
}

#[test]
fn channel_replay_reproduces_the_profile_error() {
    let rec = tmp("poiseuille.mcap");
    let live = run_to(
        &rec,
        "poiseuille",
        &["resolution.across=20", "time.end=0.2"],
    );
    let replay = json(&["analyze", "flow", rec.to_str().unwrap(), "--json"]);
    assert_eq!(live["profile_error"], replay["profile_error"]);
    // a time window: the flow results at the last record before t = 0.1 s
    let early = json(&[
        "analyze",
        "flow",
        rec.to_str().unwrap(),
        "--to",
        "0.1",
        "--json",
    ]);
    assert!(
        early["time"].as_f64().unwrap() <= 0.1 && early["time"].as_f64().unwrap() > 0.05,
        "{early}"
    );
    assert!(
        early["darcy_velocity"][0].as_f64().unwrap() < live["darcy_velocity"][0].as_f64().unwrap()
    );
    assert!(live["profile_error"].as_f64().unwrap() < 0.02);
    // CSV and Parquet of the series
    let csv = tmp("poiseuille.csv");
    let pq = tmp("poiseuille.parquet");
    let out = bin()
        .args([
            "analyze",
            "flow",
            rec.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--parquet",
            pq.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text
        .lines()
        .next()
        .unwrap()
        .starts_with("time,step,tau,v_x"));
    assert_eq!(
        text.lines().count() as u64,
        1 + 1
            + live["steps"].as_u64().unwrap() / 50
            + !live["steps"].as_u64().unwrap().is_multiple_of(50) as u64
    );
    assert_eq!(&std::fs::read(&pq).unwrap()[..4], b"PAR1");
}

#[test]
fn a_killed_run_leaves_a_readable_recording() {
    let rec = tmp("killed.mcap");
    let mut child = bin()
        .args([
            "run",
            "square-lattice",
            "--set",
            "numerics.flow_solver=explicit",
            "--set",
            "resolution.length=\"cell\"",
            "--set",
            "resolution.across=30",
            "--set",
            "time.steady_tol=1e-12",
            "--set",
            "time.end=100",
            "--out",
            rec.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(3500));
    child.kill().unwrap();
    child.wait().unwrap();
    let info = json(&["info", rec.to_str().unwrap(), "--json"]);
    assert_eq!(info["complete"], false);
    let chans = info["channels"].as_array().unwrap();
    let diag = chans.iter().find(|c| c["topic"] == "/diagnostics").unwrap();
    // chunks close at least once a second, so at most about a second of records is lost
    assert!(diag["messages"].as_u64().unwrap() > 5, "{info}");
    let flow = json(&["analyze", "flow", rec.to_str().unwrap(), "--json"]);
    assert!(flow["permeability"].as_f64().unwrap() > 0.0);

    // `recover` rewrites it with a summary, keeping every message that was readable
    let fixed = tmp("killed-recovered.mcap");
    let out = bin()
        .args(["recover", rec.to_str().unwrap(), fixed.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info2 = json(&["info", fixed.to_str().unwrap(), "--json"]);
    assert_eq!(info2["complete"], true);
    assert_eq!(info2["channels"], info["channels"]);
    assert_eq!(
        json(&["analyze", "flow", fixed.to_str().unwrap(), "--json"]),
        flow
    );
    // and its summary counts every message
    let bytes = std::fs::read(&fixed).unwrap();
    let summary = mcap::read::Summary::read(&bytes)
        .unwrap()
        .expect("a summary");
    let total: u64 = chans.iter().map(|c| c["messages"].as_u64().unwrap()).sum();
    assert_eq!(summary.stats.expect("statistics").message_count, total);
    let _ = std::fs::remove_file(&rec);
    let _ = std::fs::remove_file(&fixed);
}

#[test]
fn an_unknown_major_schema_version_is_refused() {
    let path = tmp("future.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
        let mut w = mcap::Writer::new(f).unwrap();
        let mut meta = std::collections::BTreeMap::new();
        meta.insert("schema_version".to_string(), "2.0".to_string());
        w.write_metadata(&mcap::records::Metadata {
            name: "poresph".into(),
            metadata: meta,
        })
        .unwrap();
        w.finish().unwrap();
    }
    let out = bin()
        .args(["info", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("schema version 2.0") && err.contains("major version 1"),
        "{err}"
    );
}

/// A short tracer run on a coarse square array: tag at steady state, follow for `duration` s.
fn convection(path: &Path, every: u32) -> serde_json::Value {
    run_to(
        path,
        "convection-square",
        &[
            "resolution.across=30",
            "tracers.duration=8",
            &format!("record.tracers_every={every}"),
        ],
    )
}

#[test]
fn tracer_results_do_not_depend_on_the_recording_interval() {
    let a = tmp("conv1.mcap");
    let b = tmp("conv50.mcap");
    convection(&a, 1);
    convection(&b, 50);
    let ta = json(&["analyze", "tortuosity", a.to_str().unwrap(), "--json"])["tortuosity"]
        .as_f64()
        .unwrap();
    let cleanup = [a.clone(), b.clone()];
    let tb = json(&["analyze", "tortuosity", b.to_str().unwrap(), "--json"])["tortuosity"]
        .as_f64()
        .unwrap();
    assert!((ta / tb - 1.0).abs() < 0.005, "tortuosity {ta} vs {tb}");
    let sa = json(&["analyze", "seepage", a.to_str().unwrap(), "--json"]);
    let sb = json(&["analyze", "seepage", b.to_str().unwrap(), "--json"]);
    let (va, vb) = (
        sa["seepage_velocity"]["L"].as_f64().unwrap(),
        sb["seepage_velocity"]["L"].as_f64().unwrap(),
    );
    assert!((va / vb - 1.0).abs() < 0.005, "v_s {va} vs {vb}");
    assert!(ta > 1.0 && ta < 1.3, "tortuosity {ta}");
    for f in cleanup {
        let _ = std::fs::remove_file(f);
    }
}

#[test]
fn seepage_velocity_equals_darcy_velocity_over_porosity() {
    // eqs 3.62, 5.4 and 5.17: with every fluid particle a tracer, dM1/dt = v / n_p (n_p the
    // porosity the particles represent), so v_s = dM1/dt n_p / n = v / n and n_eff = n; the
    // share the JSON reports is n_p / n.
    let rec = tmp("conv-neff.mcap");
    let live = convection(&rec, 50);
    let s = json(&["analyze", "seepage", rec.to_str().unwrap(), "--json"]);
    let n_rep = live["porosity"]["represented"].as_f64().unwrap();
    let n = live["porosity"]["nominal"].as_f64().unwrap();
    let v_s = s["seepage_velocity"]["L"].as_f64().unwrap();
    let v = s["darcy_velocity"]["L"].as_f64().unwrap();
    let n_eff = s["effective_porosity"].as_f64().unwrap();
    let share = s["represented_share"].as_f64().unwrap();
    eprintln!(
        "v_s = {v_s:.5e}, v/n = {:.5e}, n_eff = {n_eff:.5}, n = {n:.5}, n represented = {n_rep:.5}, share {share:.5}",
        v / n
    );
    assert!((v_s / (v / n) - 1.0).abs() < 0.005);
    assert!((n_eff / n - 1.0).abs() < 0.005);
    assert!((share / (n_rep / n) - 1.0).abs() < 0.005);
    // transverse drift is small for a force along a symmetry line
    assert!(s["seepage_velocity"]["T"].as_f64().unwrap().abs() < 0.01 * v_s);
    let d = json(&["analyze", "dispersion", rec.to_str().unwrap(), "--json"]);
    assert!((d["m0"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!(d["D_L"].as_f64().unwrap() > 0.0);
}

/// A run's final results without what legitimately differs between two runs of it.
fn results(mut v: serde_json::Value) -> serde_json::Value {
    let m = v.as_object_mut().unwrap();
    m.remove("wall_seconds");
    m.remove("recording");
    v
}

/// Runs `scene` with `sets` whole and cut by `--max-steps cut`, resumes the cut run, and
/// asserts that the continuation ends bit for bit like the whole run: its results, its last
/// /particles snapshot, and the replays `analyses` of its recording.
fn resumes_bit_for_bit(tag: &str, scene: &str, sets: &[&str], cut: u64, analyses: &[&str]) {
    let [full, part, cont] = ["full", "part", "cont"].map(|k| tmp(&format!("{tag}-{k}.mcap")));
    let a = run_to(&full, scene, sets);
    assert!(
        a["steps"].as_u64().unwrap() > cut,
        "the full run must go past the cut"
    );
    let cut_text = cut.to_string();
    let mut args = vec![
        "run",
        scene,
        "--max-steps",
        &cut_text,
        "--out",
        part.to_str().unwrap(),
        "--json",
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    assert_eq!(json(&args)["steps"], cut);
    // the cut run's --max-steps is recorded and a resume keeps it (tests/hardening.rs); a
    // larger cap lets the continuation run to the scene's own end
    let c = json(&[
        "run",
        "--resume",
        part.to_str().unwrap(),
        "--max-steps",
        "100000",
        "--out",
        cont.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(results(c), results(a), "final results after resuming");
    assert_eq!(
        last_message(&cont, "/particles"),
        last_message(&full, "/particles"),
        "final /particles snapshot"
    );
    // the continued recording replays like the uninterrupted one
    for what in analyses {
        let x = json(&["analyze", what, full.to_str().unwrap(), "--json"]);
        let y = json(&["analyze", what, cont.to_str().unwrap(), "--json"]);
        assert_eq!(x, y, "analyze {what}");
    }
    for p in [&full, &part, &cont] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn a_resumed_run_ends_bit_for_bit_like_an_uninterrupted_one() {
    // convection: a flow phase, steady state, tagging, then tracers; cut after tagging (steady
    // and tagged at about step 550 of 1,239)
    resumes_bit_for_bit(
        "convection",
        "convection-square",
        &[
            "resolution.length=throat",
            "resolution.across=12",
            "tracers.duration=2",
            "record.particles_every=500",
        ],
        1000,
        &["flow", "tortuosity", "seepage", "dispersion"],
    );
}

/// A 3D explicit run (the simple cubic array: every axis periodic, crossings along z too)
/// resumes bit for bit as the plane's runs do.
#[test]
fn a_resumed_three_dimensional_run_ends_bit_for_bit_like_an_uninterrupted_one() {
    resumes_bit_for_bit(
        "sphere",
        "sphere-sc",
        &[
            "resolution.across=14",
            "numerics.flow_solver=\"explicit\"",
            "time.end=0.2",
            "record.particles_every=40",
        ],
        100,
        &["flow"],
    );
}

#[test]
fn a_killed_run_resumes_to_the_same_numbers() {
    let sets = [
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=30",
        "--set",
        "time.steady_tol=1e-12",
        "--set",
        "time.max_steps=6000",
        "--set",
        "record.particles_every=200",
        "--set",
        "numerics.flow_solver=explicit",
    ];
    let (full, killed, cont) = (tmp("k-full.mcap"), tmp("k-killed.mcap"), tmp("k-cont.mcap"));
    let mut args = vec![
        "run",
        "square-lattice",
        "--json",
        "--out",
        full.to_str().unwrap(),
    ];
    args.extend(sets);
    let a = json(&args);
    let mut args = vec!["run", "square-lattice", "--out", killed.to_str().unwrap()];
    args.extend(sets);
    let mut child = bin()
        .args(&args)
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // kill once the file holds a snapshot after step 0 (however loaded the machine), at most 120 s
    let snapshots = |info: &serde_json::Value| {
        info["channels"]
            .as_array()
            .and_then(|c| c.iter().find(|c| c["topic"] == "/particles"))
            .map_or(0, |c| c["messages"].as_u64().unwrap())
    };
    let t0 = std::time::Instant::now();
    loop {
        std::thread::sleep(std::time::Duration::from_millis(200));
        let out = bin()
            .args(["info", killed.to_str().unwrap(), "--json"])
            .output()
            .unwrap();
        let seen =
            serde_json::from_slice::<serde_json::Value>(&out.stdout).map_or(0, |v| snapshots(&v));
        assert!(
            t0.elapsed().as_secs() < 120 && child.try_wait().unwrap().is_none(),
            "no second snapshot before the run ended or within 120 s"
        );
        if seen >= 2 {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let info = json(&["info", killed.to_str().unwrap(), "--json"]);
    assert!(info["complete"] == false && snapshots(&info) >= 2, "{info}");
    let c = json(&[
        "run",
        "--resume",
        killed.to_str().unwrap(),
        "--out",
        cont.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(
        results(c),
        results(a),
        "final results after resuming a killed run"
    );
    // it resumed from a snapshot after step 0, and its final state is the full run's, bit for bit
    let cinfo = json(&["info", cont.to_str().unwrap(), "--json"]);
    let resumed = cinfo["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "resumed")
        .expect("a resumed event");
    assert!(resumed["step"].as_u64().unwrap() > 0, "{resumed}");
    assert_eq!(
        last_message(&cont, "/particles"),
        last_message(&full, "/particles"),
        "final /particles snapshot"
    );
    for p in [&full, &killed, &cont] {
        let _ = std::fs::remove_file(p);
    }
}

/// The payload of the last message on `topic`.
fn last_message(path: &Path, topic: &str) -> Vec<u8> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .last()
        .map(|m| m.data.into_owned())
        .expect("a message")
}

#[test]
fn resume_refuses_a_recording_without_snapshots() {
    let rec = tmp("nosnap.mcap");
    run_to(
        &rec,
        "poiseuille",
        &[
            "resolution.across=10",
            "time.end=0.001",
            "record.particles_every=0",
            "time.steady_tol=1e-12",
        ],
    );
    // the final snapshot is always written; a file cut before any snapshot has none
    let bytes = std::fs::read(&rec).unwrap();
    let cut = tmp("nosnap-cut.mcap");
    std::fs::write(&cut, &bytes[..600.min(bytes.len())]).unwrap();
    let out = bin()
        .args(["run", "--resume", cut.to_str().unwrap(), "--no-record"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no /particles snapshot") || err.contains("metadata"),
        "{err}"
    );
}
