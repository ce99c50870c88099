//! Detects what the interop tests need (a Python with mcap, msgpack and jsonschema, and the
//! published Foxglove PointCloud schema; for the VTK export, the same Python with PyPI vtk;
//! `.ci/run` provides all of it), so that without them the tests show as ignored, with the
//! reason, in the test summary instead of passing silently.

use std::path::PathBuf;
use std::process::Command;

fn main() {
    println!("cargo:rustc-check-cfg=cfg(poresph_interop)");
    println!("cargo:rustc-check-cfg=cfg(poresph_vtk)");
    for v in ["PORESPH_PYTHON", "PORESPH_FOXGLOVE_SCHEMAS"] {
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
}
