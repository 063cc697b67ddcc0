//! The vendored rapier is the published crate plus the patch series in
//! `vendor/rapier3d-patches/` and nothing else: taking the series off `vendor/rapier3d/`
//! (last patch first, with `git apply -R`) must give back every file exactly as crates.io
//! publishes it, by the SHA-256 of each file listed from the published `.crate` in
//! `published.sha256` (that `.crate`'s own SHA-256 is the one the crates.io index gives,
//! recorded in the series' README). So a change to the vendored source that no patch holds,
//! or a patch that does not hold what the source has, fails here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The published crate's files that pipesnake does not vendor: its tests and the packaging
/// files cargo writes (the series' first patch drops the tests from `Cargo.toml`).
fn not_vendored(path: &str) -> bool {
    path.starts_with("tests/")
        || matches!(
            path,
            "Cargo.lock" | "Cargo.toml.orig" | ".cargo_vcs_info.json"
        )
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), &target).unwrap();
        }
    }
}

fn files(root: &Path, dir: &Path, out: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files(root, &path, out);
        } else {
            let rel = path.strip_prefix(root).unwrap();
            out.push(rel.to_string_lossy().replace('\\', "/"));
        }
    }
}

/// `sha256sum`'s digests of `paths` under `root`.
fn sha256(root: &Path, paths: &[String]) -> BTreeMap<String, String> {
    let out = Command::new("sha256sum")
        .args(paths)
        .current_dir(root)
        .output()
        .expect("sha256sum runs");
    assert!(
        out.status.success(),
        "sha256sum: {}",
        crate::common::stderr(&out)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (digest, path) = l.split_once("  ").expect("`DIGEST  PATH`");
            (path.to_string(), digest.to_string())
        })
        .collect()
}

fn series(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_to_string(dir.join("series"))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| dir.join(l.trim()))
        .collect()
}

#[test]
fn the_vendored_rapier_is_the_published_crate_plus_the_series() {
    let patches = Path::new(ROOT).join("vendor/rapier3d-patches");
    let series = series(&patches);
    assert!(series.len() >= 2, "a series: {series:?}");
    // Every patch file of the folder is in the series (none lies there unapplied).
    for entry in std::fs::read_dir(&patches).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "patch") {
            assert!(
                series.contains(&path),
                "{} is not in `series`",
                path.display()
            );
        }
    }
    let work = crate::common::scratch("rapier-published");
    copy_tree(&Path::new(ROOT).join("vendor/rapier3d"), &work);
    for patch in series.iter().rev() {
        // Outside any repository (the ceiling stops git's search above the scratch folder),
        // `git apply` patches the files in the current directory.
        let out = Command::new("git")
            .args(["apply", "-R", "--whitespace=nowarn"])
            .arg(patch)
            .current_dir(&work)
            .env("GIT_CEILING_DIRECTORIES", work.parent().unwrap())
            .output()
            .expect("git runs");
        assert!(
            out.status.success(),
            "{} does not come off the vendored source: {}",
            patch.display(),
            crate::common::stderr(&out)
        );
    }
    let published: BTreeMap<String, String> =
        std::fs::read_to_string(patches.join("published.sha256"))
            .unwrap()
            .lines()
            .map(|l| {
                let (digest, path) = l.split_once("  ").expect("`DIGEST  PATH`");
                (path.to_string(), digest.to_string())
            })
            .collect();
    assert!(published.contains_key("src/lib.rs"), "a crate's listing");
    let mut present = Vec::new();
    files(&work, &work, &mut present);
    present.sort();
    let digests = sha256(&work, &present);
    let mut wrong = Vec::new();
    for (path, digest) in &digests {
        match published.get(path) {
            None => wrong.push(format!("{path}: not in the published crate")),
            Some(p) if p != digest => {
                wrong.push(format!("{path}: differs from the published file"))
            }
            Some(_) => {}
        }
    }
    for path in published.keys() {
        if !digests.contains_key(path) && !not_vendored(path) {
            wrong.push(format!("{path}: published, missing from vendor/rapier3d"));
        }
    }
    assert!(
        wrong.is_empty(),
        "vendor/rapier3d less the series is not the published crate:\n{}",
        wrong.join("\n")
    );
}
