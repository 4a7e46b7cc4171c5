//! The crates' module graphs (issue 32): no top-level module of a crate
//! imports one that imports it back, and `docs/architecture.md` names every
//! module and draws each graph as the code has it. The graph is read from
//! the sources: a module uses another when its code (tests apart) names
//! `crate::other`.
//!
//! When the doc and the code disagree, the failure prints the graph the
//! code has, in the doc's form, to paste in.

use crate::sources::{code, root, rust_files};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Graph = BTreeMap<String, BTreeSet<String>>;

/// The project's crates whose graphs the doc draws: (the doc's name, the
/// source folder).
const CRATES: [(&str, &str); 6] = [
    ("vesselsim-core", "server/core/src"),
    ("vesselsim-io", "server/io/src"),
    ("vesselsim", "server/src"),
    ("vesselsim-daemon", "server/daemon/src"),
    ("vesselsim-clients", "clients/src"),
    ("vesselsim-proto", "proto/src"),
];

/// The names that follow `crate::` in `code`, one brace group deep.
fn named(code: &str) -> BTreeSet<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let inner = group.split('}').next().unwrap_or("");
            out.extend(inner.split(',').map(|s| ident(s.trim())));
        } else {
            out.insert(ident(rest));
        }
    }
    out
}

/// Each top-level module of the crate in `src` and the modules it uses.
fn graph(src: &str) -> Graph {
    let dir = root().join(src);
    let mut files = Vec::new();
    rust_files(&dir, &mut files);
    let module_of = |p: &Path| -> Option<String> {
        let rel = p.strip_prefix(&dir).unwrap();
        let first = rel.components().next()?.as_os_str().to_str()?;
        let name = first.trim_end_matches(".rs").to_string();
        (!["lib", "main", "bin"].contains(&name.as_str())).then_some(name)
    };
    let mut g = Graph::new();
    for f in &files {
        if let Some(m) = module_of(f) {
            g.entry(m).or_default();
        }
    }
    let modules: BTreeSet<String> = g.keys().cloned().collect();
    for f in &files {
        let Some(m) = module_of(f) else { continue };
        let uses = named(&code(&std::fs::read_to_string(f).unwrap()));
        let entry = g.get_mut(&m).unwrap();
        entry.extend(uses.into_iter().filter(|u| *u != m && modules.contains(u)));
    }
    g
}

/// A circle of `g`, if it has one.
fn circle(g: &Graph) -> Option<Vec<String>> {
    fn visit(
        g: &Graph,
        m: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|p| p == m) {
            let mut c = path[at..].to_vec();
            c.push(m.to_string());
            return Some(c);
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for next in &g[m] {
            if let Some(c) = visit(g, next, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    g.keys()
        .find_map(|m| visit(g, m, &mut Vec::new(), &mut done))
}

/// The graph as the doc draws it: one Mermaid edge per line.
fn mermaid(g: &Graph) -> String {
    let mut s = String::from("```mermaid\nflowchart LR\n");
    for (m, uses) in g {
        if uses.is_empty() {
            s += &format!("  {m}\n");
        }
        for u in uses {
            s += &format!("  {m} --> {u}\n");
        }
    }
    s + "```"
}

/// The section of the doc after the heading that names `krate`, up to
/// the next heading of its level.
fn section<'a>(doc: &'a str, krate: &str) -> &'a str {
    let head = format!("## `{krate}`");
    let start = doc
        .find(&head)
        .unwrap_or_else(|| panic!("docs/architecture.md has no section {head:?}"));
    let body = &doc[start + head.len()..];
    &body[..body.find("\n## ").unwrap_or(body.len())]
}

#[test]
fn no_crate_has_an_import_circle() {
    for (krate, src) in CRATES {
        let g = graph(src);
        assert!(g.len() > 1, "{src}: no modules found");
        if let Some(c) = circle(&g) {
            panic!("{krate} ({src}): an import circle: {}", c.join(" → "));
        }
    }
}

#[test]
fn the_architecture_doc_names_every_module_and_draws_each_graph_as_it_is() {
    let doc = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    for (krate, src) in CRATES {
        let g = graph(src);
        let s = section(&doc, krate);
        let unnamed: Vec<&String> = g
            .keys()
            .filter(|m| !s.contains(&format!("| `{m}` |")))
            .collect();
        assert!(
            unnamed.is_empty(),
            "docs/architecture.md, section {krate}: no table row for {unnamed:?}"
        );
        let drawn = mermaid(&g);
        assert!(
            s.contains(&drawn),
            "docs/architecture.md, section {krate}: the graph is not the code's; it is\n\n{drawn}\n"
        );
    }
}

#[test]
fn the_reader_finds_uses_in_paths_and_groups_and_ignores_tests_and_comments() {
    let c = code(
        "use crate::a::X;\nuse crate::{b, c::Y};\n// crate::d\nfn f() { crate::e::g(); }\n#[cfg(test)]\nmod tests { use crate::h; }\n",
    );
    let got: Vec<String> = named(&c).into_iter().collect();
    assert_eq!(got, ["a", "b", "c", "e"]);
    let mut g = Graph::new();
    g.insert("a".into(), ["b".to_string()].into());
    g.insert("b".into(), ["c".to_string()].into());
    g.insert("c".into(), BTreeSet::new());
    assert_eq!(circle(&g), None);
    g.get_mut("c").unwrap().insert("a".into());
    assert_eq!(circle(&g).unwrap().len(), 4, "a → b → c → a");
}
