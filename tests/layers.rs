//! Layers that only point down: no import cycle among the top-level modules of `src/`.
//!
//! The graph is read from the source text: a top-level module is `src/NAME.rs` or the folder
//! `src/NAME/` (lib.rs and main.rs are the roots, not modules), and it depends on every
//! top-level module it names as `crate::NAME` — in a `use crate::…` (brace groups included),
//! a `crate::NAME::…` path in code, or through one of lib.rs's flat re-exports
//! (`crate::Error` is `error`). Comments are not read (an intra-doc link is not an import).
//! Tests inside `src/` count: they compile with the crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Edges of cycles that other parts of issue 16 remove, each `(from, to)` with the part that
/// removes it. The test ignores these edges and fails on any other cycle, and also on an entry
/// here that no longer closes a cycle: delete it when its branch lands.
const KNOWN_CYCLE_EDGES: &[(&str, &str)] = &[];

/// Top-level module names: `src/NAME.rs` and `src/NAME/`, but not the roots.
fn modules(src: &Path) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for entry in std::fs::read_dir(src).expect("src/ is readable") {
        let path = entry.expect("src/ entry").path();
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default().to_string();
        if path.is_dir() || path.extension().is_some_and(|e| e == "rs") {
            names.insert(name);
        }
    }
    names.remove("lib");
    names.remove("main");
    names
}

/// Every `.rs` file of one top-level module.
fn files_of(src: &Path, module: &str) -> Vec<PathBuf> {
    let file = src.join(format!("{module}.rs"));
    let mut files = Vec::new();
    if file.is_file() {
        files.push(file);
    }
    let mut stack = vec![src.join(module)];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for entry in entries {
            let path = entry.expect("src/ entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files
}

/// The source without comments (`//…` to the end of the line, `/* … */`) and without the
/// contents of string literals (`"crate::x"` is text, not a path; a `//` inside a string does
/// not start a comment).
fn strip_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars().peekable();
    let mut prev = ' ';
    while let Some(c) = chars.next() {
        match (c, chars.peek()) {
            ('/', Some('/')) => {
                for c in chars.by_ref() {
                    if c == '\n' {
                        out.push('\n');
                        break;
                    }
                }
            }
            ('/', Some('*')) => {
                chars.next();
                let mut last = ' ';
                for c in chars.by_ref() {
                    if last == '*' && c == '/' {
                        break;
                    }
                    last = c;
                }
            }
            ('"', _) if prev != '\'' => {
                // Skip to the closing quote (escapes skipped in pairs).
                out.push_str("\"\"");
                while let Some(c) = chars.next() {
                    match c {
                        '\\' => {
                            chars.next();
                        }
                        '"' => break,
                        _ => {}
                    }
                }
            }
            _ => out.push(c),
        }
        prev = c;
    }
    out
}

/// The first path segment of every path that follows `crate::` in `code`: `crate::a::b` gives
/// `a`, `crate::{a, b::c, d::{e}}` gives `a`, `b` and `d`.
fn crate_roots(code: &str) -> Vec<String> {
    let mut roots = Vec::new();
    let ident = |s: &str| -> String { s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect() };
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `my_crate::`, not this crate
        }
        if let Some(group) = rest.strip_prefix('{') {
            let (mut depth, mut start) = (0usize, true);
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        start = true;
                        continue;
                    }
                    _ => {}
                }
                if start && depth == 0 && !c.is_whitespace() {
                    roots.push(ident(&group[k..]));
                    start = false;
                }
            }
        } else {
            roots.push(ident(rest));
        }
    }
    roots
}

/// lib.rs's flat re-exports: item name → the top-level module it comes from
/// (`pub use error::{Error, Result};` maps `Error` and `Result` to `error`).
fn reexports(lib: &str, modules: &BTreeSet<String>) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    let code = strip_comments(lib);
    for stmt in code.split(';') {
        let Some(path) = stmt.trim().strip_prefix("pub use ") else { continue };
        let path = path.trim().trim_start_matches("crate::");
        let Some((module, items)) = path.split_once("::") else { continue };
        if !modules.contains(module) {
            continue;
        }
        let items = items.trim().trim_start_matches('{').trim_end_matches('}');
        for item in items.split(',') {
            let item = item.trim();
            let name = item.rsplit_once(" as ").map_or(item, |(_, alias)| alias).trim();
            let name = name.rsplit("::").next().unwrap_or(name);
            if !name.is_empty() {
                map.insert(name.to_string(), module.to_string());
            }
        }
    }
    map
}

/// The import graph: module → the other top-level modules it names.
fn graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let modules = modules(src);
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("src/lib.rs");
    let aliases = reexports(&lib, &modules);
    let mut graph = BTreeMap::new();
    for m in &modules {
        let mut deps = BTreeSet::new();
        for file in files_of(src, m) {
            let text = std::fs::read_to_string(&file).expect("a source file");
            for root in crate_roots(&strip_comments(&text)) {
                let target = if modules.contains(&root) {
                    root
                } else if let Some(module) = aliases.get(&root) {
                    module.clone()
                } else {
                    panic!(
                        "{}: `crate::{root}` is neither a top-level module nor a re-export of lib.rs",
                        file.display()
                    )
                };
                if &target != m {
                    deps.insert(target);
                }
            }
        }
        graph.insert(m.clone(), deps);
    }
    graph
}

