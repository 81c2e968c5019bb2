//! The source tree's one-way layout, read from the code itself: every top-level module
//! refers only to modules of its own layer or below, and no two modules (files) refer to
//! each other through any chain of references.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, lowest first: a module may use its own layer and those before it.
const LAYERS: &[&[&str]] = &[
    &["error", "alloc", "lanes"],
    &["model"],
    &["config"],
    &["batch"],
    &["metrics"],
    &["stepper"],
    &["backend"],
    &["analysis"],
    &["outputs"],
    &["app"],
];

fn layer(top: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&top))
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

/// The module path of a source file: src/outputs/plot/mod.rs → ["outputs", "plot"].
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts
}

/// The paths after `crate::` and `super::` in code (comments and strings skipped).
fn references(text: &str) -> Vec<(bool, Vec<String>)> {
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        if code.trim_start().starts_with('#') && code.contains("doc") {
            continue;
        }
        for (prefix, is_crate) in [("crate::", true), ("super::", false)] {
            let mut rest = code;
            while let Some(k) = rest.find(prefix) {
                let before = rest[..k].chars().last();
                rest = &rest[k + prefix.len()..];
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '"') {
                    continue;
                }
                let mut path = Vec::new();
                let mut s = rest;
                loop {
                    let ident: String = s
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if ident.is_empty() || !ident.starts_with(|c: char| c.is_ascii_lowercase()) {
                        break;
                    }
                    s = &s[ident.len()..];
                    path.push(ident);
                    match s.strip_prefix("::") {
                        Some(t) => s = t,
                        None => break,
                    }
                }
                out.push((is_crate, path));
            }
        }
    }
    out
}

#[test]
fn modules_depend_only_on_lower_layers_and_never_in_a_loop() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    let mut wrong_layer = Vec::new();
    for f in &files {
        let me = module_of(&src, f);
        if me.is_empty() || me == ["main"] || me == ["lib"] {
            continue;
        }
        let my_layer =
            layer(&me[0]).unwrap_or_else(|| panic!("{}: no layer for {}", f.display(), me[0]));
        for (is_crate, path) in references(&std::fs::read_to_string(f).unwrap()) {
            // `super` of a/b.rs is a; of a/mod.rs (module a), the crate root: both are the
            // module path minus its last segment.
            let mut target: Vec<String> = if is_crate {
                vec![]
            } else {
                me[..me.len() - 1].to_vec()
            };
            // The longest prefix of the path that is a module file.
            for seg in &path {
                let mut next = target.clone();
                next.push(seg.clone());
                if modules.contains(&next) {
                    target = next;
                } else {
                    break;
                }
            }
            if target.is_empty() {
                continue;
            }
            if let Some(l) = layer(&target[0])
                && l > my_layer
            {
                wrong_layer.push(format!("{} uses {}", me.join("::"), target.join("::")));
            }
            // Parent and child modules may refer to each other (re-exports, `super`).
            let related = target.starts_with(&me) || me.starts_with(&target);
            if !related {
                graph.entry(me.clone()).or_default().insert(target);
            }
        }
    }
    assert!(
        wrong_layer.is_empty(),
        "upward references: {wrong_layer:#?}"
    );
    // A depth-first search for a back edge.
    fn visit(
        u: &Vec<String>,
        g: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        state: &mut BTreeMap<Vec<String>, u8>,
        path: &mut Vec<Vec<String>>,
    ) -> Option<Vec<String>> {
        state.insert(u.clone(), 1);
        path.push(u.clone());
        for w in g.get(u).into_iter().flatten() {
            match state.get(w) {
                Some(1) => {
                    let k = path.iter().position(|p| p == w).unwrap();
                    let mut cycle: Vec<String> = path[k..].iter().map(|p| p.join("::")).collect();
                    cycle.push(w.join("::"));
                    return Some(cycle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(w, g, state, path) {
                        return Some(c);
                    }
                }
            }
        }
        path.pop();
        state.insert(u.clone(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for u in graph.keys() {
        if !state.contains_key(u)
            && let Some(cycle) = visit(u, &graph, &mut state, &mut Vec::new())
        {
            panic!("import loop: {}", cycle.join(" → "));
        }
    }
    // The check sees the tree: the outputs use the backend, the backend the stepper.
    assert!(
        graph
            .values()
            .flatten()
            .any(|t| t.first().is_some_and(|t| t == "stepper"))
    );
}
