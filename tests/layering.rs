//! The workspace's structure, checked from its sources.
//!
//! Between crates the compiler keeps the layers: a crate can name only the crates in its
//! Cargo.toml, and Cargo refuses a cycle. This test checks that the manifests keep the
//! intended order (bottom to top: model; detect; config; ipc; fleet; daemon and lab; web) and
//! that the crates below the fleet do not depend on Zenoh or plotters (the simulator and
//! detector daemons link neither; Zenoh only behind the daemon crate's `zenoh` feature).
//!
//! Inside every crate, and inside the `gearctl` tool, no two files may import each other
//! in a circle. A file's imports are read with `syn` (comments and strings do not count):
//! every `crate::`, `super::` and `self::` path and every path through a child module, in
//! its `use` items and its code, outside `#[cfg(test)]` items (unit tests may reach for
//! anything). Test-only files (`tests.rs`, `*_tests.rs`) are left out for the same reason.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use syn::visit::Visit;

type Module = Vec<String>;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A crate's layer, bottom to top.
fn rank(name: &str) -> Option<u32> {
    Some(match name {
        "gearwatch-model" => 0,
        "gearwatch-detect" => 1,
        "gearwatch-config" => 2,
        "gearwatch-ipc" => 3,
        "gearwatch-fleet" => 4,
        "gearwatch-daemon" | "gearwatch-lab" => 5,
        "gearwatch-web" => 6,
        _ => return None,
    })
}

fn manifest(p: &Path) -> toml::Table {
    std::fs::read_to_string(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .parse()
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Every member crate's manifest, by package name.
fn members() -> BTreeMap<String, toml::Table> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(root().join("crates")).unwrap() {
        let p = e.unwrap().path().join("Cargo.toml");
        let m = manifest(&p);
        let name = m["package"]["name"].as_str().unwrap().to_string();
        out.insert(name, m);
    }
    out
}

/// The non-optional normal dependencies of a manifest.
fn required_deps(m: &toml::Table) -> Vec<String> {
    let Some(deps) = m.get("dependencies").and_then(|d| d.as_table()) else {
        return Vec::new();
    };
    deps.iter()
        .filter(|(_, v)| !v.get("optional").and_then(|o| o.as_bool()).unwrap_or(false))
        .map(|(k, _)| k.clone())
        .collect()
}

#[test]
fn crates_depend_only_on_layers_below_and_daemons_link_no_zenoh_or_plotters() {
    let members = members();
    assert_eq!(members.len(), 8, "{:?}", members.keys().collect::<Vec<_>>());
    let mut violations = Vec::new();
    for (name, m) in &members {
        let r = rank(name).unwrap_or_else(|| panic!("{name}: no layer assigned in this test"));
        let all = m.get("dependencies").and_then(|d| d.as_table()).unwrap();
        for dep in all.keys().filter(|k| k.starts_with("gearwatch-")) {
            let dr = rank(dep).unwrap();
            if dr >= r {
                violations.push(format!("{name} (layer {r}) depends on {dep} (layer {dr})"));
            }
        }
        if r <= 3 || name == "gearwatch-daemon" {
            for dep in required_deps(m) {
                if ["zenoh", "plotters", "gearwatch-fleet", "gearwatch-lab"].contains(&dep.as_str())
                {
                    violations.push(format!("{name} requires {dep}"));
                }
            }
        }
        if r <= 1
            && required_deps(m)
                .iter()
                .any(|d| d == "clap" || d == "iceoryx2")
        {
            violations.push(format!("{name} uses clap or iceoryx2 (below the edge)"));
        }
    }
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

/// Every file of a crate whose root is `dir/<root_file>`, with its module path.
fn files(dir: &Path, module: &[String], root_file: &str, out: &mut Vec<(PathBuf, Module)>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().to_string();
        if p.is_dir() {
            if name == "bin" {
                continue;
            }
            let mut m = module.to_vec();
            m.push(name);
            files(&p, &m, "mod", out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            if name == "tests" || name.ends_with("_tests") {
                continue;
            }
            let mut m = module.to_vec();
            if name != root_file && name != "mod" {
                m.push(name);
            }
            out.push((p, m));
        }
    }
}

fn is_cfg_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("cfg")
            && a.parse_args::<syn::Meta>()
                .is_ok_and(|m| m.path().is_ident("test"))
    })
}

