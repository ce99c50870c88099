//! Bad input: clear messages naming the field, exit code 2, no panic. Unstable runs: exit code 3.

use std::process::Command;

fn poresph(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(args)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout);
    (out.status.code().unwrap_or(-1), text)
}

fn expect_input_error(args: &[&str], needles: &[&str]) {
    let (code, text) = poresph(args);
    assert_eq!(code, 2, "{args:?} -> {text}");
    assert!(!text.contains("panicked"), "{text}");
    for n in needles {
        assert!(text.contains(n), "{args:?}: message lacks '{n}': {text}");
    }
}

#[test]
fn bad_values_name_the_field_and_the_range() {
    expect_input_error(&["bench", "--repeat", "0"], &["--repeat", "1..=100"]);
    expect_input_error(
        &["run", "volume", "--set", "geometry.voxel_size=0"],
        &["geometry.voxel_size", "> 0"],
    );
    expect_input_error(
        &["run", "square-lattice", "--set", "geometry.dims=[2, 2, 2]"],
        &["geometry.dims", "only for lattice = \"image\""],
    );
    expect_input_error(
        &["run", "volume", "--set", "geometry.pixel_size=1e-6"],
        &["geometry.pixel_size", "not used by a volume"],
    );
    // a volume thinner along z than three kernel supports (8 voxels, 2e-4 m, under one support
    // at the default spacing): it used to run, the minimum image wrong, k off by a factor 4
    expect_input_error(
        &[
            "run",
            "volume",
            "--set",
            "geometry.crop=[[0, 48], [0, 48], [0, 8]]",
        ],
        &["resolution", "2.000e-4", "every axis", "geometry.crop"],
    );
    expect_input_error(
        &["bench", "--settle", "0.1", "--repeat", "3"],
        &["--repeat 3", "--settle", "--repeat 1"],
    );
    expect_input_error(&["run", "--set", "fluid.nu=-1"], &["fluid.nu", "> 0"]);
    expect_input_error(&["run", "--set", "fluid.rho0=0"], &["fluid.rho0", "> 0"]);
    expect_input_error(
        &["run", "--set", "resolution.dx=0"],
        &["resolution.dx", "> 0"],
    );
    expect_input_error(
        &["run", "--set", "geometry.cell=-1e-3"],
        &["geometry.cell", "> 0"],
    );
    expect_input_error(
        &["run", "--set", "geometry.porosity=0.1"],
        &["geometry.porosity", "overlap", "0.2146"],
    );
    expect_input_error(
        &[
            "run",
            "hexagonal-lattice",
            "--set",
            "geometry.porosity=0.05",
        ],
        &["geometry.porosity", "0.0931"],
    );
    expect_input_error(
        &[
            "run",
            "--set",
            "geometry.porosity=0.3",
            "--set",
            "resolution.length=\"cell\"",
            "--set",
            "resolution.across=40",
        ],
        &["throat", "at least 5"],
    );
    expect_input_error(
        &["run", "--set", "numerics.cfl=0.4"],
        &["numerics.cfl", "0.25", "eq 3.45"],
    );
    expect_input_error(
        &["run", "--set", "numerics.viscous_coeff=0.2"],
        &["numerics.viscous_coeff", "0.125"],
    );
    expect_input_error(
        &["run", "--set", "geometry.colour=1"],
        &["unknown key", "geometry.colour"],
    );
    expect_input_error(&["run", "no-such-scene"], &["unknown scene"]);
    // characterize refuses before any run
    let sample = ["characterize", "media/sphere-sc-48.npy", "--no-record"];
    expect_input_error(
        &[&sample[..], &["--voxel-size", "0"]].concat(),
        &["--voxel-size", "> 0"],
    );
    expect_input_error(
        &[&sample[..], &["--voxel-size", "2.5e-5", "--peclet", "0"]].concat(),
        &["--peclet", "(0, 1e5]"],
    );
    expect_input_error(
        &[
            &sample[..],
            &["--voxel-size", "2.5e-5", "--set", "resolution.across=2"],
        ]
        .concat(),
        &["resolution.across"],
    );
    expect_input_error(
        &["characterize", "no-such-rock.npy", "--voxel-size", "1e-6"],
        &["geometry.image", "no-such-rock.npy"],
    );
    expect_input_error(
        &["run", "--set", "numerics.shifting=200"],
        &["numerics.shifting", "[0, 100]"],
    );
    // eq 3.22 refines a sound speed that is not given; the pre-run must itself be a valid scene
    expect_input_error(
        &["run", "--set", "fluid.prerun_across=30"],
        &["fluid.prerun_across", "fluid.sound_speed"],
    );
    expect_input_error(
        &["run", "poiseuille", "--set", "fluid.prerun_across=4"],
        &["fluid.prerun_across", "[8, 400]"],
    );
    expect_input_error(
        &["run", "convection-square", "--set", "fluid.prerun_across=8"],
        &["fluid.prerun_across", "not a valid scene", "throat"],
    );
}

