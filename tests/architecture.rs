//! The house's plan, checked against its code: the import graph of the
//! library's files (both crates) has no circle, and the core names nothing of
//! the suite's libraries.
//!
//! An import is any `crate::a::b` path outside comments (a `use` or an
//! inline path); the file it names is the deepest module file that exists.
//! Test modules are left out: a test may reach anywhere.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            if p.file_name().unwrap() != "bin" {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") && p.file_name().unwrap() != "tests.rs" {
            out.push(p);
        }
    }
}

/// The module path of a file under `src` (`reports/claims/mod.rs` -> `reports::claims`).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().into_owned()).collect();
    let parts: Vec<&str> = parts
        .iter()
        .map(String::as_str)
        .filter(|&c| c != "mod" && c != "lib")
        .collect();
    parts.join("::")
}

/// The code of a file without its comments and its `#[cfg(test)]` modules.
fn code_of(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start() == "#[cfg(test)]" {
            break;
        }
        let code = line.split("//").next().unwrap_or("");
        out.push_str(code);
        out.push('\n');
    }
    out
}

/// Every file of one crate's library, with the modules it imports.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(src, f)).collect();
    let mut g = BTreeMap::new();
    for f in &files {
        let me = module_of(src, f);
        let code = code_of(&std::fs::read_to_string(f).unwrap());
        let mut deps = BTreeSet::new();
        for (i, _) in code.match_indices("crate::") {
            let path: String = code[i + "crate::".len()..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            let segments: Vec<&str> = path.split("::").filter(|s| !s.is_empty()).collect();
            let target = (1..=segments.len())
                .rev()
                .map(|n| segments[..n].join("::"))
                .find(|m| modules.contains(m));
            if let Some(t) = target {
                if t != me && !me.starts_with(&format!("{t}::")) {
                    deps.insert(t);
                }
            }
        }
        g.insert(me, deps);
    }
    g
}

