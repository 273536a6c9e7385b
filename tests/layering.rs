//! The library's structure, checked from its sources: no circular import between files,
//! and no layer importing one above it. The order, bottom to top: `quad`, `simd`, `num`; `gear`
//! and `signal`; `rotor`; `detect`; `config` and `cli` (mapping files and flags onto the
//! layers' own types); `ipc`; `scenario`, `bench` and `evaluate`; `daemon` and `report`. A file's imports are its `crate::`
//! and `super::` paths outside comments and its `#[cfg(test)]` module (unit tests may
//! reach for anything).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rank(top: &str) -> Option<u32> {
    Some(match top {
        "quad" | "simd" | "num" => 0,
        "gear" | "signal" => 1,
        "rotor" => 2,
        "detect" => 3,
        "config" | "cli" => 4,
        "ipc" => 5,
        "scenario" | "bench" | "evaluate" | "fleet" => 6,
        "daemon" | "report" => 7,
        _ => return None,
    })
}

/// Every library file (binaries excluded) with its module path, e.g. ["rotor", "sim"].
fn files(dir: &Path, module: &[String], out: &mut Vec<(PathBuf, Vec<String>)>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        if p.is_dir() {
            if name == "bin" {
                continue;
            }
            let mut m = module.to_vec();
            m.push(name);
            files(&p, &m, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            let mut m = module.to_vec();
            if name != "mod" && name != "lib" {
                m.push(name);
            }
            out.push((p, m));
        }
    }
}

/// The code of a file without comments and without its unit-test module.
fn code(p: &Path) -> String {
    let text = std::fs::read_to_string(p).unwrap();
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") {
            break;
        }
        if t.starts_with("//") {
            continue;
        }
        out.push_str(line.split("//").next().unwrap_or(""));
        out.push('\n');
    }
    out
}

/// The first path segments after `prefix` (`crate::` or `super::`), braces expanded one
/// level: `super::{a::X, b}` gives a and b.
fn targets(code: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let ident = |s: &str| -> Vec<String> {
        s.split("::")
            .map(|x| {
                x.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect::<String>()
            })
            .take_while(|x| !x.is_empty())
            .collect()
    };
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().last();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        if let Some(inner) = rest.strip_prefix('{') {
            let end = inner.find('}').unwrap_or(inner.len());
            for item in inner[..end].split(',') {
                let path = ident(item.trim());
                if !path.is_empty() {
                    out.push(path);
                }
            }
        } else {
            let path = ident(rest);
            if !path.is_empty() {
                out.push(path);
            }
        }
    }
    out
}

#[test]
fn no_circular_imports_and_no_layer_imports_one_above_it() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut all = Vec::new();
    files(&root, &[], &mut all);
    let by_module: BTreeMap<Vec<String>, PathBuf> =
        all.iter().map(|(p, m)| (m.clone(), p.clone())).collect();
    // The file a module path lands in: the longest prefix that is a file.
    let resolve = |path: &[String]| -> Option<Vec<String>> {
        (1..=path.len())
            .rev()
            .map(|n| path[..n].to_vec())
            .find(|m| by_module.contains_key(m))
    };
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    let mut violations = Vec::new();
    for (p, m) in &all {
        let c = code(p);
        let is_mod_file = p
            .file_name()
            .is_some_and(|n| n == "mod.rs" || n == "lib.rs");
        let mut deps = BTreeSet::new();
        for t in targets(&c, "crate::") {
            if let Some(f) = resolve(&t) {
                deps.insert(f);
            }
        }
        for t in targets(&c, "super::") {
            // `super` of a/b.rs is a; of a/b/mod.rs it is a as well.
            let parent: Vec<String> = if is_mod_file || m.len() <= 1 {
                m[..m.len().saturating_sub(1)].to_vec()
            } else {
                m[..m.len() - 1].to_vec()
            };
            let mut full = parent;
            full.extend(t);
            if let Some(f) = resolve(&full) {
                deps.insert(f);
            }
        }
        if is_mod_file {
            // `pub use child::X` in a mod.rs is an import of the child.
            for line in c.lines().filter(|l| l.trim_start().starts_with("pub use ")) {
                let rest = line.trim_start().trim_start_matches("pub use ");
                if rest.starts_with("crate::") || rest.starts_with("super::") {
                    continue;
                }
                let mut full = m.clone();
                full.extend(
                    targets(&format!(" x::{rest}"), "x::")
                        .into_iter()
                        .flatten()
                        .take(1),
                );
                if let Some(f) = resolve(&full) {
                    deps.insert(f);
                }
            }
        }
        deps.remove(m);
        let top = m.first().cloned().unwrap_or_default();
        if let Some(r) = rank(&top) {
            for d in &deps {
                let dtop = d.first().cloned().unwrap_or_default();
                if let Some(dr) = rank(&dtop)
                    && dr > r
                {
                    violations.push(format!(
                        "{} imports {} (a layer above it)",
                        p.display(),
                        d.join("::")
                    ));
                }
            }
            if r <= 2 && c.contains("clap::") {
                violations.push(format!("{} uses clap (below the edge)", p.display()));
            }
        }
        edges.insert(m.clone(), deps);
    }
    assert!(
        violations.is_empty(),
        "layering:\n{}",
        violations.join("\n")
    );
    // Cycles: depth-first search with colours.
    fn visit(
        n: &Vec<String>,
        edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        colour: &mut BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        colour.insert(n.clone(), 1);
        stack.push(n.clone());
        for d in edges.get(n).into_iter().flatten() {
            match colour.get(d).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|x| x == d).unwrap();
                    let mut cyc = stack[i..].to_vec();
                    cyc.push(d.clone());
                    return Some(cyc);
                }
                0 => {
                    if let Some(c) = visit(d, edges, colour, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        colour.insert(n.clone(), 2);
        None
    }
    let mut colour = BTreeMap::new();
    for n in edges.keys() {
        if colour.get(n).copied().unwrap_or(0) == 0
            && let Some(c) = visit(n, &edges, &mut colour, &mut Vec::new())
        {
            let names: Vec<String> = c.iter().map(|m| m.join("::")).collect();
            panic!("circular import: {}", names.join(" -> "));
        }
    }
    assert!(edges.len() > 40, "only {} files found", edges.len());
}
