//! The calibration stages depend one way: no module of `src/calib`
//! reaches, through `super::` or `crate::calib::` paths outside comments
//! and test modules, a module that reaches it back (docs/architecture.md).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The text of a module's code without its tests and comment lines.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap_or("");
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module names a text reaches through any of `prefixes`.
fn named(text: &str, prefixes: &[&str]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for prefix in prefixes {
        for (i, _) in text.match_indices(prefix) {
            let rest = &text[i + prefix.len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
        }
    }
    out
}

fn texts(path: &Path) -> Vec<String> {
    if path.is_dir() {
        let mut v = Vec::new();
        for e in std::fs::read_dir(path).unwrap().flatten() {
            v.extend(texts(&e.path()));
        }
        v
    } else if path.extension().is_some_and(|e| e == "rs") {
        vec![std::fs::read_to_string(path).unwrap()]
    } else {
        Vec::new()
    }
}

/// Each module directly under `dir` (a file `X.rs` or a folder `X/`, but
/// none of `skip`) with the modules among them its code reaches through
/// `prefixes` (outside comments and test modules).
fn graph_of(dir: &str, skip: &[&str], prefixes: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for e in std::fs::read_dir(&root).unwrap().flatten() {
        let p = e.path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        if skip.contains(&name.as_str()) {
            continue;
        }
        let deps = g.entry(name).or_default();
        for t in texts(&p) {
            deps.extend(named(&code(&t), prefixes));
        }
    }
    let names: BTreeSet<String> = g.keys().cloned().collect();
    for (k, v) in g.iter_mut() {
        v.retain(|d| names.contains(d) && d != k);
    }
    g
}

/// Each calib module with the calib modules it uses.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    graph_of("src/calib", &["mod"], &["super::", "crate::calib::"])
}

/// Each top-level module of the library with the top-level modules it
/// names through `crate::X` (the library's root and the command, which
/// calls everything, left out).
fn crate_graph() -> BTreeMap<String, BTreeSet<String>> {
    graph_of("src", &["lib", "main", "cli"], &["crate::"])
}

/// A cycle through `u`, if any (depth-first search).
fn cycle(
    g: &BTreeMap<String, BTreeSet<String>>,
    u: &str,
    state: &mut BTreeMap<String, u8>,
    stack: &mut Vec<String>,
) -> Option<Vec<String>> {
    state.insert(u.to_string(), 1);
    stack.push(u.to_string());
    for v in &g[u] {
        match state.get(v) {
            Some(1) => {
                let at = stack.iter().position(|s| s == v).unwrap();
                let mut c = stack[at..].to_vec();
                c.push(v.clone());
                return Some(c);
            }
            None => {
                if let Some(c) = cycle(g, v, state, stack) {
                    return Some(c);
                }
            }
            _ => {}
        }
    }
    stack.pop();
    state.insert(u.to_string(), 2);
    None
}

/// Fail with the first import cycle of `g`, if any.
fn assert_acyclic(g: &BTreeMap<String, BTreeSet<String>>) {
    let mut state = BTreeMap::new();
    for u in g.keys() {
        if !state.contains_key(u) {
            let c = cycle(g, u, &mut state, &mut Vec::new());
            assert!(c.is_none(), "import cycle: {}", c.unwrap().join(" -> "));
        }
    }
}

#[test]
fn the_calibration_stages_have_no_import_cycle() {
    let g = graph();
    assert!(g.len() >= 25, "{} modules found", g.len());
    assert!(g["calibrate"].contains("solve") && g["gates"].contains("signatures"));
    assert_acyclic(&g);
    // The vocabulary below every stage uses none of them.
    for low in ["options", "error", "result", "verdict"] {
        for stage in [
            "calibrate",
            "setup",
            "solve",
            "gates",
            "assemble",
            "structural",
            "registration",
        ] {
            assert!(!g[low].contains(stage), "{low} uses the stage {stage}");
        }
    }
}

#[test]
fn the_library_layers_have_no_import_cycle() {
    let g = crate_graph();
    assert!(g.len() >= 18, "{} modules found", g.len());
    assert!(g["calib"].contains("kinematics") && g["report"].contains("calib"));
    assert_acyclic(&g);
    // The model knows no stage above it: parameters, rotations and the
    // robot use nothing of kinematics, calibration, files or reports.
    for low in ["params", "rotation", "robot"] {
        for high in ["kinematics", "calib", "io", "report", "design", "sim"] {
            assert!(!g[low].contains(high), "{low} uses {high}");
        }
    }
}
