//! Every key a scene takes, read from the same definitions the validator deserialises into
//! (the `SceneFile` structs, their doc comments and serde defaults, by way of their JSON
//! Schema), so that `poresph scene keys` and the "did you mean" of a mistyped key cannot drift
//! from what the parser accepts.

use super::SceneFile;
use crate::error::SceneError;
use serde_json::{Map, Value};

/// One key of a scene file: a table (`kind` "table") or a value.
#[derive(Debug, Clone, serde::Serialize)]
pub struct KeyDoc {
    /// Dotted path, as `--set` takes it: `geometry.porosity`.
    pub key: String,
    /// "number", "integer", "boolean", "string", "array of 4 numbers", "table", or the
    /// allowed words of a choice.
    pub kind: String,
    /// The choices of a word-valued key, each with its meaning.
    pub choices: Vec<(String, String)>,
    pub default: Option<String>,
    /// Must be given (within its table, when the table is given).
    pub required: bool,
    /// The doc comment of the field: meaning, unit, range.
    pub meaning: String,
}

/// Every key: within each table its values, then its tables, each alphabetical.
pub fn scene_keys() -> Vec<KeyDoc> {
    let schema = serde_json::to_value(schemars::schema_for!(SceneFile))
        .expect("the scene schema serialises");
    let defs = schema
        .get("$defs")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    let mut out = Vec::new();
    walk(&schema, &defs, "", None, &mut out);
    out
}

/// The schema behind a `$ref`, or behind `anyOf: [X, null]` (an optional table or value).
fn resolve<'a>(v: &'a Value, defs: &'a Map<String, Value>) -> &'a Value {
    if let Some(r) = v.get("$ref").and_then(Value::as_str) {
        return defs
            .get(r.trim_start_matches("#/$defs/"))
            .map_or(v, |d| resolve(d, defs));
    }
    if let Some(any) = v.get("anyOf").and_then(Value::as_array) {
        if let Some(x) = any
            .iter()
            .find(|a| a.get("type").and_then(Value::as_str) != Some("null"))
        {
            return resolve(x, defs);
        }
    }
    v
}

