//! The core's structure, checked: no circles between its modules.
//!
//! Cargo already refuses an import that runs up a layer (each layer is a
//! crate under `crates/core/`); inside a crate nothing does, so this test
//! reads every library file of the core's crates, resolves each path it
//! names (`crate::..`, `super::..`, `self::..`, in `use` trees and in
//! expressions; test modules and comments aside) to the module it reaches,
//! and fails on any circle among the modules of one level (siblings, each
//! with what is below it), naming it.
#![allow(clippy::disallowed_methods)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The core's crates: their `src` folders.
const CRATES: [&str; 6] = [
    "crates/core/recording/src",
    "crates/core/vision/src",
    "crates/core/detect/src",
    "crates/core/estimation/src",
    "crates/core/mapping/src",
    "crates/core/src",
];

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every `.rs` file under `dir`, with its module path (`a::b`; the root "").
fn modules(dir: &Path) -> BTreeMap<String, PathBuf> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeMap<String, PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("source folder").flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, root, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let relative = path.strip_prefix(root).expect("under root").with_extension("");
                let mut parts: Vec<String> =
                    relative.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
                if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
                    parts.pop();
                }
                out.insert(parts.join("::"), path);
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The text without comments and without `#[cfg(test)]` items (a test
/// module may use whatever it tests).
fn library_code(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        let trimmed = line.trim_start();
        if trimmed.starts_with("#[cfg(test)]") {
            // Skip the item after it: to its closing brace at the same depth,
            // or to its `;` (a `mod tests;`).
            let mut depth = 0i32;
            let mut opened = false;
            for next in lines.by_ref() {
                let code = next.split("//").next().unwrap_or("");
                depth += code.matches('{').count() as i32 - code.matches('}').count() as i32;
                opened |= code.contains('{');
                if (opened && depth <= 0) || (!opened && code.trim_end().ends_with(';')) {
                    break;
                }
            }
            continue;
        }
        out.push_str(line.split("//").next().unwrap_or(""));
        out.push('\n');
    }
    out
}

/// Every path the code names from `crate`, `super` or `self`, as segments
/// (use trees expanded: `use super::{a::B, c};` gives `super::a::B` and `super::c`).
fn named_paths(code: &str) -> Vec<Vec<String>> {
    fn expand(prefix: &[String], tree: &str, out: &mut Vec<Vec<String>>) {
        let tree = tree.trim();
        if let Some(open) = tree.find('{') {
            let head: Vec<String> =
                tree[..open].split("::").map(str::trim).filter(|s| !s.is_empty()).map(String::from).collect();
            let inner = &tree[open + 1..tree.rfind('}').unwrap_or(tree.len())];
            let mut prefix = prefix.to_vec();
            prefix.extend(head);
            let (mut depth, mut start) = (0, 0);
            for (i, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        expand(&prefix, &inner[start..i], out);
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            expand(&prefix, &inner[start..], out);
        } else if !tree.is_empty() {
            let mut path = prefix.to_vec();
            let tree = tree.split(" as ").next().unwrap_or(tree);
            path.extend(tree.split("::").map(str::trim).filter(|s| !s.is_empty()).map(String::from));
            out.push(path);
        }
    }
    let mut out = Vec::new();
    // `use` statements (with their trees).
    let mut rest = code;
    while let Some(at) = rest.find("use ") {
        let before = rest[..at].chars().last();
        let after = &rest[at + 4..];
        rest = after;
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let end = after.find(';').unwrap_or(after.len());
        let tree = after[..end].trim();
        if tree.starts_with("crate::") || tree.starts_with("super::") || tree.starts_with("self::") {
            expand(&[], tree, &mut out);
        }
    }
    // Paths in expressions and types.
    let bytes = code.as_bytes();
    for keyword in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(found) = code[from..].find(keyword) {
            let at = from + found;
            from = at + keyword.len();
            if at > 0 && (bytes[at - 1].is_ascii_alphanumeric() || bytes[at - 1] == b'_' || bytes[at - 1] == b':') {
                continue;
            }
            let tail: String =
                code[at..].chars().take_while(|c| c.is_alphanumeric() || *c == '_' || *c == ':').collect();
            if tail.ends_with("::") {
                continue; // the start of a use tree (`crate::{..}`), expanded above
            }
            out.push(tail.split("::").filter(|s| !s.is_empty()).map(String::from).collect());
        }
    }
    out
}

/// The module a path reaches from module `here`: its longest prefix that is a module.
fn resolve(here: &str, path: &[String], modules: &BTreeMap<String, PathBuf>) -> Option<String> {
    let mut base: Vec<String> = here.split("::").filter(|s| !s.is_empty()).map(String::from).collect();
    let mut segments = path.iter().peekable();
    match segments.peek().map(|s| s.as_str()) {
        Some("crate") => {
            base.clear();
            segments.next();
        }
        Some("self") => {
            segments.next();
        }
        Some("super") => {
            while segments.peek().map(|s| s.as_str()) == Some("super") {
                segments.next();
                base.pop()?;
            }
        }
        _ => return None,
    }
    let mut reached = base.join("::");
    let mut candidate = base;
    for segment in segments {
        candidate.push(segment.clone());
        let name = candidate.join("::");
        if modules.contains_key(&name) {
            reached = name;
        } else {
            break;
        }
    }
    Some(reached)
}

