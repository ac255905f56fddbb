//! The library's modules form layers (ARCHITECTURE.md), and every `crate::` path in a
//! module, its tests included, points to its own module or to a lower layer. So no two
//! modules import each other, and a reader can take the layers bottom up. Inside
//! `integrator/` the files are ordered the same way.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Each top-level module of `src/` and its layer, lowest first.
const LAYERS: &[(&str, u32)] = &[
    ("error", 0),
    ("stats", 0),
    ("sampling", 1),
    ("sampler", 1),
    ("bsdf", 2),
    ("scene", 3),
    ("accel", 4),
    ("shading", 5),
    ("lights", 6),
    ("camera", 6),
    ("environment", 5),
    ("integrator", 7),
    ("film", 8),
    ("render", 9),
    ("bench", 10),
    ("info", 10),
    ("parts", 10),
];

/// The files of `integrator/`, lowest first: each uses only those before it (and the
/// module's own `mod.rs`).
const INTEGRATOR: &[&str] = &["media", "vertex", "walk", "mis", "pool", "auto", "bdpt"];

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

/// The first path segment of every `prefix` path in `text`: `crate::a::b` and
/// `crate::{a::b, c}` give `a` (and `c`).
fn uses(text: &str, prefix: &str) -> BTreeSet<String> {
    let ident = |s: &str| {
        s.trim_start()
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect::<String>()
    };
    let mut found = BTreeSet::new();
    for (i, _) in text.match_indices(prefix) {
        let rest = &text[i + prefix.len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            found.extend(group.split(',').map(ident).filter(|s| !s.is_empty()));
        } else {
            found.insert(ident(rest));
        }
    }
    found
}

#[test]
fn every_import_points_down_the_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let layer = |m: &str| LAYERS.iter().find(|(n, _)| *n == m).map(|(_, l)| *l);
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut checked = 0;
    let mut wrong = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = top.trim_end_matches(".rs");
        // The binary and the crate root sit above every layer.
        if ["main", "lib", "cli"].contains(&top) {
            continue;
        }
        let own = layer(top).unwrap_or_else(|| panic!("src/{top}: not in LAYERS"));
        let text = std::fs::read_to_string(f).unwrap();
        for m in uses(&text, "crate::") {
            let theirs =
                layer(&m).unwrap_or_else(|| panic!("{}: crate::{m} not in LAYERS", rel.display()));
            checked += 1;
            if m != top && theirs >= own {
                wrong.push(format!("{} uses crate::{m}", rel.display()));
            }
        }
        if top == "integrator" {
            let name = rel.file_stem().unwrap().to_string_lossy();
            if let Some(k) = INTEGRATOR.iter().position(|n| *n == name) {
                let mut used = uses(&text, "super::");
                used.extend(uses(&text, "crate::integrator::"));
                for u in used {
                    if let Some(j) = INTEGRATOR.iter().position(|n| *n == u) {
                        if j >= k {
                            wrong.push(format!("{} uses integrator::{u}", rel.display()));
                        }
                    }
                }
            }
        }
    }
    assert!(checked > 50, "only {checked} imports found");
    assert!(
        wrong.is_empty(),
        "imports that point up or sideways:\n{}",
        wrong.join("\n")
    );
}
