//! `--set key=value` overrides on the raw TOML table, before serde sees it, so an
//! unknown key is rejected by the same `deny_unknown_fields` as in a file.

use crate::error::SceneError;

/// Keys that exclude each other: setting one removes the others of its group.
const EXCLUSIVE: &[&[&str]] = &[
    &[
        "geometry.radius",
        "geometry.porosity",
        "geometry.semi_major",
    ],
    &["resolution.across", "resolution.dx"],
];

pub fn apply_overrides(table: &mut toml::Table, overrides: &[String]) -> Result<(), SceneError> {
    for item in overrides {
        let (key, raw) = item
            .split_once('=')
            .ok_or_else(|| SceneError::BadOverride(item.clone()))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(SceneError::BadOverride(item.clone()));
        }
        let value = parse_value(raw.trim());
        for group in EXCLUSIVE {
            if group.contains(&key) {
                for other in group.iter().filter(|k| **k != key) {
                    remove_path(table, other);
                }
            }
        }
        set_path(table, key, value).map_err(|_| SceneError::BadOverride(item.clone()))?;
    }
    Ok(())
}

/// A TOML literal if it parses as one (numbers, booleans, arrays, quoted strings), else a bare string.
fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.to_string())),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

fn set_path(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), ()> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().ok_or(())?;
    let mut cur = table;
    for p in parts {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or(())?;
    }
    cur.insert(last.to_string(), value);
    Ok(())
}

fn remove_path(table: &mut toml::Table, key: &str) {
    let mut parts: Vec<&str> = key.split('.').collect();
    let Some(last) = parts.pop() else { return };
    let mut cur = table;
    for p in parts {
        match cur.get_mut(p).and_then(|v| v.as_table_mut()) {
            Some(t) => cur = t,
            None => return,
        }
    }
    cur.remove(last);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_nested_values_and_clears_exclusive_keys() {
        let mut t: toml::Table = "[geometry]\nradius = 1.0\n[resolution]\ndx = 0.1\n"
            .parse()
            .unwrap();
        apply_overrides(
            &mut t,
            &[
                "geometry.porosity=0.4".into(),
                "resolution.across=20".into(),
            ],
        )
        .unwrap();
        assert!(t["geometry"].get("radius").is_none());
        assert_eq!(t["geometry"]["porosity"].as_float(), Some(0.4));
        assert_eq!(t["resolution"]["across"].as_integer(), Some(20));
        assert!(t["resolution"].get("dx").is_none());
        apply_overrides(&mut t, &["resolution.kernel=cubic".into()]).unwrap();
        assert_eq!(t["resolution"]["kernel"].as_str(), Some("cubic"));
        assert!(apply_overrides(&mut t, &["novalue".into()]).is_err());
    }
}