/// A circle of the graph, if it has one (depth-first search).
fn circle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for d in g.get(n).into_iter().flatten() {
            match state.get(d.as_str()).copied().unwrap_or(0) {
                1 => {
                    let at = stack.iter().position(|s| s == d).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(d.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(d, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in g.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, g, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_import_graph_has_no_circle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for src in [root.join("src"), root.join("crates/disco-core/src")] {
        let g = graph(&src);
        assert!(g.len() > 10, "{}: found only {} files", src.display(), g.len());
        if let Some(c) = circle(&g) {
            panic!("{}: a circle of imports: {}", src.display(), c.join(" -> "));
        }
    }
}

/// The suite's folders, from the ground up: each imports only from its own
/// floor and those below it (the core's folders are below them all).
const SUITE_FLOORS: [&[&str]; 7] = [
    &["error", "memory"],
    &["flags"],
    &["experiments"],
    &["recording"],
    &["reports"],
    &["sweeps"],
    &["cli"],
];

fn floor_of(module: &str) -> Option<usize> {
    let top = module.split("::").next().unwrap_or("");
    SUITE_FLOORS.iter().position(|f| f.contains(&top))
}

#[test]
fn nothing_in_the_suite_runs_back_up() {
    let g = graph(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let mut up = Vec::new();
    for (from, deps) in &g {
        if from.is_empty() {
            continue; // lib.rs: the module list
        }
        let me = floor_of(from).unwrap_or_else(|| panic!("src/{from} is on no floor of SUITE_FLOORS"));
        for d in deps {
            if let Some(f) = floor_of(d) {
                if f > me {
                    up.push(format!("{from} -> {d}"));
                }
            }
        }
    }
    assert!(up.is_empty(), "imports that run back up: {up:?}");
}

/// The checker finds a circle where there is one (so its silence means something).
#[test]
fn the_checker_sees_a_planted_circle() {
    let mut g = BTreeMap::new();
    g.insert("a".to_string(), BTreeSet::from(["b".to_string()]));
    g.insert("b".to_string(), BTreeSet::from(["c".to_string()]));
    g.insert("c".to_string(), BTreeSet::from(["a".to_string()]));
    assert_eq!(circle(&g).unwrap(), ["a", "b", "c", "a"]);
    g.insert("c".to_string(), BTreeSet::new());
    assert!(circle(&g).is_none());
}

/// The core builds on ndarray, rand, serde and thiserror alone: none of the
/// suite's heavy libraries is a dependency of it.
#[test]
fn the_core_depends_on_none_of_the_suites_libraries() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest = std::fs::read_to_string(root.join("crates/disco-core/Cargo.toml")).unwrap();
    let deps = manifest
        .split("[dependencies]")
        .nth(1)
        .unwrap()
        .split("\n[")
        .next()
        .unwrap();
    let names: Vec<&str> = deps
        .lines()
        .filter_map(|l| l.split('=').next())
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .collect();
    let allowed = [
        "ndarray",
        "ndarray-rand",
        "rand",
        "rand_distr",
        "rand_chacha",
        "serde",
        "serde_json",
        "thiserror",
    ];
    for n in &names {
        assert!(allowed.contains(n), "disco-core depends on {n}");
    }
    assert!(names.contains(&"ndarray"), "{names:?}");
}

/// The lines of `text` that open a `match` arm naming units
/// (`UnitKind::Gs | UnitKind::StGs =>`) in a `match` without a catch-all arm
/// (`_ =>` or a binding): a `match` a new unit would have to be added to.
fn unit_arms_without_catch_all(text: &str) -> Vec<usize> {
    let indent = |l: &str| l.len() - l.trim_start().len();
    let is_unit_arm = |l: &str| {
        l.split_once("=>").is_some_and(|(pattern, _)| {
            let alternatives: Vec<&str> = pattern.split('|').map(str::trim).collect();
            !pattern.trim().is_empty()
                && alternatives
                    .iter()
                    .all(|a| a.starts_with("UnitKind::") && !a.contains('('))
        })
    };
    let is_catch_all = |l: &str| {
        l.split_once("=>").is_some_and(|(pattern, _)| {
            let p = pattern.trim();
            !p.is_empty()
                && p.chars()
                    .all(|c| c == '_' || c.is_ascii_lowercase() || c.is_ascii_digit())
        })
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut found = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if !is_unit_arm(line.trim()) {
            continue;
        }
        let depth = indent(line);
        let rest = lines[i + 1..]
            .iter()
            .take_while(|l| l.trim().is_empty() || indent(l) >= depth);
        if !rest.filter(|l| indent(l) == depth).any(|l| is_catch_all(l.trim())) {
            found.push(i + 1);
        }
    }
    found
}

/// Nothing in either crate matches on every unit: a sixth unit is its trait
/// implementation and its table row, and no `match` elsewhere has to learn
/// of it (the core's `tests/sixth_unit.rs` compiles the core with one).
#[test]
fn no_match_names_every_unit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in [
        "src",
        "benches",
        "tests",
        "examples",
        "crates/disco-core/src",
        "crates/disco-core/tests",
    ] {
        let mut all = Vec::new();
        every_rust_file(&root.join(dir), &mut all);
        files.extend(all);
    }
    assert!(files.len() > 100, "{} files", files.len());
    let mut offenders = Vec::new();
    for f in files {
        for line in unit_arms_without_catch_all(&std::fs::read_to_string(&f).unwrap()) {
            offenders.push(format!("{}:{line}", f.strip_prefix(root).unwrap().display()));
        }
    }
    assert!(offenders.is_empty(), "a match over every unit: {offenders:?}");
}

/// The check finds an exhaustive `match` over the units and passes one with a
/// catch-all arm.
#[test]
fn the_unit_match_check_sees_a_planted_match() {
    let exhaustive = "    match u {\n        UnitKind::Ste => 1,\n        UnitKind::Dru | UnitKind::Gs => 2,\n    }\n";
    assert_eq!(unit_arms_without_catch_all(exhaustive), [2, 3]);
    let caught = "    match u {\n        UnitKind::Ste => {\n            1\n        }\n        _ => 0,\n    }\n";
    assert!(unit_arms_without_catch_all(caught).is_empty());
    let bound = "    match u {\n        UnitKind::Ste => 1,\n        other => other as usize,\n    }\n";
    assert!(unit_arms_without_catch_all(bound).is_empty());
}

fn every_rust_file(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries {
        let p = e.unwrap().path();
        if p.is_dir() {
            every_rust_file(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}
