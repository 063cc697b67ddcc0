//! The module graph of `src/`: no two top-level modules import each other, directly or
//! around a circle, and the edges keep to their layers (ARCHITECTURE.md).
//!
//! Each file belongs to the top-level module it is under (`src/sim/world.rs` → `sim`); every
//! `crate::name` in its code (comments left out, `crate::{a, b}` groups included) is an
//! import of `name`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Graph = BTreeMap<String, BTreeSet<String>>;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The names after `crate::` in one line of code: `crate::sim::x` → `sim`,
/// `crate::{sim::x, state}` → `sim`, `state`.
fn imports_in(line: &str) -> Vec<String> {
    let code = line.split("//").next().unwrap_or("");
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // e.g. `mycrate::`
        }
        if let Some(group) = rest.strip_prefix('{') {
            let end = group.find('}').unwrap_or(group.len());
            for item in group[..end].split(',') {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.push(name);
                }
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.push(name);
            }
        }
    }
    out
}

fn graph_of(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut g = Graph::new();
    for f in files {
        let rel = f.strip_prefix(src).expect("under src");
        let first = rel.components().next().expect("a file");
        let module = first
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if module == "lib" || module == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let deps = g.entry(module.clone()).or_default();
        for line in text.lines() {
            for m in imports_in(line) {
                if m != module {
                    deps.insert(m);
                }
            }
        }
    }
    g
}

/// The strongly connected components with more than one module (Tarjan), each sorted.
fn cycles(g: &Graph) -> Vec<Vec<String>> {
    struct T<'a> {
        g: &'a Graph,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a str) {
        let i = t.index.len();
        t.index.insert(v, i);
        t.low.insert(v, i);
        t.stack.push(v);
        t.on.insert(v);
        for w in t.g.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !t.g.contains_key(w) {
                continue;
            }
            if !t.index.contains_key(w) {
                visit(t, w);
                let lw = t.low[w];
                let lv = t.low[v];
                t.low.insert(v, lv.min(lw));
            } else if t.on.contains(w) {
                let iw = t.index[w];
                let lv = t.low[v];
                t.low.insert(v, lv.min(iw));
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(w);
                comp.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t = T {
        g,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in g.keys() {
        if !t.index.contains_key(v.as_str()) {
            visit(&mut t, v);
        }
    }
    t.out
}

fn src_graph() -> Graph {
    graph_of(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"))
}

#[test]
fn the_checker_finds_a_cycle_and_reads_grouped_imports() {
    assert_eq!(
        imports_in("use crate::{sim::world::Pipe, state}; // crate::robot"),
        vec!["sim", "state"]
    );
    assert_eq!(
        imports_in("let x = mycrate::a; crate::gait::f()"),
        vec!["gait"]
    );
    let mut g = Graph::new();
    for (a, b) in [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d"), ("d", "e")] {
        g.entry(a.into()).or_default().insert(b.into());
        g.entry(b.into()).or_default();
    }
    assert_eq!(cycles(&g), vec![vec!["a", "b", "c"]]);
    g.get_mut("c").unwrap().remove("a");
    assert!(cycles(&g).is_empty());
}

#[test]
fn no_module_imports_in_a_circle() {
    let g = src_graph();
    for m in [
        "cli", "control", "gait", "robot", "scene", "servo", "sim", "state", "view",
    ] {
        assert!(g.contains_key(m), "module {m} not found: {:?}", g.keys());
    }
    let c = cycles(&g);
    assert!(
        c.is_empty(),
        "modules that import each other around a circle: {c:?}\n{g:#?}"
    );
}

#[test]
fn the_edges_keep_to_their_layers() {
    let g = src_graph();
    // The edges: they meet only in the data layer.
    let edges = [
        "sim",
        "robot",
        "view",
        "cli",
        "experiment",
        "serial",
        "soak",
        "foxglove_live",
    ];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        edges.iter().chain(extra).copied().collect()
    };
    let forbidden: Vec<(&str, Vec<&str>)> = vec![
        // The core is plain Rust: it knows no edge, nor the data layer, nor the bus.
        ("scene", with(&["state", "dynamixel"])),
        ("gait", with(&["state", "dynamixel"])),
        ("control", with(&["state", "dynamixel"])),
        ("servo", with(&["state", "dynamixel", "scene"])),
        // The data layer sits between the core and the edges.
        ("state", with(&["dynamixel"])),
        (
            "sim",
            vec!["robot", "view", "cli", "experiment", "serial", "soak"],
        ),
        (
            "robot",
            vec!["sim", "view", "cli", "experiment", "serial", "soak"],
        ),
        ("view", vec!["cli", "experiment", "soak"]),
        ("experiment", vec!["robot", "view", "cli", "serial", "soak"]),
        // The soaks join the simulator and the robot's drive, as the command line does.
        ("soak", vec!["view", "cli", "experiment", "serial"]),
        // The live Foxglove view knows only the data layer and the core.
        (
            "foxglove_live",
            with(&[])
                .into_iter()
                .filter(|m| *m != "foxglove_live")
                .collect(),
        ),
        // The serial plugin knows only the live channel.
        (
            "serial",
            with(&[]).into_iter().filter(|m| *m != "serial").collect(),
        ),
    ];
    let mut bad = Vec::new();
    for (m, not) in forbidden {
        for n in not {
            if g.get(m).is_some_and(|d| d.contains(n)) {
                bad.push(format!("{m} imports {n}"));
            }
        }
    }
    assert!(bad.is_empty(), "{bad:?}");
}
