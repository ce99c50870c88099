//! `poresph verify`: the quick tier passes (every physics against its exact or published
//! reference, at the tolerance the docs claim), and a planned verify folder is judged the same
//! by `verify --collect` as by the run that made it.

use std::process::Command;

const EXE: &str = env!("CARGO_BIN_EXE_poresph");

#[test]
fn the_quick_tier_passes_and_collects_to_the_same_table() {
    let dir = std::env::temp_dir().join(format!("poresph-verify-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let out = Command::new(EXE)
        .args(["verify", "--json", "--jobs", "2", "--dir", d])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let verdicts: Vec<serde_json::Value> = serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {text}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let failed: Vec<String> = verdicts
        .iter()
        .filter(|v| v["passed"] != true)
        .map(|v| {
            format!(
                "{}: {} vs {} ({})",
                v["case"], v["value"], v["reference"], v["error"]
            )
        })
        .collect();
    assert!(
        failed.is_empty(),
        "verify cases failed:\n{}",
        failed.join("\n")
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // every physics the issue names is in the quick tier (the arrays' flow is the steady
    // solve; the explicit run is its cross-check)
    for physics in [
        "flow",
        "channel",
        "explicit",
        "tensor",
        "diffusivity",
        "composite",
        "source",
        "cell",
        "plume",
        "tracers",
    ] {
        assert!(
            verdicts.iter().any(|v| v["physics"] == physics),
            "no quick case of {physics}"
        );
    }
    // the same folder judged again from its recordings alone: the same values
    let again = Command::new(EXE)
        .args(["verify", "--json", "--collect", d])
        .output()
        .unwrap();
    assert!(again.status.success());
    let collected: Vec<serde_json::Value> = serde_json::from_slice(&again.stdout).unwrap();
    let values = |v: &[serde_json::Value]| -> Vec<(String, String)> {
        v.iter()
            .map(|x| (x["case"].to_string(), x["value"].to_string()))
            .collect()
    };
    assert_eq!(values(&verdicts), values(&collected));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_cases_and_bad_folders_are_refused_by_name() {
    let out = Command::new(EXE)
        .args(["verify", "--list", "--case", "flow/square-n0.5/kk"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--case") && err.contains("flow/square-n0.5/k"),
        "{err}"
    );
    let out = Command::new(EXE)
        .args(["verify", "--collect", "/nonexistent/verify"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn the_full_tier_plans_as_a_sweep_with_every_published_table() {
    let dir = std::env::temp_dir().join(format!("poresph-verify-plan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    let out = Command::new(EXE)
        .args(["verify", "--full", "--plan", d])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let cases: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("verify.json")).unwrap()).unwrap();
    for table in [
        "table-3.1/",
        "table-3.2/",
        "table-4.1/",
        "table-4.2/",
        "table-5.1/",
        "table-5.3/",
    ] {
        assert!(
            cases
                .iter()
                .any(|c| c["name"].as_str().unwrap().starts_with(table)),
            "no {table} case"
        );
    }
    // one task per distinct run: fewer tasks than cases (a run serves several quantities)
    let tasks = manifest["tasks"].as_array().unwrap().len();
    assert!(
        tasks < cases.len() && tasks > 40,
        "{tasks} tasks for {} cases",
        cases.len()
    );
    // a collect before anything ran names every case as not run, and fails
    let out = Command::new(EXE)
        .args(["verify", "--collect", d])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("not run yet"));
    let _ = std::fs::remove_dir_all(&dir);
}