#[test]
fn malformed_and_incomplete_scene_files_are_rejected() {
    let dir = std::env::temp_dir().join(format!("poresph-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "name = \"x\"\n[geometry\nlattice = 1").unwrap();
    expect_input_error(&["run", bad.to_str().unwrap()], &["malformed"]);
    let missing = dir.join("missing.toml");
    std::fs::write(
        &missing,
        "name = \"x\"\n[geometry]\nlattice = \"square\"\ncell = 1e-3\nporosity = 0.5\n",
    )
    .unwrap();
    expect_input_error(&["run", missing.to_str().unwrap()], &["missing field"]);
}

#[test]
fn a_run_with_too_low_a_sound_speed_stops_and_names_the_cause() {
    let (code, text) = poresph(&[
        "run",
        "--no-record",
        "--set",
        "numerics.flow_solver=explicit",
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=30",
        "--set",
        "fluid.sound_speed=0.004",
    ]);
    assert_eq!(code, 3, "{text}");
    assert!(
        text.contains("sound speed") && text.contains("density"),
        "{text}"
    );
}

#[test]
fn run_json_reports_the_documented_keys() {
    let (code, text) = poresph(&[
        "run",
        "poiseuille",
        "--no-record",
        "--set",
        "resolution.across=20",
        "--set",
        "time.end=0.2",
        "--json",
    ]);
    assert_eq!(code, 0, "{text}");
    let start = text.find('{').unwrap();
    let v: serde_json::Value = serde_json::from_str(&text[start..]).unwrap();
    for key in [
        "scene",
        "particles",
        "steps",
        "time",
        "wall_seconds",
        "darcy_velocity",
        "u_max",
        "permeability",
        "hydraulic_conductivity",
        "drag_dimensionless",
        "reynolds",
        "mach",
        "max_density_deviation",
        "porosity",
        "darcy_check_error",
        "steady",
        "profile_error",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    assert!((v["time"].as_f64().unwrap() - 0.2).abs() < 1e-12);
    assert!(v["profile_error"].as_f64().unwrap() < 0.02);
}

#[test]
fn max_steps_on_the_command_line_is_a_stop_condition() {
    // a scene with no stop condition of its own
    let text: String = include_str!("../../scenes/square-lattice.toml")
        .lines()
        .filter(|l| {
            !(l.starts_with("steady_tol") || l.starts_with("steady_window") || l.starts_with("end"))
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let path = std::env::temp_dir().join(format!("poresph-nostop-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let p = path.to_str().unwrap();
    expect_input_error(
        &[
            "run",
            p,
            "--no-record",
            "--set",
            "numerics.flow_solver=explicit",
            "--set",
            "resolution.length=\"cell\"",
            "--set",
            "resolution.across=30",
        ],
        &["time.end", "time.max_steps", "--max-steps"],
    );
    let (code, text) = poresph(&[
        "run",
        p,
        "--no-record",
        "--set",
        "numerics.flow_solver=explicit",
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=30",
        "--max-steps",
        "7",
        "--json",
    ]);
    assert_eq!(code, 0, "{text}");
    assert!(text.contains("\"steps\": 7"), "{text}");
    std::fs::remove_file(&path).ok();
}

#[test]
fn sources_that_cannot_measure_what_they_report_are_refused() {
    // a slab spans the domain's height normal to x: an angled drive would make v_s the
    // projection of the motion on x and D_T meaningless
    expect_input_error(
        &["run", "dispersion-square", "--set", "drive.angle_deg=30"],
        &["transport.problem", "drive.angle_deg", "30", "disk"],
    );
    // more cells in y put a slab in the outermost cells
    expect_input_error(
        &[
            "run",
            "dispersion-square",
            "--set",
            "transport.cells=[10,6]",
        ],
        &["transport.cells[1]", "must be 1", "disk"],
    );
    // a disk centred on a cylinder holds no fluid
    expect_input_error(
        &[
            "run",
            "dispersion-square",
            "--set",
            "transport.problem=disk",
            "--set",
            "transport.radius=4e-4",
            "--set",
            "transport.cells=[7,5]",
        ],
        &["transport.source_offset", "inside the solid"],
    );
    expect_input_error(
        &[
            "run",
            "dispersion-square",
            "--set",
            "transport.source_offset=[1,0]",
        ],
        &["transport.source_offset[0]", "within the source's cell"],
    );
}

/// The 3D arrays refuse by name what is not written for three dimensions yet, and the sphere
/// sizes that overlap; the plane refuses the 3D drive direction.
#[test]
fn three_d_scenes_refuse_what_they_cannot_run() {
    expect_input_error(
        &["run", "sphere-sc", "--set", "geometry.solid_fraction=0.6"],
        &["geometry.solid_fraction", "overlap", "0.5236"],
    );
    expect_input_error(
        &["run", "sphere-bcc", "--set", "geometry.solid_fraction=0.7"],
        &["geometry.solid_fraction", "0.6802"],
    );
    expect_input_error(
        &["run", "sphere-sc", "--set", "geometry.porosity=0.5"],
        &["solid_fraction", "porosity", "not both"],
    );
    // a 3D dispersion scene solves the cell problem in an array or a volume: no plume, no channel
    expect_input_error(
        &[
            "run",
            "sphere-sc-dispersion",
            "--set",
            "transport.problem=\"slab\"",
        ],
        &["transport.problem", "three dimensions", "cell"],
    );
    expect_input_error(
        &[
            "run",
            "poiseuille-3d",
            "--set",
            "physics=\"dispersion\"",
            "--set",
            "transport.problem=\"cell\"",
            "--set",
            "transport.d0=1e-8",
        ],
        &["physics", "3D channel", "arrays and volumes"],
    );
    expect_input_error(
        &[
            "run",
            "sphere-sc-diffusivity",
            "--set",
            "transport.problem=\"slab\"",
        ],
        &["transport.problem", "three dimensions", "diffusivity"],
    );
    expect_input_error(
        &[
            "run",
            "sphere-sc-diffusivity",
            "--set",
            "transport.wall=\"report\"",
        ],
        &["transport.wall", "three dimensions", "renormalised"],
    );
    // tracers in 3D are tagged all or by count: the region is the plane's rectangle
    expect_input_error(
        &[
            "run",
            "sphere-sc-tracers",
            "--set",
            "tracers.select=\"region\"",
        ],
        &["tracers.select", "region", "3D cell", "count"],
    );
    expect_input_error(
        &["run", "sphere-sc", "--set", "drive.direction=[0, 0, 0]"],
        &["drive.direction", "length > 0"],
    );
    expect_input_error(
        &["run", "--set", "drive.direction=[1, 0, 0]"],
        &["drive.direction", "3D arrays"],
    );
    // the 3D channels: a duct's walls do not move, and neither carries a tensor or diffusion
    expect_input_error(
        &["run", "duct", "--set", "drive.wall_velocity=1e-5"],
        &["drive.wall_velocity", "plates"],
    );
    expect_input_error(
        &["run", "poiseuille-3d", "--set", "drive.tensor=true"],
        &["drive.tensor", "arrays and pictures"],
    );
    expect_input_error(
        &["run", "duct", "--set", "geometry.radius=1e-4"],
        &["geometry.radius", "channel"],
    );
}
