//! The dependency rule of ARCHITECTURE.md, held: every `crate::module` reference in the
//! library's non-test code must be an edge the layering table allows, and the modules must
//! not import one another in a cycle.
//!
//! The table is read from ARCHITECTURE.md (the rows of `| module | may use |` under
//! "## Layers"), so the document and the rule cannot drift apart.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The layering table: module -> the modules it may use.
fn allowed() -> BTreeMap<String, BTreeSet<String>> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let section = text
        .split("\n## Layers")
        .nth(1)
        .expect("a '## Layers' section in ARCHITECTURE.md");
    let section = section.split("\n## ").next().unwrap();
    let mut table = BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let module = cells[1].trim_matches('`').to_string();
        let uses: BTreeSet<String> = cells[2]
            .split(',')
            .map(|s| s.trim().trim_matches('`').to_string())
            .filter(|s| !s.is_empty() && s != "-")
            .collect();
        table.insert(module, uses);
    }
    assert!(
        table.len() >= 10,
        "the layering table of ARCHITECTURE.md has {} rows",
        table.len()
    );
    table
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Top-level module of a library file (None for the crate root and the binary's files: a
/// library module is one that lib.rs declares).
fn module_of(path: &Path) -> Option<String> {
    let rel = path.strip_prefix(root().join("src")).unwrap();
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    let name = first.strip_suffix(".rs").unwrap_or(&first).to_string();
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).unwrap();
    let declared = lib
        .lines()
        .filter_map(|l| {
            l.trim()
                .strip_prefix("pub mod ")
                .or_else(|| l.trim().strip_prefix("mod "))
        })
        .any(|m| m.trim_end_matches(';').trim() == name);
    declared.then_some(name)
}

/// Names the crate root re-exports (`pub use m::{A, B}` in lib.rs) and macros exported at the
/// root, mapped to the module that defines them.
fn root_names() -> BTreeMap<String, String> {
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).unwrap();
    let mut names = BTreeMap::new();
    for line in lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub use "))
    {
        let (module, rest) = line.split_once("::").unwrap();
        for n in rest
            .trim_end_matches(';')
            .trim_matches(|c| c == '{' || c == '}')
            .split(',')
        {
            names.insert(n.trim().to_string(), module.to_string());
        }
    }
    names.insert("with_kernel".into(), "kernels".into());
    names
}

/// The text without its `#[cfg(test)]` items (unit tests may use anything): each is cut from
/// the attribute to the brace that closes the item.
fn without_test_modules(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..i]);
        let after = &rest[i..];
        let Some(open) = after.find('{') else {
            return out;
        };
        let mut depth = 0;
        let mut end = after.len();
        for (k, c) in after[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + k + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        rest = &after[end..];
    }
    out.push_str(rest);
    out
}

/// The names a path prefix such as `crate::` is followed by: one identifier, or each first
/// identifier of a `{a, b::c}` group.
fn idents_after(after: &str) -> Vec<String> {
    if let Some(group) = after.strip_prefix('{') {
        group
            .split('}')
            .next()
            .unwrap()
            .split(',')
            .map(|s| s.trim().split("::").next().unwrap().to_string())
            .collect()
    } else {
        vec![after
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()]
    }
}

/// The modules a file's non-test code refers to by `crate::name`.
fn references(
    text: &str,
    modules: &BTreeSet<String>,
    names: &BTreeMap<String, String>,
) -> BTreeSet<String> {
    let code = without_test_modules(text);
    let code: String = code
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    let mut out = BTreeSet::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + 7..];
        for id in idents_after(after) {
            if modules.contains(&id) {
                out.insert(id);
            } else if let Some(m) = names.get(&id) {
                out.insert(m.clone());
            } else if !id.is_empty() {
                panic!("crate::{id}: neither a top-level module nor a name lib.rs re-exports");
            }
        }
        rest = after;
    }
    out
}

/// Every edge of the library's module graph, with the file that makes it.
fn edges() -> Vec<(String, String, PathBuf)> {
    let table = allowed();
    let mut files = vec![];
    rust_files(&root().join("src"), &mut files);
    let modules: BTreeSet<String> = files.iter().filter_map(|f| module_of(f)).collect();
    for m in &modules {
        assert!(
            table.contains_key(m),
            "module `{m}` has no row in the layering table of ARCHITECTURE.md"
        );
    }
    let names = root_names();
    let mut edges = vec![];
    for f in files {
        let Some(from) = module_of(&f) else { continue };
        let text = std::fs::read_to_string(&f).unwrap();
        for to in references(&text, &modules, &names) {
            if to != from {
                edges.push((from.clone(), to, f.clone()));
            }
        }
    }
    edges
}