/// The paths a file names: each as its segments, from `use` trees and from code, with
/// the inline modules (`mod x { .. }`) it sits in, which `super` and `self` start from.
#[derive(Default)]
struct Paths {
    found: Vec<(Vec<String>, Vec<String>)>,
    inline: Vec<String>,
}

impl Paths {
    fn tree(&mut self, prefix: &mut Vec<String>, t: &syn::UseTree) {
        match t {
            syn::UseTree::Path(p) => {
                prefix.push(p.ident.to_string());
                self.tree(prefix, &p.tree);
                prefix.pop();
            }
            syn::UseTree::Name(n) => {
                let mut v = prefix.clone();
                if n.ident != "self" {
                    v.push(n.ident.to_string());
                }
                self.found.push((self.inline.clone(), v));
            }
            syn::UseTree::Rename(r) => {
                let mut v = prefix.clone();
                v.push(r.ident.to_string());
                self.found.push((self.inline.clone(), v));
            }
            syn::UseTree::Glob(_) => self.found.push((self.inline.clone(), prefix.clone())),
            syn::UseTree::Group(g) => {
                for t in &g.items {
                    self.tree(prefix, t);
                }
            }
        }
    }
}

macro_rules! skip_cfg_test {
    ($($method:ident: $ty:ty => $walk:ident;)*) => {
        $(fn $method(&mut self, i: &'ast $ty) {
            if !is_cfg_test(&i.attrs) {
                syn::visit::$walk(self, i);
            }
        })*
    };
}

