//! Pixel media (issue 15): a picture of one periodic cell through the whole pipeline. The
//! report's arrays rasterised give the exact arrays' permeability and diffusivity; a cut sample
//! mirrored is the periodic cell; pictures that cannot make a medium are refused with a named
//! reason; a recording carries its picture.

use crate::common;
use common::*;
use poresph::geometry::raster::{circle_array, Raster};
use poresph::scene::media::encode_png;
use std::path::PathBuf;
use std::process::Command;

/// A scratch directory of this test binary's own.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("poresph-image-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_png(dir: &std::path::Path, name: &str, r: &Raster) -> String {
    let p = dir.join(name);
    std::fs::write(&p, encode_png(r)).unwrap();
    p.display().to_string()
}

fn poresph(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// The square-lattice scene's cell (L = 1.2 mm, F, c) on a picture of `px` pixels across.
fn square_picture_sets(path: &str, px: usize, across: u32) -> Vec<String> {
    vec![
        format!("geometry.image=\"{path}\""),
        format!("geometry.pixel_size={}", 1.2e-3 / px as f64),
        "resolution.length=\"cell\"".into(),
        format!("resolution.across={across}"),
        "fluid.sound_speed=0.045".into(),
        "drive.force=0.049".into(),
        "drive.tensor=false".into(),
        "time.end=2.0".into(),
    ]
}

/// The square array (n = 0.5) rasterised at 256 and 1024 pixels, run at the square-lattice
/// scene's 84 particles across: k within 1.5% and 1% of the converged finite-element value
/// (measured -0.60% and -0.16%; the exact-geometry run at this spacing is +1.08%).
#[test]
fn rasterised_square_array_has_the_exact_permeability() {
    let dir = scratch("square");
    let exact =
        poresph::exact::fem_cylinder_array_permeability("square", 0.5).unwrap() * 1.2e-3 * 1.2e-3;
    for (px, tol) in [(256, 0.015), (1024, 0.01)] {
        let path = write_png(&dir, &format!("sq-{px}.png"), &circle_array(px, 0.5, false));
        let sets = square_picture_sets(&path, px, 84);
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let s = run_scene("image", &sets);
        assert!(s.steady, "{px}: not steady");
        let k = s.permeability.unwrap();
        let err = k / exact - 1.0;
        eprintln!(
            "square n = 0.5 as {px} x {px} pixels, 84 across: k = {k:.5e}, {:+.3}% vs FEM",
            100.0 * err
        );
        assert!(err.abs() < tol, "{px}: {err}");
    }
}

/// d* of the square array (n = 0.6) as a 512-pixel picture against the exact-geometry run at
/// the same spacing and against Rayleigh's formula: within 1.5% of both.
#[test]
fn rasterised_square_array_has_the_exact_diffusivity() {
    let dir = scratch("dstar");
    let exact_run = run_diffusion(
        "diffusivity-square",
        &[
            "geometry.porosity=0.6",
            "resolution.length=\"cell\"",
            "resolution.across=70",
        ],
    );
    // the built-in scene's cell: R = 2 / S0 = 0.5 mm, L = R sqrt(pi / (1 - n))
    let l = 0.5e-3 * (std::f64::consts::PI / 0.4f64).sqrt();
    let px = 512;
    let path = write_png(&dir, "sq-06.png", &circle_array(px, 0.6, false));
    let (image_set, pixel_set) = (
        format!("geometry.image=\"{path}\""),
        format!("geometry.pixel_size={}", l / px as f64),
    );
    let img = run_diffusion(
        "image-diffusivity",
        &[
            &image_set,
            &pixel_set,
            "resolution.length=\"cell\"",
            "resolution.across=70",
        ],
    );
    assert!((img.dx / exact_run.dx - 1.0).abs() < 1e-12);
    let (a, b) = (exact_run.d_star.unwrap(), img.d_star.unwrap());
    let rayleigh = rayleigh_square_d_star(0.6);
    eprintln!("d* square n = 0.6: exact geometry {:.5} / {:.5}, picture {:.5} / {:.5}, Rayleigh {rayleigh:.5}", a.xx, a.yy, b.xx, b.yy);
    for (v, w) in [(b.xx, a.xx), (b.yy, a.yy)] {
        assert!((v / w - 1.0).abs() < 0.015, "{v} vs {w}");
        assert!(
            (v / rayleigh - 1.0).abs() < 0.015,
            "{v} vs Rayleigh {rayleigh}"
        );
    }
    // the formation factor is 1 / (n d*) along each principal direction
    let f = img.formation_factor.unwrap();
    let n = img.porosity.nominal;
    let d = img.principal.unwrap();
    assert!((f[0] * n * d[0] - 1.0).abs() < 1e-12);
    assert!((f[1] * n * d[1] - 1.0).abs() < 1e-12);
}

/// A cut sample mirrored in x and y is the periodic cell: the quadrant of the square array's
/// picture mirrored gives the full picture pixel for pixel.
#[test]
fn mirrored_quadrant_is_the_square_array() {
    let full = circle_array(256, 0.5, false);
    let quadrant = Raster::from_top_rows(128, 128, 1.0, |i, j| full.top_row(j)[i]);
    // the mirrored picture starts (y = 0) at the quadrant's bottom edge, the circle's middle: it
    // is the full picture moved by half a cell in y, the same periodic medium
    let rolled = Raster::from_top_rows(256, 256, 1.0, |i, j| full.top_row((j + 128) % 256)[i]);
    assert!(
        quadrant.mirrored() == rolled,
        "the mirrored quadrant differs from the array's picture"
    );
    // and through a scene: the same cell, porosity and throat as the full picture
    let dir = scratch("mirror");
    let q = write_png(&dir, "quadrant.png", &quadrant);
    let f = write_png(&dir, "full.png", &full);
    let a = poresph::load_scene(
        "image",
        &[
            format!("geometry.image=\"{q}\""),
            "geometry.periodic=\"mirror\"".into(),
        ],
    )
    .unwrap();
    let b = poresph::load_scene("image", &[format!("geometry.image=\"{f}\"")]).unwrap();
    assert_eq!(
        (a.lx, a.ly, a.nominal_porosity, a.throat),
        (b.lx, b.ly, b.nominal_porosity, b.throat)
    );
    assert!(a.medium.as_ref().unwrap().report.mirrored);
}

/// Pictures that make no medium are refused before any step, exit 2, naming the reason.
#[test]
fn pictures_that_make_no_medium_are_refused_with_a_reason() {
    let dir = scratch("bad");
    let run = |path: &str, extra: &[&str]| {
        let mut args = vec![
            "run".to_string(),
            "image".into(),
            "--no-record".into(),
            "--max-steps".into(),
            "2".into(),
            "--set".into(),
            format!("geometry.image=\"{path}\""),
        ];
        for e in extra {
            args.push("--set".into());
            args.push(e.to_string());
        }
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        poresph(&a)
    };
    // a closed box of pore inside solid: nothing spans the cell
    let boxed = write_png(
        &dir,
        "box.png",
        &Raster::from_top_rows(64, 64, 1.0, |i, j| {
            !((20..44).contains(&i) && (20..44).contains(&j))
        }),
    );
    let (code, _, err) = run(&boxed, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("geometry.image") && err.contains("no pore space connects"),
        "{err}"
    );
    // a solid wall across y: flow along x passes, along y it does not, and the error says so
    let wall = write_png(
        &dir,
        "wall.png",
        &Raster::from_top_rows(64, 64, 1.0, |_, j| (28..36).contains(&j)),
    );
    let (code, _, err) = run(&wall, &["drive.angle_deg=90", "drive.tensor=false"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("does not percolate along y") && err.contains("it does along x"),
        "{err}"
    );
    // one-pixel solid islands are dropped with a warning naming their area
    let islands = write_png(
        &dir,
        "islands.png",
        &Raster::from_top_rows(128, 128, 1.0, |i, j| {
            let (x, y) = (i as f64 - 64.0, j as f64 - 64.0);
            x * x + y * y < 900.0 || (i % 32 == 5 && j % 32 == 5)
        }),
    );
    let s = poresph::load_scene(
        "image",
        &[
            format!("geometry.image=\"{islands}\""),
            "geometry.pixel_size=1e-5".into(),
        ],
    )
    .unwrap();
    let r = &s.medium.as_ref().unwrap().report;
    // 16 one-pixel islands on a 32-pixel grid, 3 of them inside the disk of radius 30
    assert_eq!(r.islands_dropped, 13, "{r:?}");
    assert!((r.islands_area - 13.0 * 1e-10).abs() < 1e-15);
    assert!(poresph::run::medium_notes(&s)
        .iter()
        .any(|n| n.contains("13 solid islands")));
    // a text file named .png, a colour picture, an all-solid and an all-pore picture
    let text = dir.join("text.png");
    std::fs::write(&text, "not a picture\n").unwrap();
    let (code, _, err) = run(&text.display().to_string(), &[]);
    assert!(
        code == 2 && err.contains("geometry.image") && err.contains("not a PNG or TIFF"),
        "{code} {err}"
    );
    let colour = dir.join("colour.png");
    let mut rgb = image::RgbImage::new(8, 8);
    rgb.put_pixel(3, 2, image::Rgb([200, 10, 10]));
    rgb.save(&colour).unwrap();
    let (code, _, err) = run(&colour.display().to_string(), &[]);
    assert!(
        code == 2 && err.contains("a colour picture"),
        "{code} {err}"
    );
    let solid = write_png(
        &dir,
        "solid.png",
        &Raster::from_top_rows(16, 16, 1.0, |_, _| true),
    );
    let (code, _, err) = run(&solid, &[]);
    assert!(
        code == 2 && err.contains("every pixel is solid"),
        "{code} {err}"
    );
    let empty = write_png(
        &dir,
        "empty.png",
        &Raster::from_top_rows(16, 16, 1.0, |_, _| false),
    );
    let (code, _, err) = run(&empty, &[]);
    assert!(
        code == 2 && err.contains("no pixel is solid"),
        "{code} {err}"
    );
    // a picture whose header says 0 x 0 pixels
    let zero = dir.join("zero.png");
    std::fs::write(&zero, zero_size_png()).unwrap();
    let (code, _, err) = run(&zero.display().to_string(), &[]);
    assert!(code == 2 && err.contains("geometry.image"), "{code} {err}");
    // a missing or non-finite pixel size
    let (code, _, err) = run(&wall, &["geometry.pixel_size=nan"]);
    assert!(
        code == 2 && err.contains("geometry.pixel_size"),
        "{code} {err}"
    );
    let (code, _, err) = run("/nonexistent/medium.png", &[]);
    assert!(
        code == 2 && err.contains("/nonexistent/medium.png"),
        "{code} {err}"
    );
}

/// A PNG signature and an IHDR chunk that declares 0 x 0 pixels.
fn zero_size_png() -> Vec<u8> {
    let mut v = b"\x89PNG\r\n\x1a\n".to_vec();
    let ihdr = [0u8, 0, 0, 0, 0, 0, 0, 0, 8, 0, 0, 0, 0];
    v.extend_from_slice(&(ihdr.len() as u32).to_be_bytes());
    v.extend_from_slice(b"IHDR");
    v.extend_from_slice(&ihdr);
    v.extend_from_slice(&[0, 0, 0, 0]);
    v
}

/// `image check` on the square array's picture: the throat is the gap between the circles,
/// 256 px (1 - 2 R/L) within a pixel, the porosity the picture's, percolating both ways.
#[test]
fn image_check_reports_the_throat_and_the_porosity() {
    let dir = scratch("check");
    let r = circle_array(256, 0.5, false);
    let path = write_png(&dir, "sq.png", &r);
    let (code, out, err) = poresph(&["image", "check", &path, "--pixel-size", "1e-6", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let gap = 256.0 * (1.0 - 2.0 * (0.5f64 / std::f64::consts::PI).sqrt());
    let t = v["throat_px"][0].as_f64().unwrap();
    assert!((t - gap).abs() <= 1.0, "throat {t} px vs gap {gap}");
    assert_eq!(v["medium"]["spans"], serde_json::json!([true, true]));
    assert!((v["medium"]["nominal_porosity"].as_f64().unwrap() - r.porosity()).abs() < 1e-12);
    assert!((v["resolution"]["dx"].as_f64().unwrap() - t * 1e-6 / 15.0).abs() < 1e-12);
}

/// A recording carries its picture: with the file gone, the recording still reads and its
/// flow analysis equals the run's own summary.
#[test]
fn a_recording_carries_its_picture() {
    let dir = scratch("rec");
    let path = write_png(&dir, "medium.png", &circle_array(128, 0.6, false));
    let rec = dir.join("run.mcap").display().to_string();
    let run = json(&[
        "run",
        "image",
        "--set",
        &format!("geometry.image=\"{path}\""),
        "--set",
        "drive.tensor=false",
        "--max-steps",
        "40",
        "--json",
        "--out",
        &rec,
    ]);
    std::fs::remove_file(&path).unwrap();
    let replay = json(&["analyze", "flow", &rec, "--json"]);
    assert_eq!(run["darcy_velocity"], replay["darcy_velocity"]);
    assert_eq!(replay["medium"]["width_px"], 128);
}

/// The permeability tensor of the ellipse lattice of section 3.4.2.3 (aspect 2, major axis at
/// 45 deg, n = 0.6) as a 256-pixel picture from two loads: symmetric within 1% (reciprocity),
/// positive definite, the larger principal permeability along the major axis within 1 deg, and
/// its xx entry the first load's permeability along x.
#[test]
fn ellipse_picture_has_a_symmetric_tensor_along_its_axes() {
    let dir = scratch("tensor");
    let png = dir.join("ellipse.png").display().to_string();
    let (code, _, err) = poresph(&[
        "image",
        "make",
        "ellipse-array",
        "--porosity",
        "0.6",
        "--aspect",
        "2",
        "--angle-deg",
        "45",
        "--size",
        "256",
        "--out",
        &png,
    ]);
    assert_eq!(code, 0, "{err}");
    let v = json(&[
        "run",
        "image",
        "--set",
        &format!("geometry.image=\"{png}\""),
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=50",
        "--no-record",
        "--json",
    ]);
    let k = &v["permeability_tensor"];
    let (xx, xy, yx, yy) = (
        k["xx"].as_f64().unwrap(),
        k["xy"].as_f64().unwrap(),
        k["yx"].as_f64().unwrap(),
        k["yy"].as_f64().unwrap(),
    );
    let theta = k["theta_deg"].as_f64().unwrap();
    eprintln!(
        "k = [[{xx:.5e}, {xy:.5e}], [{yx:.5e}, {yy:.5e}]], asymmetry {}, k1 at {theta:.3} deg",
        k["asymmetry"]
    );
    assert!(k["asymmetry"].as_f64().unwrap() < 0.01);
    assert!(xx > 0.0 && yy > 0.0 && xx * yy > xy * yx);
    assert!((theta - 45.0).abs() < 1.0, "principal axis at {theta} deg");
    assert!((v["permeability"].as_f64().unwrap() / xx - 1.0).abs() < 1e-12);
}

/// `converge` on the sample picture's diffusivity (three rungs, 8 to 16 across the critical
/// throat): a run at twice the finest rung's resolution lies within the ladder's error estimate
/// of its extrapolated d*, whether or not the ladder met its 1% target.
#[test]
#[ignore = "slow (about 4-7 min): cargo test --release --test suite -- --ignored image_media::"]
fn converge_meets_its_own_error_estimate() {
    let dir = scratch("ladder");
    let out = dir.join("rungs").display().to_string();
    let v = json(&[
        "converge",
        "image-diffusivity",
        "--target-error",
        "1%",
        "--max-rungs",
        "3",
        "--out-dir",
        &out,
        "--json",
    ]);
    let rungs = v["rungs"].as_array().unwrap();
    assert_eq!(rungs.len(), 3);
    // the replay redoes the extrapolation from the recordings alone, to the same numbers
    let recs: Vec<String> = rungs
        .iter()
        .map(|r| r["recording"].as_str().unwrap().to_string())
        .collect();
    let mut args = vec!["analyze", "ladder", "--json", "--target-error", "1%"];
    args.extend(recs.iter().rev().map(String::as_str));
    let replay = json(&args);
    assert_eq!(replay["estimates"], v["estimates"]);
    let finest = rungs.last().unwrap()["across"].as_f64().unwrap();
    let check = run_diffusion(
        "image-diffusivity",
        &[&format!("resolution.across={}", 2.0 * finest)],
    );
    let d = check.d_star.unwrap();
    for (name, fine) in [("d_star.xx", d.xx), ("d_star.yy", d.yy)] {
        let e = &v["estimates"][name];
        let (limit, err) = (e["limit"].as_f64().unwrap(), e["error"].as_f64().unwrap());
        eprintln!(
            "{name}: ladder {limit:.5} +- {err:.2e} (met: {}), run at {} across {fine:.5}",
            v["met"],
            2.0 * finest
        );
        assert!(
            (fine - limit).abs() <= err,
            "{name}: {fine} outside {limit} +- {err}"
        );
    }
}

/// d* of Table 4.3's sq8 ellipse (n = 0.8, a/b = 2, 45 deg) and of the staggered array
/// (n = 0.6) as 512-pixel pictures against the exact-geometry runs at the same spacing:
/// principal values within 1.5%, the ellipse's principal angle within 1 deg; and against the
/// independent values (FEM, Rayleigh) within 1.5% at this coarse 60-70 across the cell
/// (measured -0.26 / -1.23% and -0.28 / -1.36%).
#[test]
fn rasterised_ellipse_and_staggered_arrays_have_the_exact_diffusivity() {
    use poresph::geometry::raster::ellipse_array;
    let dir = scratch("dstar-ellipse");
    let px = 512;
    for (scene, raster, across) in [
        (
            "diffusivity-ellipse",
            ellipse_array(px, 0.8, 2.0, 45f64.to_radians()),
            60,
        ),
        ("diffusivity-staggered", circle_array(px, 0.6, true), 70),
    ] {
        let extra: &[&str] = if scene == "diffusivity-staggered" {
            &["geometry.porosity=0.6"]
        } else {
            &[]
        };
        let across_set = format!("resolution.across={across}");
        let mut sets = vec!["resolution.length=\"cell\"", across_set.as_str()];
        sets.extend_from_slice(extra);
        let exact_run = run_diffusion(scene, &sets);
        let l = poresph::load_scene(
            scene,
            &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
        .unwrap()
        .lx;
        let path = write_png(&dir, &format!("{scene}.png"), &raster);
        let (image_set, pixel_set) = (
            format!("geometry.image=\"{path}\""),
            format!("geometry.pixel_size={}", l / px as f64),
        );
        let img = run_diffusion(
            "image-diffusivity",
            &[
                &image_set,
                &pixel_set,
                "resolution.length=\"cell\"",
                &across_set,
            ],
        );
        let (a, b) = (exact_run.principal.unwrap(), img.principal.unwrap());
        let (ta, tb) = (exact_run.theta_deg.unwrap(), img.theta_deg.unwrap());
        eprintln!("{scene}: exact geometry d1, d2 = {:.5}, {:.5} at {ta:.2} deg; picture {:.5}, {:.5} at {tb:.2} deg", a[0], a[1], b[0], b[1]);
        assert!(
            (b[0] / a[0] - 1.0).abs() < 0.015 && (b[1] / a[1] - 1.0).abs() < 0.015,
            "{scene}: {b:?} vs {a:?}"
        );
        if scene == "diffusivity-ellipse" {
            assert!((tb - ta).abs() < 1.0, "angle {tb} vs {ta}");
        }
        // and against the independent values: converged FEM for the ellipse
        // (tools/fem/diffusion_cells.py), Rayleigh for the staggered (isotropic) array
        let exact = if scene == "diffusivity-ellipse" {
            poresph::exact::fem_ellipse_d_star(0.8, 2.0, 45.0).unwrap()
        } else {
            let r = rayleigh_square_d_star(0.6);
            (r, r)
        };
        for (v, e) in [(b[0], exact.0), (b[1], exact.1)] {
            assert!((v / e - 1.0).abs() < 0.015, "{scene}: picture {v} vs {e}");
        }
    }
}

/// Stripes of pore along x, 30 particles across (issue 26): the gradient along y drives nothing,
/// the one along x drives the stripes' whole width. d*_xx is the share of the pore the
/// particles fill over the picture's porosity (a straight channel's flux is exact), and the
/// other three components vanish to rounding. Each stripe is a piece of the pore of its own
/// whose constant the steady solve must leave alone: before, rounding made the x-field's
/// system inconsistent, the solve ran 169,000 iterations and gave d*_yx = 1.74.
#[test]
fn stripes_conduct_along_themselves_only() {
    let dir = scratch("stripes");
    let r = Raster::from_top_rows(1024, 1024, 1.0, |_, j| (j % 512) >= 256);
    let path = write_png(&dir, "stripes.png", &r);
    let image = format!("geometry.image=\"{path}\"");
    let s = run_diffusion(
        "image-diffusivity",
        &[&image, "geometry.pixel_size=1e-6", "resolution.across=30"],
    );
    let d = s.d_star.unwrap();
    let share = s.porosity.represented / s.porosity.nominal;
    eprintln!(
        "stripes: d* = {d:?}, share {share}, iterations {:?}",
        s.iterations
    );
    assert!((d.xx / share - 1.0).abs() < 1e-9, "{} vs {share}", d.xx);
    for v in [d.yy, d.xy, d.yx] {
        assert!(v.abs() < 1e-9, "{d:?}");
    }
    let iterations = s.iterations.clone().unwrap();
    assert!(iterations.iter().all(|&i| i < 1000), "{iterations:?}");
}

/// `image make sphere-array` writes a volume `image check` reads back: as .npy, as .raw (with
/// --dims) and as a TIFF stack, the same porosity (within a voxel's share of the continuous
/// array's), every axis open, the throat the window between four spheres (read on voxel
/// centres, up to two voxels narrower), and the refusals of a raw file without or with wrong
/// dimensions; a scene reads the stack as the .npy's volume, and a picture scene refuses it.
#[test]
fn a_made_sphere_array_volume_checks_back_in_every_format() {
    let dir = std::env::temp_dir().join(format!("poresph-volume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (c, n, voxel) = (0.216, 40usize, 3e-5);
    let window = (2f64.sqrt() * n as f64
        - 2.0 * (3.0 * c / (4.0 * std::f64::consts::PI)).cbrt() * n as f64)
        * voxel;
    let dims = format!("{n},{n},{n}");
    for f in ["s.npy", "s.raw", "s.tif"] {
        let path = dir.join(f);
        let p = path.to_str().unwrap();
        let size = n.to_string();
        let made = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
            .args(["image", "make", "sphere-array", "--solid-fraction", "0.216"])
            .args(["--size", &size, "--out", p])
            .output()
            .unwrap();
        assert!(
            made.status.success(),
            "{}",
            String::from_utf8_lossy(&made.stderr)
        );
        let mut args = vec!["image", "check", p, "--voxel-size", "3e-5", "--json"];
        if f.ends_with(".raw") {
            args.extend(["--dims", &dims]);
        }
        let v = json(&args);
        // the finest resolution that fits here: the default's when its estimate fits (a 40^3
        // array's steady solve at 15 across is a few hundred MB), and never past the memory
        let r = &v["resolution"];
        let fits = &r["fits_here"];
        let at = fits["at"]["memory_gib"].as_f64().unwrap();
        assert!(at <= fits["available_gib"].as_f64().unwrap(), "{r}");
        if r["at_throat"]["memory_gib"].as_f64().unwrap() <= fits["available_gib"].as_f64().unwrap()
        {
            assert_eq!(fits["across_throat"], 15, "{r}");
            assert_eq!(fits["at"], r["at_throat"], "{r}");
        }
        let m = &v["medium"];
        assert_eq!(m["spans"], serde_json::json!([true, true, true]), "{f}");
        let porosity = m["nominal_porosity"].as_f64().unwrap();
        assert!((porosity - (1.0 - c)).abs() < 0.003, "{f}: {porosity}");
        for t in m["throat"].as_array().unwrap() {
            let t = t.as_f64().unwrap();
            assert!(
                t < window && t > window - 2.5 * voxel,
                "{f}: {t} against {window}"
            );
        }
    }
    let raw = dir.join("s.raw");
    for (extra, needle) in [
        (vec![], "geometry.dims"),
        (vec!["--dims", "40,40,39"], "64000 bytes"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
            .args([
                "image",
                "check",
                raw.to_str().unwrap(),
                "--voxel-size",
                "3e-5",
            ])
            .args(extra)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}");
        assert!(text.contains(needle), "{text}");
    }
    // the TIFF stack is the same volume as the .npy to a scene (lattice = "volume"), and a
    // picture scene refuses it, saying it is a volume
    let d_star = |f: &str| {
        let image = format!("geometry.image=\"{}\"", dir.join(f).display());
        json(&[
            "run",
            "volume-diffusivity",
            "--set",
            &image,
            "--set",
            "geometry.voxel_size=3e-5",
            "--set",
            "resolution.across=8",
            "--no-record",
            "--json",
        ])["d_star"]
            .clone()
    };
    assert_eq!(d_star("s.tif"), d_star("s.npy"));
    let image = format!("geometry.image=\"{}\"", dir.join("s.tif").display());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(["run", "image", "--set", &image, "--no-record"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{text}");
    assert!(
        text.contains("TIFF stack of 40 pages is a volume"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A voxelised simple cubic array (the built-in `volume` scene's sample, c = 0.216 at 48 voxels
/// a side) through the steady solve at 14 particles across the cell: the 3x3 tensor is
/// isotropic as the voxels' cubic symmetry makes it (the diagonals equal within 1e-5 and the
/// off-diagonals below 1e-6 of them; the sub-voxel contour's ties break the symmetry at 5e-7),
/// and k_xx within 3% of the analytic array's at the same spacing (sphere-sc; +2.3% measured,
/// with the walls on the distance to the sub-voxel contour: docs/media.md, "Volumes"). The
/// recording carries the volume: its replay needs no file.
#[test]
fn a_voxelised_sphere_array_has_an_isotropic_tensor_near_the_analytic_array() {
    let dir = scratch("volume-run");
    let npy = dir.join("sc.npy").display().to_string();
    let (code, _, err) = poresph(&[
        "image",
        "make",
        "sphere-array",
        "--solid-fraction",
        "0.216",
        "--size",
        "48",
        "--out",
        &npy,
    ]);
    assert_eq!(code, 0, "{err}");
    let rec = dir.join("run.mcap").display().to_string();
    let coarse = [
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=14",
    ];
    let mut args = vec!["run", "volume", "--set"];
    let image = format!("geometry.image=\"{npy}\"");
    args.push(&image);
    args.extend(coarse);
    args.extend(["--json", "--out", &rec]);
    let v = json(&args);
    let t = &v["permeability_tensor"];
    let k = |c: &str| t[c].as_f64().unwrap();
    let kxx = k("xx");
    for d in ["yy", "zz"] {
        assert!((k(d) / kxx - 1.0).abs() < 1e-5, "{d}: {t}");
    }
    for o in ["xy", "yx", "xz", "zx", "yz", "zy"] {
        assert!(k(o).abs() < 1e-6 * kxx, "{o}: {t}");
    }
    let mut sphere = vec![
        "run",
        "sphere-sc",
        "--set",
        "drive.tensor=false",
        "--no-record",
        "--json",
    ];
    sphere.extend(coarse);
    let analytic = json(&sphere)["permeability"].as_f64().unwrap();
    let gap = kxx / analytic - 1.0;
    assert!(
        gap.abs() < 0.03,
        "k_xx {kxx:e} against the analytic array's {analytic:e}: {gap:+.4}"
    );
    std::fs::remove_file(&npy).unwrap();
    let replay = json(&["analyze", "flow", &rec, "--json"]);
    assert_eq!(v["darcy_velocity"], replay["darcy_velocity"]);
}

/// A raw volume whose pore a solid plane at x = 4 cuts along x: driven along x it is refused
/// naming the axes it does span; driven along z (drive.direction) it runs.
#[test]
fn a_volume_that_does_not_percolate_along_the_drive_is_refused() {
    let dir = scratch("volume-slab");
    let raw = dir.join("slab.raw");
    let n = 16;
    let bytes: Vec<u8> = (0..n * n * n)
        .map(|k| if k % n == 4 || k % n == 5 { 0 } else { 255 })
        .collect();
    std::fs::write(&raw, bytes).unwrap();
    let image = format!("geometry.image=\"{}\"", raw.display());
    let base = [
        "run",
        "volume",
        "--set",
        &image,
        "--set",
        "geometry.dims=[16, 16, 16]",
        "--set",
        "drive.tensor=false",
        "--no-record",
    ];
    let (code, _, err) = poresph(&base);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("does not percolate along x") && err.contains("it does along y, z"),
        "{err}"
    );
    let mut along_z = base.to_vec();
    along_z.extend(["--set", "drive.direction=[0, 0, 1]", "--json"]);
    let v = json(&along_z);
    // flow between two solid planes 14 voxels apart (in a 16-voxel period): the plane
    // Poiseuille permeability (w / L) w^2 / 12, the walls along the voxels' faces
    let w = 14.0 * 2.5e-5;
    let exact = 14.0 / 16.0 * w * w / 12.0;
    let k = v["permeability"].as_f64().unwrap();
    assert!(
        (k / exact - 1.0).abs() < 0.03,
        "k = {k:e} against {exact:e}"
    );
}

/// Diffusion through a voxel volume: the volume-diffusivity scene's sample (a simple cubic
/// array at c = 0.216, 48 voxels a side) at 12 across its critical throat gives an isotropic d*
/// (the diagonals equal within 1e-9, the off-diagonals below 1e-9 of them), the formation
/// factor 1 / (n d*) with n the voxels' porosity, d* within 1.5% of the analytic array's at
/// the same spacing (the lattice tiles the pore by the pore's share of each node's cube, as
/// for the analytic spheres; the walls differ by the voxels), and the recording replays to the
/// same d*. The quick verify case checks d* against Rayleigh at the scene's defaults.
#[test]
fn a_voxelised_sphere_array_diffuses_isotropically_near_the_analytic_array() {
    let dir = scratch("volume-diffusion");
    let rec = dir.join("run.mcap").display().to_string();
    let v = json(&[
        "run",
        "volume-diffusivity",
        "--set",
        "resolution.across=12",
        "--json",
        "--out",
        &rec,
    ]);
    let d = &v["d_star"];
    let at = |c: &str| d[c].as_f64().unwrap();
    let dxx = at("xx");
    for c in ["yy", "zz"] {
        assert!((at(c) / dxx - 1.0).abs() < 1e-9, "{c}: {d}");
    }
    for c in ["xy", "yx", "xz", "zx", "yz", "zy"] {
        assert!(at(c).abs() < 1e-9 * dxx, "{c}: {d}");
    }
    let n = v["porosity"]["nominal"].as_f64().unwrap();
    for f in v["formation_factor"].as_array().unwrap() {
        let f = f.as_f64().unwrap();
        assert!((f * n * dxx - 1.0).abs() < 1e-9, "F {f} against 1 / (n d*)");
    }
    // the analytic array at the same spacing: 12 across the throat are 12 / 0.670 across the cell
    let spacing = v["dx"].as_f64().unwrap();
    let across = format!("resolution.across={}", (1.2e-3 / spacing).round());
    let analytic = json(&[
        "run",
        "sphere-sc-diffusivity",
        "--set",
        &across,
        "--no-record",
        "--json",
    ])["d_star"]["xx"]
        .as_f64()
        .unwrap();
    let gap = dxx / analytic - 1.0;
    assert!(
        gap.abs() < 0.015,
        "d* {dxx} against the analytic array's {analytic}: {gap:+.4}"
    );
    let replay = json(&["analyze", "diffusivity", &rec, "--json"]);
    assert_eq!(v["d_star"], replay["d_star"]);
}

/// A cut sample made periodic: the eighth of the sample volume with the sphere's centre at its
/// corner (voxels 24..48 along each axis), mirrored in x, y and z, is the same simple cubic
/// array shifted by half a cell; on a lattice of an even number of particles per cell the
/// particles sit where they sat about the sphere, so d* is the uncut volume's, along every
/// axis, to rounding (within 1e-10; 9e-15 measured). The run
/// says the cell was mirrored. A crop outside the volume is refused naming geometry.crop and
/// the volume's dimensions; a crop of a picture is refused by name.
#[test]
fn a_cut_volume_mirrored_is_the_periodic_medium_it_was_cut_from() {
    let base = [
        "run",
        "volume-diffusivity",
        "--set",
        "resolution.length=\"cell\"",
        "--set",
        "resolution.across=16",
        "--no-record",
        "--json",
    ];
    let whole = json(&base)["d_star"]["xx"].as_f64().unwrap();
    let mut cut = base.to_vec();
    cut.extend([
        "--set",
        "geometry.crop=[[24, 48], [24, 48], [24, 48]]",
        "--set",
        "geometry.periodic=\"mirror\"",
    ]);
    let v = json(&cut);
    let d = &v["d_star"];
    for c in ["xx", "yy", "zz"] {
        let dc = d[c].as_f64().unwrap();
        assert!(
            (dc / whole - 1.0).abs() < 1e-10,
            "{c}: {dc} against {whole}"
        );
    }
    // the run says so (on its progress lines; --json keeps them quiet)
    cut.retain(|a| *a != "--json");
    let (code, _, err) = poresph(&cut);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: the cell is the volume mirrored in x, y and z"),
        "{err}"
    );
    let out = poresph(&[
        "run",
        "volume",
        "--set",
        "geometry.crop=[[0, 48], [0, 60], [0, 48]]",
        "--no-record",
    ]);
    assert_ne!(out.0, 0);
    assert!(
        out.2.contains("geometry.crop") && out.2.contains("60") && out.2.contains("48 along y"),
        "{}",
        out.2
    );
    let out = poresph(&[
        "run",
        "image",
        "--set",
        "geometry.crop=[[0, 8], [0, 8], [0, 1]]",
        "--no-record",
    ]);
    assert_ne!(out.0, 0);
    assert!(
        out.2.contains("geometry.crop") && out.2.contains("only for a volume"),
        "{}",
        out.2
    );
}

/// `image make random-spheres` writes a periodic packing `image check` reads back at the porosity
/// asked (the last sphere takes it below by at most its own share), open along every axis; the
/// same seed writes the same bytes; non-overlapping spheres asked for more than random
/// sequential addition can pack are refused saying why, and overlapping ones reach it.
#[test]
fn random_sphere_packings_are_made_at_their_porosity() {
    let dir = scratch("random-spheres");
    let path = |f: &str| dir.join(f).display().to_string();
    let make = |out: &str, porosity: &str, extra: &[&str]| {
        let mut args = vec![
            "image",
            "make",
            "random-spheres",
            "--porosity",
            porosity,
            "--radius",
            "4",
            "--radius-max",
            "6",
            "--size",
            "48",
            "--seed",
            "5",
            "--out",
            out,
        ];
        args.extend(extra);
        poresph(&args)
    };
    let (a, b) = (path("a.npy"), path("b.npy"));
    for p in [&a, &b] {
        let (code, _, err) = make(p, "0.7", &[]);
        assert_eq!(code, 0, "{err}");
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let v = json(&["image", "check", &a, "--voxel-size", "1e-5", "--json"]);
    let m = &v["medium"];
    let n = m["nominal_porosity"].as_f64().unwrap();
    let share = 4.0 / 3.0 * std::f64::consts::PI * 216.0 / 48f64.powi(3);
    assert!(n <= 0.7 && n > 0.7 - share, "{n}");
    assert_eq!(m["spans"], serde_json::json!([true, true, true]));
    let (code, _, err) = make(&path("c.npy"), "0.4", &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("jammed") && err.contains("overlap"), "{err}");
    let (code, _, err) = make(&path("c.npy"), "0.4", &["--overlap"]);
    assert_eq!(code, 0, "{err}");
}

/// `characterize` on the volume sample: one command, three recorded runs, each result the
/// run's own (d* bit for bit that of `run volume-diffusivity`, the dispersion tensor that of
/// `analyze cell` on its recording), k and F near the analytic array's, the Peclet number the
/// one asked for.
#[test]
fn characterize_gives_a_volume_s_tensors_from_one_command() {
    let dir = scratch("characterize");
    let out = dir.display().to_string();
    let c = json(&[
        "characterize",
        "media/sphere-sc-48.npy",
        "--voxel-size",
        "2.5e-5",
        "--peclet",
        "10",
        "--json",
        "--out-dir",
        &out,
    ]);
    let alone = json(&[
        "run",
        "volume-diffusivity",
        "--set",
        "geometry.image=\"media/sphere-sc-48.npy\"",
        "--set",
        "geometry.voxel_size=2.5e-5",
        "--json",
        "--no-record",
    ]);
    assert_eq!(c["diffusion"]["d_star"], alone["d_star"]);
    assert_eq!(
        c["diffusion"]["formation_factor"],
        alone["formation_factor"]
    );
    let k = &c["flow"]["permeability_tensor"];
    let zick_homsy = poresph::exact::zick_homsy_simple_cubic_k(0.216, 1.2e-3).unwrap();
    for entry in ["xx", "yy", "zz"] {
        let v = k[entry].as_f64().unwrap();
        assert!(
            (v / zick_homsy - 1.0).abs() < 0.03,
            "k_{entry} {v} against {zick_homsy}"
        );
    }
    let f = c["diffusion"]["formation_factor"][0].as_f64().unwrap();
    let rayleigh = 1.0 / ((1.0 - 0.216) * poresph::exact::simple_cubic_d_star(0.216, 0.0));
    assert!(
        (f / rayleigh - 1.0).abs() < 0.01,
        "F {f} against {rayleigh}"
    );
    let cell = &c["dispersion"]["cell_problem"];
    let pe = cell["peclet"].as_f64().unwrap();
    assert!((pe / 10.0 - 1.0).abs() < 0.005, "Pe {pe}");
    // the dispersion along the flow exceeds the still diffusivity, across it does not
    let (d_l, d_t) = (
        cell["D_L_over_d0"].as_f64().unwrap(),
        cell["D_T_over_d0"].as_f64().unwrap(),
    );
    assert!(d_l > 2.0 && d_t < 1.0 && d_t > 0.5, "D_L {d_l}, D_T {d_t}");
    let replay = json(&[
        "analyze",
        "cell",
        &format!("{out}/dispersion.mcap"),
        "--json",
    ]);
    assert_eq!(
        replay["dispersion_tensor"], cell["dispersion_tensor"],
        "{replay}"
    );
    for name in [
        "flow.mcap",
        "flow-load2.mcap",
        "flow-load3.mcap",
        "diffusivity.mcap",
    ] {
        assert!(dir.join(name).exists(), "{name} not recorded");
    }
}
