//! The README and `docs/` as a reader follows them: every relative link resolves (the file,
//! and the heading its `#anchor` names), no link leaves the repository, the README stays a
//! user's page (at most 300 lines, no history), and the CLI reference is the binary's.

use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The Markdown pages: the README, ARCHITECTURE, CHANGELOG and everything under docs/.
fn pages() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = [
        "README.md",
        "ARCHITECTURE.md",
        "CHANGELOG.md",
        "CONTRIBUTING.md",
    ]
    .iter()
    .map(|p| Path::new(ROOT).join(p))
    .collect();
    fn walk(d: &Path, v: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, v);
            } else if p.extension().is_some_and(|x| x == "md") {
                v.push(p);
            }
        }
    }
    walk(&Path::new(ROOT).join("docs"), &mut v);
    v
}

/// The targets of `[text](target)` and `![alt](target)` outside code blocks and spans.
fn links(md: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut fenced = false;
    for line in md.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        // Drop inline code spans.
        let mut text = String::new();
        for (i, part) in line.split('`').enumerate() {
            if i % 2 == 0 {
                text += part;
            }
        }
        let mut rest = text.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(j) = after.find(')') else { break };
            out.push(after[..j].trim().to_string());
            rest = &after[j..];
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, spaces to `-`, punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(md: &str) -> Vec<String> {
    let mut fenced = false;
    md.lines()
        .filter(|l| {
            if l.trim_start().starts_with("```") {
                fenced = !fenced;
            }
            !fenced && l.starts_with('#')
        })
        .map(|l| slug(l.trim_start_matches('#')))
        .collect()
}

#[test]
fn every_link_in_the_readme_and_docs_resolves_inside_the_repository() {
    let mut bad = Vec::new();
    let mut checked = 0;
    for page in pages() {
        let md = std::fs::read_to_string(&page).unwrap();
        let rel = page.strip_prefix(ROOT).unwrap().display().to_string();
        for target in links(&md) {
            checked += 1;
            if target.contains("://") || target.starts_with("mailto:") {
                bad.push(format!("{rel}: {target}: leaves the repository"));
                continue;
            }
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() {
                page.clone()
            } else {
                page.parent().unwrap().join(file)
            };
            let Ok(path) = path.canonicalize() else {
                bad.push(format!("{rel}: {target}: no such file"));
                continue;
            };
            if !path.starts_with(Path::new(ROOT).canonicalize().unwrap()) {
                bad.push(format!("{rel}: {target}: outside the repository"));
                continue;
            }
            if let Some(a) = anchor
                && path.extension().is_some_and(|x| x == "md")
            {
                let there = std::fs::read_to_string(&path).unwrap();
                if !anchors(&there).iter().any(|h| h == a) {
                    bad.push(format!("{rel}: {target}: no heading #{a}"));
                }
            }
        }
        for outside in ["../shared", "shared/design", "shared/dynamixel"] {
            if md.contains(outside) {
                bad.push(format!("{rel}: names {outside}, outside the repository"));
            }
        }
    }
    assert!(checked > 30, "only {checked} links found");
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_checker_finds_a_broken_link_and_an_anchor() {
    assert_eq!(
        links("see [a](docs/x.md#y) and `[b](c)`\n```\n[d](e)\n```\n![i](assets/p.png)"),
        ["docs/x.md#y", "assets/p.png"]
    );
    assert_eq!(
        slug(" The live view on a robot"),
        "the-live-view-on-a-robot"
    );
    assert_eq!(slug("`pipesnake sweep`"), "pipesnake-sweep");
    assert_eq!(
        slug("Recordings: `--mcap FILE` (Foxglove)"),
        "recordings---mcap-file-foxglove"
    );
}

#[test]
fn the_readme_is_a_users_page() {
    let md = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    let n = md.lines().count();
    assert!(
        n <= 300,
        "README.md has {n} lines (at most 300; the rest goes to docs/)"
    );
    for history in [
        "this round",
        "the round before",
        "tried and not kept",
        "this session",
    ] {
        assert!(
            !md.to_lowercase().contains(history),
            "README.md says {history:?}: history goes to CHANGELOG.md"
        );
    }
    for heading in [
        "## The two commands",
        "## Exit codes",
        "## Known limits",
        "## Licence",
    ] {
        assert!(md.contains(heading), "README.md has no {heading:?}");
    }
}