impl<'ast> Visit<'ast> for Paths {
    fn visit_item_use(&mut self, i: &'ast syn::ItemUse) {
        if !is_cfg_test(&i.attrs) {
            self.tree(&mut Vec::new(), &i.tree);
        }
    }
    fn visit_path(&mut self, p: &'ast syn::Path) {
        let segments = p.segments.iter().map(|s| s.ident.to_string()).collect();
        self.found.push((self.inline.clone(), segments));
        syn::visit::visit_path(self, p);
    }
    /// `pub(super)`, `pub(in crate::x)`: who may see an item, not an import.
    fn visit_visibility(&mut self, _: &'ast syn::Visibility) {}
    fn visit_item_mod(&mut self, i: &'ast syn::ItemMod) {
        if !is_cfg_test(&i.attrs) {
            self.inline.push(i.ident.to_string());
            syn::visit::visit_item_mod(self, i);
            self.inline.pop();
        }
    }
    skip_cfg_test! {
        visit_item_fn: syn::ItemFn => visit_item_fn;
        visit_item_impl: syn::ItemImpl => visit_item_impl;
        visit_impl_item_fn: syn::ImplItemFn => visit_impl_item_fn;
        visit_item_struct: syn::ItemStruct => visit_item_struct;
        visit_item_enum: syn::ItemEnum => visit_item_enum;
        visit_item_const: syn::ItemConst => visit_item_const;
        visit_item_static: syn::ItemStatic => visit_item_static;
    }
}

/// The file modules a file imports (itself excluded).
fn imports(
    file: &Path,
    m: &Module,
    by_module: &BTreeMap<Module, PathBuf>,
) -> Result<BTreeSet<Module>, String> {
    let text = std::fs::read_to_string(file).unwrap();
    let ast = syn::parse_file(&text).map_err(|e| format!("{}: {e}", file.display()))?;
    let mut v = Paths::default();
    v.visit_file(&ast);
    let file_module = m.clone();
    let known_prefix = |p: &[String]| by_module.keys().any(|k| k.starts_with(p));
    let resolve = |path: &[String]| -> Option<Module> {
        (1..=path.len())
            .rev()
            .map(|n| path[..n].to_vec())
            .find(|m| by_module.contains_key(m))
    };
    let mut out = BTreeSet::new();
    for (inline, p) in v.found {
        // The module the path is written in: the file's, or an inline one inside it.
        let here: Module = m.iter().chain(&inline).cloned().collect();
        let m = &here;
        let Some(first) = p.first() else { continue };
        let full: Module = match first.as_str() {
            "crate" => p[1..].to_vec(),
            "self" => m.iter().chain(&p[1..]).cloned().collect(),
            "super" => {
                let ups = p.iter().take_while(|s| *s == "super").count();
                let base = &m[..m.len().saturating_sub(ups)];
                base.iter().chain(&p[ups..]).cloned().collect()
            }
            // A path through a child module: `child::Item`.
            _ => {
                let mut c = m.clone();
                c.push(first.clone());
                if p.len() < 2 || !known_prefix(&c) {
                    continue;
                }
                m.iter().chain(&p).cloned().collect()
            }
        };
        if let Some(f) = resolve(&full)
            && f != file_module
        {
            out.insert(f);
        }
    }
    Ok(out)
}

/// A circle in `edges`, if there is one (depth-first search with colours).
fn circle(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    fn visit(
        n: &Module,
        edges: &BTreeMap<Module, BTreeSet<Module>>,
        colour: &mut BTreeMap<Module, u8>,
        stack: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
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
            && let Some(c) = visit(n, edges, &mut colour, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

/// The import graph of the crate rooted at `dir/<root_file>.rs`.
fn graph(dir: &Path, root_file: &str) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut all = Vec::new();
    files(dir, &[], root_file, &mut all);
    let by_module: BTreeMap<Module, PathBuf> =
        all.iter().map(|(p, m)| (m.clone(), p.clone())).collect();
    all.iter()
        .map(|(p, m)| (m.clone(), imports(p, m, &by_module).unwrap()))
        .collect()
}

#[test]
fn no_two_files_of_a_crate_import_each_other_in_a_circle() {
    let mut roots: Vec<(PathBuf, &str)> = std::fs::read_dir(root().join("crates"))
        .unwrap()
        .map(|e| (e.unwrap().path().join("src"), "lib"))
        .collect();
    roots.push((root().join("tools/gearctl"), "main"));
    let (mut files, mut edges) = (0, 0);
    let mut circles = Vec::new();
    for (dir, root_file) in &roots {
        let g = graph(dir, root_file);
        files += g.len();
        edges += g.values().map(BTreeSet::len).sum::<usize>();
        if let Some(c) = circle(&g) {
            let names: Vec<String> = c
                .iter()
                .map(|m| {
                    if m.is_empty() {
                        root_file.to_string()
                    } else {
                        m.join("::")
                    }
                })
                .collect();
            circles.push(format!("{}: {}", dir.display(), names.join(" -> ")));
        }
    }
    assert!(
        circles.is_empty(),
        "circular imports:\n{}",
        circles.join("\n")
    );
    println!("{files} files, {edges} imports between them");
    assert!(files > 120, "only {files} files found");
    assert!(edges > 150, "only {edges} imports found");
}

/// The checker finds what it is meant to find: a circle through `super::` and a child
/// path, and none when the only link back is in a `#[cfg(test)]` module.
#[test]
fn the_checker_sees_a_circle_and_ignores_test_modules() {
    let dir = std::env::temp_dir().join(format!("gearwatch-layering-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\npub struct Top;\n").unwrap();
    std::fs::write(
        dir.join("a/mod.rs"),
        "mod b;\npub fn f() -> u32 { b::g() }\n#[cfg(test)]\nmod tests { use crate::Top; }\n",
    )
    .unwrap();
    std::fs::write(dir.join("a/b.rs"), "pub fn g() -> u32 { 1 }\n").unwrap();
    assert!(circle(&graph(&dir, "lib")).is_none());
    std::fs::write(
        dir.join("a/b.rs"),
        "// super::f in a comment does not count\npub fn g() -> u32 { let _ = super::f; 1 }\n",
    )
    .unwrap();
    let c = circle(&graph(&dir, "lib")).expect("a -> a::b -> a");
    assert_eq!(c.len(), 3, "{c:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
