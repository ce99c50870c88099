//! `poresph scene keys` against what the validator accepts, and against docs/scenes.md.

use poresph::scene::{scene_keys, KeyDoc, SceneFile};

/// A value of the key's kind that the parser takes (the validator may still refuse its size).
fn sample(k: &KeyDoc) -> toml::Value {
    if let Some((c, _)) = k.choices.first() {
        return toml::Value::String(c.clone());
    }
    sample_of(&k.key, &k.kind)
}

/// A value of `kind`: "number", "array of 4 numbers", "array of 3 (array of 2 integers)", ...
fn sample_of(key: &str, kind: &str) -> toml::Value {
    match kind {
        "number" => toml::Value::Float(1.0),
        "integer" => toml::Value::Integer(1),
        "boolean" => toml::Value::Boolean(true),
        "string" => toml::Value::String("x".into()),
        kind if kind.starts_with("array of") => {
            let rest = kind.trim_start_matches("array of ");
            let (n, item) = match rest.split_once(' ') {
                Some((n, item)) if n.parse::<usize>().is_ok() => (n.parse().unwrap(), item),
                _ => (1, rest),
            };
            let item = match item.strip_prefix('(').and_then(|i| i.strip_suffix(')')) {
                Some(inner) => sample_of(key, inner),
                None => sample_of(key, item.trim_end_matches('s')),
            };
            toml::Value::Array(vec![item; n])
        }
        other => panic!("{key}: no sample for kind {other}"),
    }
}

#[test]
fn every_listed_key_is_one_the_parser_takes() {
    let keys = scene_keys();
    assert!(keys.len() > 80, "{} keys", keys.len());
    // one scene holding every key at once: the parser (serde, unknown keys refused) takes it
    let mut root = toml::Table::new();
    for k in keys.iter().filter(|k| k.kind != "table") {
        let mut t = &mut root;
        let parts: Vec<&str> = k.key.split('.').collect();
        for p in &parts[..parts.len() - 1] {
            t = t
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .unwrap();
        }
        t.insert(parts[parts.len() - 1].to_string(), sample(k));
    }
    let parsed: Result<SceneFile, _> = toml::Value::Table(root.clone()).try_into();
    assert!(
        parsed.is_ok(),
        "the parser refuses a listed key: {:?}",
        parsed.err()
    );
    poresph::scene::check_keys(&root).unwrap();
    // and every key the built-in scenes use is listed
    for name in poresph::scene::builtin_names() {
        let text: toml::Table = poresph::scene::builtin_text(name).unwrap().parse().unwrap();
        let mut stack = vec![(String::new(), text)];
        while let Some((prefix, table)) = stack.pop() {
            for (k, v) in table {
                let key = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                assert!(
                    keys.iter().any(|d| d.key == key),
                    "{name}: `{key}` is not listed"
                );
                if let toml::Value::Table(t) = v {
                    stack.push((key, t));
                }
            }
        }
    }
}

#[test]
fn every_key_has_a_meaning_and_every_choice_is_explained() {
    for k in scene_keys() {
        assert!(
            !k.meaning.is_empty() || k.key == "name" || k.key == "description",
            "`{}` has no doc comment",
            k.key
        );
        for (c, m) in &k.choices {
            assert!(!m.is_empty(), "`{}` = \"{c}\" is not explained", k.key);
        }
    }
}

#[test]
fn docs_hold_the_generated_key_table() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_poresph"))
        .args(["scene", "keys", "--markdown"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let table = String::from_utf8(out.stdout).unwrap();
    let docs =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/scenes.md")).unwrap();
    assert!(
        docs.contains(&table),
        "docs/scenes.md lacks the current `poresph scene keys --markdown` table: regenerate it"
    );
}

#[test]
fn mistyped_keys_are_answered_with_the_nearest_one() {
    let err = |set: &str| {
        poresph::load_scene("square-lattice", &[set.to_string()])
            .unwrap_err()
            .to_string()
    };
    assert!(err("resolution.acros=40").contains("did you mean `resolution.across`"));
    assert!(err("numerics.shiftng=4").contains("did you mean `numerics.shifting`"));
    assert!(err("geometry.across=40").contains("did you mean `resolution.across`"));
    // nothing close: the table's keys are listed instead
    let e = err("geometry.colour=1");
    assert!(
        e.contains("geometry takes") && e.contains("`porosity`"),
        "{e}"
    );
}

#[test]
fn the_commented_examples_are_valid_scenes() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/examples");
    let mut physics = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let path = e.unwrap().path();
        let scene = poresph::load_scene(path.to_str().unwrap(), &[])
            .unwrap_or_else(|err| panic!("{}: {err}", path.display()));
        physics.push(format!("{:?}", scene.physics));
    }
    physics.sort();
    assert_eq!(
        physics,
        ["Diffusion", "Dispersion", "Flow"],
        "one example for each physics"
    );
}
