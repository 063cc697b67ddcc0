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

/// ARCHITECTURE.md's table "What each folder owns and may import": module → the modules it
/// may import. A cell names modules in backticks, "—" for none, "everything", and "core" for
/// the core the document defines above the table (its own line: "The core: `a`, `b`, …").
fn allowed_edges(doc: &str) -> BTreeMap<String, Option<BTreeSet<String>>> {
    let ticked = |text: &str| -> BTreeSet<String> {
        text.split('`')
            .skip(1)
            .step_by(2)
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .collect()
    };
    let core_line = doc
        .lines()
        .find(|l| l.starts_with("The core:"))
        .expect("ARCHITECTURE.md defines the core (a line \"The core: `a`, `b`, …\")");
    let core = ticked(core_line);
    let section = doc
        .split("## What each folder owns and may import")
        .nth(1)
        .expect("ARCHITECTURE.md has its section \"What each folder owns and may import\"");
    let mut out = BTreeMap::new();
    for line in section.lines().skip_while(|l| !l.starts_with('|')) {
        if !line.starts_with('|') {
            break;
        }
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        let [module, _owns, may] = cells[..] else {
            panic!("ARCHITECTURE.md: a row of the module table has not three cells: {line}");
        };
        let Some(module) = ticked(module).into_iter().next() else {
            continue; // the header and its rule
        };
        let allowed = if may == "everything" {
            None
        } else {
            let mut set = ticked(may);
            if may
                .split(|c: char| !c.is_alphanumeric())
                .any(|w| w == "core")
            {
                set.extend(core.iter().cloned());
            }
            Some(set)
        };
        out.insert(module, allowed);
    }
    out
}

#[test]
fn the_table_reads_its_cells() {
    let doc = "The core: `a`, `b`.\n\n## What each folder owns and may import\n\n\
               | module | owns | may import |\n|---|---|---|\n\
               | `a` | x | — |\n| `b` | y | `a` |\n| `c` | z | core, `d` |\n\
               | `d` | w | everything |\n\ntext\n";
    let t = allowed_edges(doc);
    let set = |v: &[&str]| Some(v.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>());
    assert_eq!(t["a"], set(&[]));
    assert_eq!(t["b"], set(&["a"]));
    assert_eq!(t["c"], set(&["a", "b", "d"]));
    assert_eq!(t["d"], None);
    assert_eq!(t.len(), 4);
}

/// Every module's imports are among those ARCHITECTURE.md's table allows it, and the table
/// names every module of `src/` and no other: the document and the code cannot drift.
#[test]
fn the_edges_keep_to_architecture_md() {
    let g = src_graph();
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("ARCHITECTURE.md"))
            .expect("read ARCHITECTURE.md");
    let table = allowed_edges(&doc);
    let in_src: BTreeSet<&String> = g.keys().collect();
    let in_doc: BTreeSet<&String> = table.keys().collect();
    assert_eq!(
        in_src, in_doc,
        "the modules of src/ and those of ARCHITECTURE.md's table differ"
    );
    let mut bad = Vec::new();
    for (m, deps) in &g {
        let Some(Some(allowed)) = table.get(m) else {
            continue;
        };
        for d in deps.iter().filter(|d| g.contains_key(*d)) {
            if !allowed.contains(d) {
                bad.push(format!("{m} imports {d}"));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "imports ARCHITECTURE.md's table does not allow: {bad:?}"
    );
}
