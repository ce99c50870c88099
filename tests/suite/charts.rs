//! Every `--plot` of `analyze`, in PNG and SVG at a small size: the files are valid images of
//! the size asked for (the gallery in docs/gallery is drawn by the same code).

use std::path::{Path, PathBuf};
use std::process::Command;

fn poresph(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn sample(name: &str) -> String {
    format!("{}/recordings/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn check_png(path: &Path, size: (u32, u32)) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: not a PNG: {e}", path.display()));
    assert_eq!((img.width(), img.height()), size, "{}", path.display());
    // not blank: a chart draws in more than one colour
    let rgb = img.to_rgb8();
    let first = rgb.get_pixel(0, 0);
    assert!(
        rgb.pixels().filter(|p| *p != first).count() > 1000,
        "{}: blank",
        path.display()
    );
}

fn check_svg(path: &Path, size: (u32, u32)) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut reader = quick_xml::Reader::from_str(&text);
    let mut root = None;
    let mut elements = 0;
    loop {
        match reader.read_event() {
            Ok(quick_xml::events::Event::Start(e)) | Ok(quick_xml::events::Event::Empty(e)) => {
                elements += 1;
                if root.is_none() {
                    let attr = |k: &str| {
                        e.attributes()
                            .flatten()
                            .find(|a| a.key.as_ref() == k.as_bytes())
                            .map(|a| String::from_utf8_lossy(&a.value).to_string())
                    };
                    root = Some((
                        String::from_utf8_lossy(e.name().as_ref()).to_string(),
                        attr("width"),
                        attr("height"),
                    ));
                }
            }
            Ok(quick_xml::events::Event::Eof) => break,
            Err(e) => panic!("{}: not well-formed XML: {e}", path.display()),
            _ => {}
        }
    }
    assert_eq!(
        root,
        Some((
            "svg".to_string(),
            Some(size.0.to_string()),
            Some(size.1.to_string())
        )),
        "{}",
        path.display()
    );
    assert!(elements > 50, "{}: {elements} elements", path.display());
}

#[test]
fn every_analysis_plot_is_a_valid_png_and_svg() {
    let dir: PathBuf = std::env::temp_dir().join(format!("poresph-charts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let convection = sample("sample-convection-square.mcap");
    let diffusivity = sample("sample-diffusivity-square.mcap");
    let cases = [
        ("flow", &convection),
        ("tortuosity", &convection),
        ("seepage", &convection),
        ("dispersion", &convection),
        ("diffusivity", &diffusivity),
    ];
    for (what, rec) in cases {
        for ext in ["png", "svg"] {
            let out = dir.join(format!("{what}.{ext}"));
            let (ok, err) = poresph(&[
                "analyze",
                what,
                rec,
                "--plot",
                out.to_str().unwrap(),
                "--size",
                "480x320",
                "--font-scale",
                "0.8",
            ]);
            assert!(ok, "analyze {what} --plot {ext}: {err}");
            if ext == "png" {
                check_png(&out, (480, 320));
            } else {
                check_svg(&out, (480, 320));
            }
        }
    }
    // a format that is neither is refused, naming both
    let (ok, err) = poresph(&[
        "analyze",
        "flow",
        &convection,
        "--plot",
        dir.join("flow.jpg").to_str().unwrap(),
    ]);
    assert!(!ok && err.contains(".png or .svg"), "{err}");
    let (ok, err) = poresph(&[
        "analyze",
        "flow",
        &convection,
        "--plot",
        dir.join("x.png").to_str().unwrap(),
        "--size",
        "10x10",
    ]);
    assert!(!ok && err.contains("--size"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