fn walk(
    table: &Value,
    defs: &Map<String, Value>,
    prefix: &str,
    defaults: Option<&Value>,
    out: &mut Vec<KeyDoc>,
) {
    let table = resolve(table, defs);
    let Some(props) = table.get("properties").and_then(Value::as_object) else {
        return;
    };
    let required: Vec<&str> = table
        .get("required")
        .and_then(Value::as_array)
        .map(|r| r.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    // a table's own values first, then its tables (each set alphabetical)
    let is_table = |p: &Value| resolve(p, defs).get("properties").is_some();
    let ordered = props
        .iter()
        .filter(|(_, p)| !is_table(p))
        .chain(props.iter().filter(|(_, p)| is_table(p)));
    for (name, prop) in ordered {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        let target = resolve(prop, defs);
        let meaning = prop
            .get("description")
            .or_else(|| target.get("description"))
            .and_then(Value::as_str)
            .unwrap_or("")
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        let default = prop
            .get("default")
            .or_else(|| defaults.and_then(|d| d.get(name)));
        let is_required = required.contains(&name.as_str());
        if target.get("properties").is_some() {
            out.push(KeyDoc {
                key: key.clone(),
                kind: "table".into(),
                choices: vec![],
                default: None,
                required: is_required,
                meaning,
            });
            walk(target, defs, &key, default, out);
            continue;
        }
        let choices: Vec<(String, String)> = target
            .get("oneOf")
            .or_else(|| target.get("enum"))
            .and_then(Value::as_array)
            .map(|alts| {
                // each alternative: a bare word, a `const` with its description, or an `enum`
                // of the words that share one (variants without a doc comment)
                alts.iter()
                    .flat_map(|a| {
                        let meaning = a
                            .get("description")
                            .and_then(Value::as_str)
                            .unwrap_or("")
                            .split_whitespace()
                            .collect::<Vec<_>>()
                            .join(" ");
                        let words: Vec<String> = match a {
                            Value::String(s) => vec![s.clone()],
                            _ => a
                                .get("const")
                                .and_then(Value::as_str)
                                .map(|c| vec![c.to_string()])
                                .or_else(|| {
                                    a.get("enum").and_then(Value::as_array).map(|e| {
                                        e.iter()
                                            .filter_map(Value::as_str)
                                            .map(str::to_string)
                                            .collect()
                                    })
                                })
                                .unwrap_or_default(),
                        };
                        words.into_iter().map(move |w| (w, meaning.clone()))
                    })
                    .collect()
            })
            .unwrap_or_default();
        let kind = if choices.is_empty() {
            kind_of(target)
        } else {
            choices
                .iter()
                .map(|c| format!("\"{}\"", c.0))
                .collect::<Vec<_>>()
                .join(" | ")
        };
        out.push(KeyDoc {
            key,
            kind,
            choices,
            default: default.and_then(as_toml),
            required: is_required,
            meaning,
        });
    }
}

fn kind_of(v: &Value) -> String {
    let types: Vec<&str> = match v.get("type") {
        Some(Value::String(t)) => vec![t.as_str()],
        Some(Value::Array(t)) => t
            .iter()
            .filter_map(Value::as_str)
            .filter(|t| *t != "null")
            .collect(),
        _ => vec![],
    };
    match types.first().copied() {
        Some("array") => {
            let n = v.get("minItems").and_then(Value::as_u64);
            let item = v
                .get("items")
                .map(kind_of)
                .unwrap_or_else(|| "value".into());
            // an array of arrays reads as "array of 3 (array of 2 integers)"
            let items = if item.starts_with("array") {
                format!("({item})")
            } else {
                format!("{item}s")
            };
            match n {
                Some(n) if v.get("maxItems").and_then(Value::as_u64) == Some(n) => {
                    format!("array of {n} {items}")
                }
                _ => format!("array of {items}"),
            }
        }
        Some(t) => t.to_string(),
        None => "value".into(),
    }
}

/// A default as it would be written in the scene file (none for an absent optional value).
fn as_toml(v: &Value) -> Option<String> {
    match v {
        Value::Null => None,
        Value::String(s) => Some(format!("\"{s}\"")),
        Value::Array(a) => Some(format!(
            "[{}]",
            a.iter().filter_map(as_toml).collect::<Vec<_>>().join(", ")
        )),
        other => Some(other.to_string()),
    }
}

/// Refuses a key the scene does not take, naming the nearest one it does.
pub fn check_keys(table: &toml::Table) -> Result<(), SceneError> {
    // the listing comes from the JSON Schema of the scene structs: built once per process
    // (a sweep plan or the property tests check thousands of scenes)
    static KEYS: std::sync::OnceLock<Vec<KeyDoc>> = std::sync::OnceLock::new();
    check_table(table, "", KEYS.get_or_init(scene_keys))
}

fn check_table(table: &toml::Table, prefix: &str, keys: &[KeyDoc]) -> Result<(), SceneError> {
    for (name, value) in table {
        let key = if prefix.is_empty() {
            name.clone()
        } else {
            format!("{prefix}.{name}")
        };
        match keys.iter().find(|k| k.key == key) {
            Some(k) if k.kind == "table" => {
                if let toml::Value::Table(t) = value {
                    check_table(t, &key, keys)?;
                }
            }
            Some(_) => {}
            None => {
                let siblings: Vec<&str> = keys
                    .iter()
                    .map(|k| k.key.as_str())
                    .filter(|k| k.rsplit_once('.').map_or("", |(p, _)| p) == prefix)
                    .collect();
                // the nearest key anywhere: a key can be mistyped or put in the wrong table
                // edits to the last part of the name, plus one for a different table
                let leaf = |k: &str| k.rsplit('.').next().unwrap_or(k).to_string();
                let distance = |k: &str| {
                    strsim::levenshtein(&leaf(k), name)
                        + usize::from(k.rsplit_once('.').map_or("", |(p, _)| p) != prefix)
                };
                let nearest = keys
                    .iter()
                    .map(|k| k.key.as_str())
                    .filter(|k| keys.iter().all(|t| t.key != *k || t.kind != "table"))
                    .min_by_key(|k| distance(k));
                let hint = match nearest {
                    Some(n) if distance(n) <= (name.len() / 3).max(1) => {
                        format!("; did you mean `{n}`?")
                    }
                    _ if siblings.is_empty() => String::new(),
                    _ => format!(
                        "; {} takes {}",
                        if prefix.is_empty() { "a scene" } else { prefix },
                        siblings
                            .iter()
                            .map(|s| format!("`{}`", s.rsplit('.').next().unwrap_or(s)))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                return Err(SceneError::invalid(
                    &key,
                    format!("unknown key{hint} (`poresph scene keys` lists them all)"),
                ));
            }
        }
    }
    Ok(())
}