/// The strongly connected components with more than one module (Tarjan's algorithm).
fn cycles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct Tarjan<'a> {
        graph: &'a BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'a str, usize>,
        low: BTreeMap<&'a str, usize>,
        stack: Vec<&'a str>,
        on_stack: BTreeSet<&'a str>,
        out: Vec<Vec<String>>,
    }
    impl<'a> Tarjan<'a> {
        fn visit(&mut self, v: &'a str) {
            let i = self.index.len();
            self.index.insert(v, i);
            self.low.insert(v, i);
            self.stack.push(v);
            self.on_stack.insert(v);
            for w in &self.graph[v] {
                let w = w.as_str();
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let low = self.low[v].min(self.low[w]);
                    self.low.insert(v, low);
                } else if self.on_stack.contains(w) {
                    let low = self.low[v].min(self.index[w]);
                    self.low.insert(v, low);
                }
            }
            if self.low[v] == self.index[v] {
                let mut scc = Vec::new();
                while let Some(w) = self.stack.pop() {
                    self.on_stack.remove(w);
                    scc.push(w.to_string());
                    if w == v {
                        break;
                    }
                }
                if scc.len() > 1 {
                    scc.sort();
                    self.out.push(scc);
                }
            }
        }
    }
    let mut t = Tarjan {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in graph.keys() {
        if !t.index.contains_key(v.as_str()) {
            t.visit(v);
        }
    }
    t.out
}

/// One cycle through `start` inside `scc`, as a path `start → … → start` (shortest, by BFS).
fn cycle_path(graph: &BTreeMap<String, BTreeSet<String>>, scc: &[String], start: &str) -> String {
    let inside: BTreeSet<&str> = scc.iter().map(String::as_str).collect();
    let mut parent: BTreeMap<&str, &str> = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(v) = queue.pop_front() {
        for w in &graph[v] {
            let w = w.as_str();
            if w == start {
                let mut path = vec![start, v];
                let mut u = v;
                while u != start {
                    u = parent[u];
                    path.push(u);
                }
                path.reverse();
                return path.join(" → ");
            }
            if inside.contains(w) && !parent.contains_key(w) {
                parent.insert(w, v);
                queue.push_back(w);
            }
        }
    }
    unreachable!("{start} is in a strongly connected component")
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn without_known(graph: &BTreeMap<String, BTreeSet<String>>) -> BTreeMap<String, BTreeSet<String>> {
    let mut g = graph.clone();
    for (from, to) in KNOWN_CYCLE_EDGES {
        if let Some(deps) = g.get_mut(*from) {
            deps.remove(*to);
        }
    }
    g
}

/// No import cycle among the top-level modules of src/ apart from the edges of
/// `KNOWN_CYCLE_EDGES`; a cycle is reported with its path.
#[test]
fn top_level_modules_import_no_cycle() {
    let all = graph(&src());
    let count = |g: &BTreeMap<String, BTreeSet<String>>| cycles(g).iter().map(Vec::len).sum::<usize>();
    let g = without_known(&all);
    // `cargo test --test main layers:: -- --nocapture` shows the count.
    println!(
        "top-level modules: {}; in a cycle: {}; without the known exceptions: {}",
        all.len(),
        count(&all),
        count(&g)
    );
    let found: Vec<String> = cycles(&g)
        .iter()
        .map(|scc| format!("{} modules in a cycle, e.g. {}", scc.len(), cycle_path(&g, scc, &scc[0])))
        .collect();
    assert!(found.is_empty(), "import cycles among the top-level modules of src/:\n{}", found.join("\n"));
}

/// Every known exception still closes a cycle (otherwise its entry is stale: delete it), and
/// names an import that exists.
#[test]
fn every_known_cycle_edge_still_closes_a_cycle() {
    let g = graph(&src());
    let in_cycle: Vec<Vec<String>> = cycles(&g);
    for (from, to) in KNOWN_CYCLE_EDGES {
        assert!(
            g.get(*from).is_some_and(|d| d.contains(*to)),
            "KNOWN_CYCLE_EDGES: {from} no longer imports {to}: delete the entry"
        );
        assert!(
            in_cycle.iter().any(|scc| scc.iter().any(|m| m == from) && scc.iter().any(|m| m == to)),
            "KNOWN_CYCLE_EDGES: {from} → {to} is no longer part of a cycle: delete the entry"
        );
    }
}

/// The reader of the graph finds what it should: grouped imports, paths in code, lib.rs's
/// re-exports, and not comments or other crates.
#[test]
fn the_import_reader_sees_groups_paths_and_reexports_not_comments() {
    let code = strip_comments(
        "use crate::{a, b::c, d::{e, f}};\n// crate::x\nlet y = crate::g::h(\"// crate::z\"); /* crate::w */ other_crate::v;",
    );
    assert_eq!(crate_roots(&code), ["a", "b", "d", "g"]);
    let modules: BTreeSet<String> = ["error".to_string()].into();
    let map = reexports("pub use error::{Error, Result};", &modules);
    assert_eq!(map.get("Result").map(String::as_str), Some("error"));
    let g: BTreeMap<String, BTreeSet<String>> = [
        ("a".to_string(), ["b".to_string()].into()),
        ("b".to_string(), ["c".to_string()].into()),
        ("c".to_string(), ["a".to_string()].into()),
        ("d".to_string(), ["a".to_string()].into()),
    ]
    .into();
    let found = cycles(&g);
    assert_eq!(found, [["a", "b", "c"]]);
    assert_eq!(cycle_path(&g, &found[0], "a"), "a → b → c → a");
}
