#![allow(dead_code)]
use poresph::data::RunSummary;
use poresph::run::{run, summarise};
use poresph::{load_scene, Simulation};

pub fn run_scene(name: &str, overrides: &[&str]) -> RunSummary {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scene = load_scene(name, &o).unwrap_or_else(|e| panic!("{name} {overrides:?}: {e}"));
    let mut sim = Simulation::new(scene);
    let out = run(&mut sim, None, &mut poresph::run::Quiet)
        .unwrap_or_else(|e| panic!("{name} {overrides:?}: {e}"));
    summarise(&sim, &out)
}

/// One row of a reference table (tests/data, copied from the report's tables).
pub struct FlowRow {
    pub n: f64,
    pub r_mm: f64,
    pub force: f64,
    pub c: f64,
    pub v_x: f64,
    pub k: f64,
    pub fbar_d: f64,
}

pub fn flow_table(file: &str) -> Vec<FlowRow> {
    let path = format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (cn, cr, cf, cc, cv, ck, cd) = (
        col("n"),
        col("R_mm"),
        col("F_m_s2"),
        col("c_m_s"),
        col("v_x_m_s"),
        col("k_x_m2"),
        col("Fbar_d"),
    );
    lines
        .map(|l| {
            let f: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().unwrap_or(f64::NAN))
                .collect();
            FlowRow {
                n: f[cn],
                r_mm: f[cr],
                force: f[cf],
                c: f[cc],
                v_x: f[cv],
                k: f[ck],
                fbar_d: f[cd],
            }
        })
        .collect()
}

/// F/(mu U) of Sangani and Acrivos (1982) for a square array at solid fraction phi
/// (`poresph::exact`, from tests/data/sangani_acrivos_square.csv).
pub fn sangani_acrivos_drag(phi: f64) -> f64 {
    poresph::exact::sangani_acrivos_square_drag(phi).expect("phi outside the table")
}

/// Runs the binary and parses the JSON object it prints.
pub fn json(args: &[&str]) -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(&text[text.find('{').unwrap()..]).unwrap()
}

/// One row of Table 5.3.
pub struct Case {
    pub scene: &'static str,
    pub tortuosity: f64,
    pub v_s: f64,
    pub v: f64,
    pub n_eff: f64,
}

/// Table 5.3 (tests/data/transport.csv).
pub fn transport_table() -> Vec<Case> {
    let text = std::fs::read_to_string(format!(
        "{}/tests/data/transport.csv",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let names = [
        "convection-square",
        "convection-staggered",
        "convection-staggered-30",
        "convection-hexagonal",
        "convection-hexagonal-45",
    ];
    text.lines()
        .filter(|l| l.starts_with("convection"))
        .zip(names)
        .map(|(l, scene)| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| f[i].parse::<f64>().unwrap();
            Case {
                scene,
                tortuosity: num(7),
                v_s: num(8),
                v: num(10),
                n_eff: num(11),
            }
        })
        .collect()
}

#[allow(unused_imports)]
pub use poresph::exact::{perrins_hexagonal_d_star, rayleigh_square_d_star};

/// Runs a diffusion scene through the library and returns its summary.
pub fn run_diffusion(name: &str, overrides: &[&str]) -> poresph::data::DiffusionSummary {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scene = load_scene(name, &o).unwrap_or_else(|e| panic!("{name} {overrides:?}: {e}"));
    let mut sim = poresph::solver::diffusion::DiffusionSim::new(scene);
    poresph::run::run_diffusion(&mut sim, None, &mut poresph::run::Quiet)
        .unwrap_or_else(|e| panic!("{name} {overrides:?}: {e}"))
}

/// Reads a reference CSV of tests/data (comment lines start with '#') as rows of named fields.
pub fn csv_rows(file: &str) -> Vec<std::collections::BTreeMap<String, String>> {
    let text = std::fs::read_to_string(format!("{}/tests/data/{file}", env!("CARGO_MANIFEST_DIR")))
        .unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|s| s.trim().to_string()))
                .collect()
        })
        .collect()
}

pub fn num(row: &std::collections::BTreeMap<String, String>, k: &str) -> f64 {
    row[k].trim_end_matches('%').parse().unwrap()
}

/// The `source_released` event of a recording (its `time` and `step`), from `info --json`.
pub fn release_event(recording: &str) -> serde_json::Value {
    json(&["info", recording, "--json"])["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "source_released")
        .unwrap_or_else(|| panic!("{recording}: no source_released event"))
        .clone()
}
