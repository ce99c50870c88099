//! The recording read by a reader nobody here wrote: the reference Python MCAP reader (PyPI
//! `mcap`, `msgpack`, `jsonschema`, installed into a virtualenv by .ci/run): the same channels
//! and counts, zstd chunks, our metadata and schemas, msgpack payloads, and every
//! /viz/particles message valid against the foxglove.PointCloud JSON Schema published in the
//! npm package @foxglove/schemas (fetched from the npm registry by .ci/run).

use crate::common;
use common::json;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python to use: $PORESPH_PYTHON, else the virtualenv .ci/run makes, else python3.
fn python() -> String {
    if let Ok(p) = std::env::var("PORESPH_PYTHON") {
        return p;
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/ci-venv/bin/python");
    if venv.exists() {
        return venv.display().to_string();
    }
    "python3".into()
}

/// The published PointCloud schema: $PORESPH_FOXGLOVE_SCHEMAS/PointCloud.json, or where
/// .ci/run puts it.
fn published_schema() -> Option<PathBuf> {
    let dir = std::env::var("PORESPH_FOXGLOVE_SCHEMAS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/foxglove-schemas")
        });
    let p = dir.join("PointCloud.json");
    p.exists().then_some(p)
}

/// Without the Python packages and the schema (see build.rs) the test is listed as ignored,
/// with the reason; CI, which installs them, must run it.
#[test]
#[cfg_attr(
    not(poresph_interop),
    ignore = "SKIPPED: needs a Python with mcap, msgpack and jsonschema and the published PointCloud schema; bash .ci/run installs them"
)]
fn python_mcap_reader_reads_our_recordings() {
    let py = python();
    let schema = published_schema();
    assert!(
        schema.is_some(),
        "the published PointCloud schema (see .ci/run)"
    );
    let schema = schema.unwrap();
    let rec = std::env::temp_dir().join(format!("poresph-interop-{}.mcap", std::process::id()));
    let r = rec.to_str().unwrap();
    json(&[
        "run",
        "convection-square",
        "--set",
        "resolution.length=throat",
        "--set",
        "resolution.across=12",
        "--set",
        "tracers.duration=2",
        "--set",
        "record.viz_every=100",
        "--out",
        r,
        "--json",
    ]);
    let script = format!(
        "{}/tests/interop/read_recording.py",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = Command::new(&py)
        .args([script.as_str(), r, schema.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "python reader failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let py: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let info = json(&["info", r, "--json"]);
    for c in info["channels"].as_array().unwrap() {
        let topic = c["topic"].as_str().unwrap();
        assert_eq!(
            py["counts"][topic], c["messages"],
            "message count on {topic} (counted by the Python reader)"
        );
    }
    assert_eq!(py["compression"], serde_json::json!(["zstd"]));
    assert_eq!(py["schema_version"], info["schema_version"]);
    let clouds = info["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["topic"] == "/viz/particles")
        .unwrap()["messages"]
        .as_u64()
        .unwrap();
    assert!(clouds >= 2);
    assert_eq!(py["clouds_validated"].as_u64().unwrap(), clouds);
    assert_eq!(
        py["cloud_errors"],
        serde_json::json!([]),
        "against the published foxglove.PointCloud schema"
    );
    assert_eq!(py["embedded_schema_is_published"], true);
    assert_eq!(py["scene_name"], "convection-square");
    let particles = info["particles"]["fluid"].as_u64().unwrap()
        + info["particles"]["boundary"].as_u64().unwrap();
    assert_eq!(py["particles"].as_u64().unwrap(), particles);
    assert_eq!(py["particle_fields_equal_length"], true);
    assert_eq!(py["cloud_points"].as_u64().unwrap(), particles);
    assert_eq!(
        py["cloud_fields"],
        serde_json::json!(["x", "y", "speed", "pressure", "kind"])
    );
    assert_eq!(
        py["tracers"].as_u64().unwrap(),
        info["particles"]["fluid"].as_u64().unwrap()
    );
    // every message valid against the schema its channel embeds (ours, from schemas/)
    assert!(py["own_schema_validated"].as_u64().unwrap() > 0);
    assert_eq!(
        py["own_schema_errors"],
        serde_json::json!([]),
        "against the schemas in schemas/"
    );
    // the point cloud written with the first snapshot holds its positions (as float32)
    assert_eq!(
        py["cloud_vs_particles_compared"].as_u64().unwrap(),
        particles
    );
    assert_eq!(
        py["cloud_vs_particles_max_diff"].as_f64().unwrap(),
        0.0,
        "x, y of /viz/particles against /particles at t = 0"
    );
    // the flow results are the steady state's: the Python reader's record at that time
    let flow = json(&["analyze", "flow", r, "--json"]);
    let steady = flow["steady_time"].as_f64().unwrap();
    let at_steady = py["darcy_velocity_by_time"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e[0].as_f64() == Some(steady))
        .unwrap_or_else(|| panic!("no /diagnostics record at t = {steady}"));
    for k in 0..2 {
        let (a, b) = (
            at_steady[1][k].as_f64().unwrap(),
            flow["darcy_velocity"][k].as_f64().unwrap(),
        );
        assert!(
            (a - b).abs() <= 1e-12 * a.abs().max(b.abs()),
            "Darcy velocity {a} vs {b}"
        );
    }
    let _ = std::fs::remove_file(&rec);
}

/// `poresph export vtk REC --out DIR`, which must succeed.
fn export_vtk(rec: &str, out: &Path) {
    let done = Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(["export", "vtk", rec, "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        done.status.success(),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
}

/// The JSON a script of tests/interop/ prints, run by the interop Python.
fn interop_script(script: &str, args: &[&str]) -> serde_json::Value {
    let path = format!("{}/tests/interop/{script}", env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(python())
        .arg(&path)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `export vtk` read back by VTK's own XML reader (PyPI vtk): every array of every snapshot
/// equal to the recording's, bit for bit, and the .pvd times equal to the snapshots' times.
#[test]
#[cfg_attr(
    not(poresph_vtk),
    ignore = "SKIPPED: needs a Python with mcap, msgpack, numpy and vtk; bash .ci/run installs them"
)]
fn vtk_reader_reads_our_export_back_equal() {
    let tmp = std::env::temp_dir().join(format!("poresph-vtk-{}", std::process::id()));
    let rec = tmp.with_extension("mcap");
    let r = rec.to_str().unwrap();
    json(&[
        "run",
        "dispersion-square",
        "--set",
        "resolution.across=20",
        "--set",
        "transport.cells=[5,1]",
        "--set",
        "transport.source_cell=[2,0]",
        "--set",
        "transport.duration=1",
        "--set",
        "record.particles_every=300",
        "--out",
        r,
        "--json",
    ]);
    export_vtk(r, &tmp);
    let py = interop_script("read_vtk.py", &[r, tmp.to_str().unwrap()]);
    let info = json(&["info", r, "--json"]);
    let count = |topic: &str| {
        info["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            .map_or(0, |c| c["messages"].as_u64().unwrap())
    };
    assert!(
        count("/particles") >= 3 && count("/concentration") >= 1,
        "{info}"
    );
    assert_eq!(py["particle_files"].as_u64().unwrap(), count("/particles"));
    assert_eq!(
        py["concentration_files"].as_u64().unwrap(),
        count("/concentration")
    );
    assert_eq!(py["mismatches"], serde_json::json!([]));
    assert_eq!(py["max_diff"].as_f64().unwrap(), 0.0);
    assert_eq!(py["times_match"], true);
    // --from / --to keep only the snapshots inside the window
    let window = tmp.join("window");
    let out = Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args([
            "export",
            "vtk",
            r,
            "--from",
            "1e-6",
            "--out",
            window.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let files = std::fs::read_dir(&window)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with("particles-")
        })
        .count() as u64;
    assert_eq!(
        files,
        count("/particles") - 1,
        "the t = 0 snapshot is outside --from 1e-6"
    );
    let _ = std::fs::remove_dir_all(&tmp);
    let _ = std::fs::remove_file(&rec);
}

/// A voxel scene's `export vtk` writes the cell as ImageData: VTK's reader gives the volume the
/// run was given, voxel for voxel, at its voxel size, and the particles' frame's origin.
#[test]
#[cfg_attr(
    not(poresph_vtk),
    ignore = "SKIPPED: needs a Python with mcap, msgpack, numpy and vtk; bash .ci/run installs them"
)]
fn vtk_reader_reads_the_exported_volume_equal_to_the_given_one() {
    let tmp = std::env::temp_dir().join(format!("poresph-vti-{}", std::process::id()));
    let rec = tmp.with_extension("mcap");
    let r = rec.to_str().unwrap();
    json(&[
        "run",
        "volume",
        "--set",
        "resolution.dx=7.5e-5",
        "--set",
        "drive.tensor=false",
        "--out",
        r,
        "--json",
    ]);
    export_vtk(r, &tmp);
    let npy = format!("{}/media/sphere-sc-48.npy", env!("CARGO_MANIFEST_DIR"));
    let vti = tmp.join("volume.vti");
    let py = interop_script("read_vti.py", &[vti.to_str().unwrap(), npy.as_str()]);
    assert_eq!(py["cells"], serde_json::json!([48, 48, 48]), "{py}");
    assert_eq!(py["differing"], 0, "{py}");
    assert_eq!(py["origin"], serde_json::json!([0.0, 0.0, 0.0]), "{py}");
    for s in py["spacing"].as_array().unwrap() {
        assert_eq!(s.as_f64().unwrap(), 2.5e-5, "{py}");
    }
    let _ = std::fs::remove_dir_all(&tmp);
    let _ = std::fs::remove_file(&rec);
}

/// CI installs and starts what the environment tests need: there none of them may be
/// ignored (build.rs probes for each; `.ci/run` provides them).
#[test]
#[cfg_attr(
    not(poresph_ci),
    ignore = "SKIPPED: not under CI (CI unset when the tests were built): nothing to require"
)]
#[allow(clippy::assertions_on_constants)] // the constants are build.rs's findings
fn ci_runs_every_environment_test() {
    assert!(cfg!(poresph_interop), "CI needs {} with mcap, msgpack and jsonschema, and the published PointCloud schema (see .ci/run and build.rs)", python());
    assert!(
        cfg!(poresph_vtk),
        "CI needs {} with numpy and vtk for the VTK export test (see .ci/run and build.rs)",
        python()
    );
    assert!(
        cfg!(poresph_slurm),
        "CI needs a Slurm cluster answering sinfo for the scheduler test (.ci/slurm-up)"
    );
    assert!(
        cfg!(poresph_root),
        "CI runs as root: the full-disk test mounts a tmpfs"
    );
}

/// A volume as PoreSpy saves it (`np.save(path, im)`, `im[x, y, z]`, True = pore), C and
/// Fortran order: `image check` reads its axes as NumPy indexes them. The shape differs along
/// each axis, and a solid slab at x = 5 blocks x only.
#[test]
#[cfg_attr(
    not(poresph_vtk),
    ignore = "SKIPPED: needs a Python with numpy; bash .ci/run installs it"
)]
fn numpy_volumes_read_with_the_axes_numpy_gives_them() {
    let dir = std::env::temp_dir().join(format!("poresph-npy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let script = format!(
        "import numpy as np\nim = np.ones((20, 16, 12), dtype=bool)\nim[5, :, :] = False\nim[:, 3, 4] = False\nnp.save(r'{0}/c.npy', im)\nnp.save(r'{0}/f.npy', np.asfortranarray(im.astype(np.uint8) * 255))\n",
        dir.display()
    );
    let out = Command::new(python())
        .args(["-c", &script])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["c.npy", "f.npy"] {
        let path = dir.join(f);
        let v = json(&[
            "image",
            "check",
            path.to_str().unwrap(),
            "--voxel-size",
            "1e-5",
            "--json",
        ]);
        let m = &v["medium"];
        assert_eq!(m["dims"], serde_json::json!([20, 16, 12]), "{f}");
        assert_eq!(m["spans"], serde_json::json!([false, true, true]), "{f}");
        // the slab (16 x 12 voxels) and the line along x at (y, z) = (3, 4), less their crossing
        let solid = 16.0 * 12.0 + 20.0 - 1.0;
        let expected = 1.0 - solid / (20.0 * 16.0 * 12.0);
        let n = m["nominal_porosity"].as_f64().unwrap();
        assert!((n - expected).abs() < 1e-12, "{f}: {n} against {expected}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
