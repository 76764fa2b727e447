//! The library's top-level modules import each other one way only: each
//! knows only what lies below it, so the layout reads as the data flow.
//!
//! The graph is read from the code itself: every `crate::name` path (and
//! every name in a `crate::{…}` group) in a module's files, outside comments
//! and outside its `#[cfg(test)]` part, is an edge from that module to
//! `name`. Tests may reach across (a test of the recorder may build a camera
//! model); the library may not. A cycle fails with the files that close it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// module -> imported module -> the files that import it.
type Graph = BTreeMap<String, BTreeMap<String, BTreeSet<PathBuf>>>;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file that the library compiles outside tests, without
/// line comments: everything before its first `#[cfg(test)]`.
fn library_code(text: &str) -> String {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    code.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

fn ident_at(s: &str) -> &str {
    let end = s.find(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).unwrap_or(s.len());
    &s[..end]
}

/// The top-level modules a piece of code names through `crate::`.
fn imported_modules(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (at, _) in code.match_indices("crate::") {
        let rest = &code[at + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a::X, b, c::{Y, Z}}`: the names at the group's top level.
            let mut depth = 0;
            let mut start = true;
            for (i, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if start && !c.is_whitespace() => {
                        start = false;
                        out.insert(ident_at(&group[i..]).to_string());
                    }
                    _ => {}
                }
            }
        } else {
            out.insert(ident_at(rest).to_string());
        }
    }
    out.retain(|m| !m.is_empty());
    out
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut g = Graph::new();
    for path in files {
        let rel = path.strip_prefix(&src).unwrap().to_path_buf();
        let first = rel.components().next().unwrap().as_os_str().to_string_lossy().to_string();
        if first == "bin" || first == "lib.rs" {
            continue; // the executables and the crate root sit above every module
        }
        let module = first.trim_end_matches(".rs").to_string();
        let code = library_code(&std::fs::read_to_string(&path).unwrap());
        let edges = g.entry(module.clone()).or_default();
        for m in imported_modules(&code) {
            if m != module {
                edges.entry(m).or_default().insert(Path::new("src").join(&rel));
            }
        }
    }
    g
}

/// A cycle through `from`, as the path of modules that closes it, if any.
fn cycle_from(g: &Graph, from: &str) -> Option<Vec<String>> {
    fn walk(g: &Graph, at: &str, goal: &str, path: &mut Vec<String>, seen: &mut BTreeSet<String>) -> bool {
        for next in g.get(at).into_iter().flat_map(|e| e.keys()) {
            if next == goal {
                path.push(next.clone());
                return true;
            }
            if seen.insert(next.clone()) {
                path.push(next.clone());
                if walk(g, next, goal, path, seen) {
                    return true;
                }
                path.pop();
            }
        }
        false
    }
    let mut path = vec![from.to_string()];
    walk(g, from, from, &mut path, &mut BTreeSet::new()).then_some(path)
}

#[test]
fn the_parser_sees_paths_and_groups() {
    let code = "use crate::camera::Frame;\nuse crate::{config::Config, vision::{A, B}, world};\nlet x = crate::live::due_at(y);";
    let got: Vec<String> = imported_modules(code).into_iter().collect();
    assert_eq!(got, ["camera", "config", "live", "vision", "world"]);
    let test_only =
        "use crate::a::X;\n// crate::b in a comment\n#[cfg(test)]\nmod tests { use crate::c::Y; }";
    let got: Vec<String> = imported_modules(&library_code(test_only)).into_iter().collect();
    assert_eq!(got, ["a"]);
}

#[test]
fn a_cycle_is_found_with_its_path() {
    let mut g = Graph::new();
    for (a, b) in [("camera", "calibration"), ("calibration", "vision"), ("vision", "camera")] {
        g.entry(a.into()).or_default().entry(b.into()).or_default();
    }
    assert_eq!(cycle_from(&g, "camera").unwrap(), ["camera", "calibration", "vision", "camera"]);
    g.get_mut("vision").unwrap().clear();
    assert_eq!(cycle_from(&g, "camera"), None);
}

#[test]
fn top_level_modules_import_one_way() {
    let g = graph();
    assert!(g.len() > 10, "read {} modules from src/: is this the crate's root?", g.len());
    let cycles: Vec<String> = g
        .keys()
        .filter_map(|m| cycle_from(&g, m))
        .map(|path| {
            let files: Vec<String> =
                path.windows(2).map(|w| format!("{} -> {} in {:?}", w[0], w[1], g[&w[0]][&w[1]])).collect();
            format!("{}\n    {}", path.join(" -> "), files.join("\n    "))
        })
        .collect();
    assert!(cycles.is_empty(), "modules that import each other in a circle:\n{}", cycles.join("\n"));
}