/// The uses between sibling modules, at every level: a use from a file in
/// module `p::a` (or below it) of module `p::b` (or below it) is the edge
/// `a -> b` among `p`'s children. A module's use of its own parent or child
/// is not counted: a `mod.rs` and its files are one concept's parts.
fn sibling_edges(uses: &BTreeMap<String, BTreeSet<String>>) -> BTreeMap<String, BTreeMap<String, BTreeSet<String>>> {
    let split = |m: &str| -> Vec<String> { m.split("::").filter(|s| !s.is_empty()).map(String::from).collect() };
    let mut levels: BTreeMap<String, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (from, targets) in uses {
        let f = split(from);
        for to in targets {
            let t = split(to);
            let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
            if common == f.len() || common == t.len() {
                continue; // one is the other's ancestor
            }
            levels
                .entry(f[..common].join("::"))
                .or_default()
                .entry(f[common].clone())
                .or_default()
                .insert(t[common].clone());
        }
    }
    levels
}

/// The circles of a graph: its strongly connected components of two nodes
/// or more (Tarjan's), each sorted.
fn circles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct Search<'g> {
        graph: &'g BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'g str, (usize, usize)>,
        stack: Vec<&'g str>,
        circles: Vec<Vec<String>>,
    }
    fn visit<'g>(s: &mut Search<'g>, v: &'g str) {
        let n = s.index.len();
        s.index.insert(v, (n, n));
        s.stack.push(v);
        for w in s.graph.get(v).into_iter().flatten() {
            let w = w.as_str();
            match s.index.get(w).copied() {
                None => {
                    visit(s, w);
                    let low = s.index[w].1.min(s.index[v].1);
                    s.index.get_mut(v).expect("visited").1 = low;
                }
                Some((i, _)) if s.stack.contains(&w) => {
                    let low = i.min(s.index[v].1);
                    s.index.get_mut(v).expect("visited").1 = low;
                }
                Some(_) => {}
            }
        }
        if s.index[v].0 == s.index[v].1 {
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                component.push(w.to_string());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.circles.push(component);
            }
        }
    }
    let mut search = Search { graph, index: BTreeMap::new(), stack: Vec::new(), circles: Vec::new() };
    for v in graph.keys() {
        if !search.index.contains_key(v.as_str()) {
            visit(&mut search, v);
        }
    }
    search.circles
}

/// Each module's uses of other modules (not itself) in its library code.
fn module_uses(modules: &BTreeMap<String, PathBuf>) -> BTreeMap<String, BTreeSet<String>> {
    let mut uses = BTreeMap::new();
    for (name, file) in modules {
        let code = library_code(&std::fs::read_to_string(file).expect("source file"));
        let targets: BTreeSet<String> =
            named_paths(&code).iter().filter_map(|p| resolve(name, p, modules)).filter(|t| t != name).collect();
        uses.insert(name.clone(), targets);
    }
    uses
}

#[test]
fn no_circles_between_the_cores_modules() {
    let mut found = 0;
    let mut problems = Vec::new();
    for dir in CRATES {
        let modules = modules(&workspace().join(dir));
        assert!(modules.len() > 1, "{dir}: no modules found");
        for (level, graph) in sibling_edges(&module_uses(&modules)) {
            found += graph.values().map(BTreeSet::len).sum::<usize>();
            for circle in circles(&graph) {
                let uses: Vec<String> = circle
                    .iter()
                    .map(|m| {
                        format!("{m} uses {:?}", graph[m].iter().filter(|t| circle.contains(t)).collect::<Vec<_>>())
                    })
                    .collect();
                problems.push(format!(
                    "{dir}, in `{}`: {}",
                    if level.is_empty() { "crate" } else { &level },
                    uses.join(", ")
                ));
            }
        }
    }
    assert!(problems.is_empty(), "modules in a circle:\n{}", problems.join("\n"));
    // The reader found the uses (a parser that sees none would pass vacuously).
    assert!(found > 50, "only {found} uses between sibling modules were found");
}

#[test]
fn the_circle_search_finds_a_circle_between_siblings() {
    // p::a and p::b use each other (b through a child of a); c uses both;
    // p's own file uses its children, and a child its parent: not circles.
    let modules: BTreeMap<String, PathBuf> = ["", "p", "p::a", "p::a::inner", "p::b", "p::c"]
        .iter()
        .map(|m| (m.to_string(), PathBuf::from(format!("{m}.rs"))))
        .collect();
    let code = [
        ("p", "use self::a::A; fn f() { super::g() }"),
        ("p::a", "use super::b::Thing;\n#[cfg(test)]\nmod tests {\n    use crate::p::c::X;\n}\n"),
        ("p::a::inner", "fn f() { super::super::p() }"),
        ("p::b", "pub struct Thing; // crate::p::c\nfn f() { crate::p::a::inner::g() }"),
        ("p::c", "use crate::{p::a::A, p::b::{B, C as D}};"),
    ];
    let uses: BTreeMap<String, BTreeSet<String>> = code
        .iter()
        .map(|(m, text)| {
            let targets = named_paths(&library_code(text))
                .iter()
                .filter_map(|p| resolve(m, p, &modules))
                .filter(|t| t != m)
                .collect();
            (m.to_string(), targets)
        })
        .collect();
    assert_eq!(uses["p::a"], BTreeSet::from(["p::b".to_string()]), "the test module's use of c is not a use");
    assert_eq!(uses["p::b"], BTreeSet::from(["p::a::inner".to_string()]), "the comment is not a use");
    assert_eq!(uses["p::c"], BTreeSet::from(["p::a".to_string(), "p::b".to_string()]));
    let levels = sibling_edges(&uses);
    assert_eq!(levels.keys().collect::<Vec<_>>(), ["p"], "a parent's use of its child and back are not sibling uses");
    assert_eq!(circles(&levels["p"]), vec![vec!["a".to_string(), "b".to_string()]]);
}
