//! Detects what the environment tests need, so that without it they show as ignored, with
//! the reason, in the test summary instead of passing silently: the interop tests (a Python
//! with mcap, msgpack and jsonschema, and the published Foxglove PointCloud schema; for the
//! VTK export, the same Python with PyPI vtk), the scheduler test (a Slurm cluster that
//! answers `sinfo`), the full-disk test (root, to mount a small tmpfs). `.ci/run` provides all
//! of it, and under CI (`CI` set) a test requires each (`ci_runs_every_environment_test`).
//! The probes run when the crate is built: after installing or starting one of these, rebuild
//! (`touch build.rs`).

use std::path::PathBuf;
use std::process::Command;

fn main() {
    println!("cargo:rustc-check-cfg=cfg(poresph_interop)");
    println!("cargo:rustc-check-cfg=cfg(poresph_vtk)");
    println!("cargo:rustc-check-cfg=cfg(poresph_slurm)");
    println!("cargo:rustc-check-cfg=cfg(poresph_root)");
    println!("cargo:rustc-check-cfg=cfg(poresph_ci)");
    for v in ["PORESPH_PYTHON", "PORESPH_FOXGLOVE_SCHEMAS", "CI"] {
        println!("cargo:rerun-if-env-changed={v}");
    }
    println!("cargo:rerun-if-changed=build.rs");
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let python = std::env::var("PORESPH_PYTHON")
        .unwrap_or_else(|_| root.join("target/ci-venv/bin/python").display().to_string());
    let schemas = std::env::var("PORESPH_FOXGLOVE_SCHEMAS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join("target/foxglove-schemas"));
    let python_ok = Command::new(&python)
        .args(["-c", "import mcap, msgpack, jsonschema"])
        .output()
        .is_ok_and(|o| o.status.success());
    if python_ok && schemas.join("PointCloud.json").exists() {
        println!("cargo:rustc-cfg=poresph_interop");
    }
    // the VTK export test reads our .vtp files with VTK's own reader (PyPI vtk)
    if python_ok
        && Command::new(&python)
            .args(["-c", "import numpy, vtkmodules.vtkIOXML"])
            .output()
            .is_ok_and(|o| o.status.success())
    {
        println!("cargo:rustc-cfg=poresph_vtk");
    }
    // the scheduler test submits a job array: a cluster must answer with at least one node
    let slurm = Command::new("sinfo")
        .args(["-h", "-o", "%t"])
        .output()
        .is_ok_and(|o| o.status.success() && !String::from_utf8_lossy(&o.stdout).trim().is_empty());
    if slurm {
        println!("cargo:rustc-cfg=poresph_slurm");
    }
    // the full-disk test mounts a 2 MiB tmpfs, which takes root
    let root_user = Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if root_user {
        println!("cargo:rustc-cfg=poresph_root");
    }
    if std::env::var_os("CI").is_some_and(|v| !v.is_empty()) {
        println!("cargo:rustc-cfg=poresph_ci");
    }
}