#[test]
fn every_import_is_allowed_by_the_layering_table() {
    let table = allowed();
    let bad: Vec<String> = edges()
        .into_iter()
        .filter(|(from, to, _)| !table[from].contains(to))
        .map(|(from, to, f)| {
            format!(
                "{} uses `{to}`, which the row of `{from}` does not allow",
                f.strip_prefix(root()).unwrap().display()
            )
        })
        .collect();
    assert!(
        bad.is_empty(),
        "forbidden imports (see ARCHITECTURE.md, Layers):\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_modules_import_one_another_without_cycles() {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (from, to, _) in edges() {
        graph.entry(from).or_default().insert(to);
    }
    // depth-first search for a back edge
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        match state.get(n) {
            Some(1) => {
                let i = path.iter().position(|p| p == n).unwrap();
                let mut cycle = path[i..].to_vec();
                cycle.push(n.to_string());
                return Some(cycle);
            }
            Some(2) => return None,
            _ => {}
        }
        state.insert(n.to_string(), 1);
        path.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, g, state, path) {
                return Some(c);
            }
        }
        path.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if let Some(cycle) = visit(n, &graph, &mut state, &mut vec![]) {
            panic!("import cycle: {}", cycle.join(" -> "));
        }
    }
}

#[test]
fn the_layering_table_itself_has_no_cycle() {
    // a table that allowed a cycle would let one in unnoticed
    let table = allowed();
    let mut order: Vec<String> = vec![];
    let mut left: BTreeMap<String, BTreeSet<String>> = table.clone();
    while !left.is_empty() {
        let ready: Vec<String> = left
            .iter()
            .filter(|(_, uses)| {
                uses.iter()
                    .all(|u| order.contains(u) || !table.contains_key(u))
            })
            .map(|(m, _)| m.clone())
            .collect();
        assert!(
            !ready.is_empty(),
            "the layering table allows a cycle among {:?}",
            left.keys().collect::<Vec<_>>()
        );
        for m in ready {
            left.remove(&m);
            order.push(m);
        }
    }
}

/// Edges between the files of one folder module (`solver/flow.rs` -> `solver/stokes.rs`),
/// made by `super::name` or `crate::folder::name` in non-test code. The folder's own `mod.rs`
/// is left out: it declares and re-exports its children, which is not an import between them.
fn sibling_edges() -> BTreeMap<String, BTreeMap<String, BTreeSet<String>>> {
    let mut files = vec![];
    rust_files(&root().join("src"), &mut files);
    let mut folders: BTreeMap<String, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for f in &files {
        let rel = f.strip_prefix(root().join("src")).unwrap();
        let parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().to_string())
            .collect();
        if parts.len() != 2 || module_of(f).is_none() {
            continue;
        }
        let (folder, file) = (&parts[0], parts[1].trim_end_matches(".rs").to_string());
        if file == "mod" {
            continue;
        }
        let siblings: BTreeSet<String> = std::fs::read_dir(root().join("src").join(folder))
            .unwrap()
            .filter_map(|e| {
                let n = e.unwrap().file_name().to_string_lossy().to_string();
                let n = n.strip_suffix(".rs").unwrap_or(&n).to_string();
                (n != "mod").then_some(n)
            })
            .collect();
        let code = without_test_modules(&std::fs::read_to_string(f).unwrap());
        let code: String = code
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        let mut to = BTreeSet::new();
        for prefix in ["super::".to_string(), format!("crate::{folder}::")] {
            let mut rest = code.as_str();
            while let Some(i) = rest.find(&prefix) {
                let after = &rest[i + prefix.len()..];
                to.extend(
                    idents_after(after)
                        .into_iter()
                        .filter(|id| siblings.contains(id) && *id != file),
                );
                rest = after;
            }
        }
        folders.entry(folder.clone()).or_default().insert(file, to);
    }
    folders
}

#[test]
fn the_files_of_a_folder_import_one_another_without_cycles() {
    for (folder, graph) in sibling_edges() {
        for (a, uses) in &graph {
            for b in uses {
                // a two-file circle, or longer ones through a third file
                let mut seen = BTreeSet::new();
                let mut stack = vec![b.clone()];
                while let Some(n) = stack.pop() {
                    if &n == a {
                        panic!("import cycle inside src/{folder}/: {a} -> {b} -> ... -> {a}");
                    }
                    if seen.insert(n.clone()) {
                        stack.extend(graph.get(&n).into_iter().flatten().cloned());
                    }
                }
            }
        }
    }
}
