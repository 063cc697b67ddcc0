#!/usr/bin/env bash
# The rapier patch series as a git history: downloads rapier3d 0.35.0-glamx0.2 from crates.io,
# checks its SHA-256 against the crates.io index's checksum, commits it unpacked (less what
# pipesnake does not vendor) in a new repository DIR, then `git am`s every patch of
# vendor/rapier3d-patches/series onto it, one commit each. DIR's tree then equals
# vendor/rapier3d/ (checked). To carry the series to another rapier, rebase DIR's commits onto
# that version's source. Needs network and git. Not part of CI (tests/rapier_patches.rs is).
#   scripts/rapier_series.sh DIR
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
dir=${1:?usage: scripts/rapier_series.sh DIR (a directory that does not exist yet)}
[ -e "$dir" ] && { echo "rapier_series: $dir exists" >&2; exit 2; }
version=0.35.0-glamx0.2
sha=d9961dfc6cabf508c2db7bc7a73b9d82800de898ccaed0bbaab58290c9620fc0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
curl -sfL "https://static.crates.io/crates/rapier3d/rapier3d-$version.crate" -o "$tmp/rapier3d.crate" \
    || { echo "rapier_series: could not download rapier3d $version" >&2; exit 1; }
echo "$sha  $tmp/rapier3d.crate" | sha256sum -c --quiet - \
    || { echo "rapier_series: the download's SHA-256 is not crates.io's" >&2; exit 1; }
mkdir -p "$tmp/x"
tar xzf "$tmp/rapier3d.crate" -C "$tmp/x"
mkdir -p "$dir"
cp -r "$tmp/x/rapier3d-$version/." "$dir/"
cd "$dir"
rm -rf tests Cargo.lock Cargo.toml.orig .cargo_vcs_info.json
git init -q
git add -A
git -c user.name=pipesnake -c user.email=pipesnake@localhost commit -qm "rapier3d $version as published on crates.io"
while read -r patch; do
    case "$patch" in ''|'#'*) continue ;; esac
    git -c user.name=pipesnake -c user.email=pipesnake@localhost am -q "$root/vendor/rapier3d-patches/$patch"
done < "$root/vendor/rapier3d-patches/series"
diff -r --exclude=.git . "$root/vendor/rapier3d" >/dev/null \
    || { echo "rapier_series: $dir differs from vendor/rapier3d" >&2; exit 1; }
git log --oneline | cat
