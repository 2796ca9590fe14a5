//! The crate's layering, checked from its source: every top-level module (a file or folder
//! directly under src/) refers only to modules of its own or a lower layer, and the module graph
//! has no cycle.
//!
//! A reference is a `crate::NAME` path (in code, or as an intra-doc link, which rustdoc
//! resolves; a path merely quoted in prose is not one), a name in a `use crate::{...}` group, or
//! a `super::` chain that climbs to the crate root. Plain comments and string literals are not
//! references. A new top-level module fails this test until it is given a layer in [`LAYERS`].

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Layer of every top-level module: a module may use its own layer and the layers below it.
const LAYERS: &[(&str, u8)] = &[
    ("cli", 4),
    ("commands", 3),
    // Services.
    ("jobs", 2),
    ("backend", 2),
    ("sweep", 2),
    ("detect", 2),
    ("report", 2),
    ("reproduce", 2),
    ("export", 2),
    ("bench", 2),
    // Core.
    ("scenario", 1),
    ("model", 1),
    ("track", 1),
    ("engine", 1),
    ("gpu", 1),
    ("runs_csv", 1),
    ("paper", 1),
    ("findings", 1),
    ("remedy", 1),
    ("files", 1),
];

/// Crate-root files: they assemble the layers and belong to none.
const ROOT_FILES: &[&str] = &["lib.rs", "main.rs"];

/// One reference from a module to another top-level module.
#[derive(Debug, Clone)]
struct Ref {
    /// `file:line`, relative to the crate root.
    at: String,
    doc: bool,
}

/// Module → the other top-level modules it refers to, with every place it does.
type Graph = BTreeMap<String, BTreeMap<String, Vec<Ref>>>;

#[test]
fn modules_use_only_their_own_or_lower_layers_and_form_no_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let layer: BTreeMap<&str, u8> = LAYERS.iter().copied().collect();

    let found = top_level_modules(&src);
    let known: BTreeSet<String> = layer.keys().map(|s| s.to_string()).collect();
    assert_eq!(
        found, known,
        "the top-level modules under src/ and the layer table differ: give a new module a layer \
         in LAYERS (tests/it/layers.rs), or drop a removed one"
    );

    let graph = graph(root, &src, &known);
    let shown = show(&graph, &layer);

    let mut upward = Vec::new();
    for (from, edges) in &graph {
        for (to, refs) in edges {
            if layer[to.as_str()] > layer[from.as_str()] {
                for r in refs {
                    upward.push(format!(
                        "  {from} (layer {}) → {to} (layer {}) at {}{}",
                        layer[from.as_str()],
                        layer[to.as_str()],
                        r.at,
                        if r.doc { " (doc link)" } else { "" }
                    ));
                }
            }
        }
    }
    let mut problems = String::new();
    if !upward.is_empty() {
        writeln!(
            problems,
            "references to a higher layer:\n{}",
            upward.join("\n")
        )
        .unwrap();
    }
    if let Some(cycle) = find_cycle(&graph) {
        writeln!(problems, "a cycle: {}", cycle.join(" → ")).unwrap();
        for pair in cycle.windows(2) {
            let r = &graph[&pair[0]][&pair[1]][0];
            writeln!(problems, "  {} → {} (first at {})", pair[0], pair[1], r.at).unwrap();
        }
    }
    assert!(problems.is_empty(), "{problems}\nmodule graph:\n{shown}");
}

/// Modules a report may not use: the reports render typed findings and compute nothing, so
/// they never reach an engine, the GPU, a job builder, a sweep or a service that runs one.
const REPORT_MAY_NOT_USE: &[&str] = &[
    "engine",
    "gpu",
    "jobs",
    "sweep",
    "backend",
    "bench",
    "reproduce",
];

#[test]
fn reports_render_findings_and_reach_no_engine_job_or_sweep() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let known: BTreeSet<String> = LAYERS.iter().map(|(m, _)| m.to_string()).collect();
    let graph = graph(root, &src, &known);
    let mut found = Vec::new();
    for banned in REPORT_MAY_NOT_USE {
        assert!(
            known.contains(*banned),
            "{banned} is not a top-level module"
        );
        for r in graph["report"].get(*banned).into_iter().flatten() {
            found.push(format!("  report → {banned} at {}", r.at));
        }
    }
    assert!(
        found.is_empty(),
        "src/report/ must only render findings; it refers to:\n{}",
        found.join("\n")
    );
}

/// Files of src/ as modules: `a/b.rs` and `a/b/mod.rs` are `a::b` (the crate root files left
/// out).
fn file_modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut out = BTreeMap::new();
    for file in files {
        let rel = file.strip_prefix(src).unwrap();
        let mut parts: Vec<String> = rel
            .iter()
            .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
            .collect();
        if parts.last().is_some_and(|p| p == "mod") {
            parts.pop();
        }
        if parts.len() == 1 && ROOT_FILES.contains(&format!("{}.rs", parts[0]).as_str()) {
            continue;
        }
        out.insert(parts.join("::"), file);
    }
    out
}

/// The module paths a file's code names (`crate::`, `super::` and `self::` paths and the heads
/// of their `{…}` groups), resolved to absolute paths; doc comments and inline modules (the
/// test modules) left out. `module` is the file's module path. A path through a name a `use`
/// brought in (`use crate::detect;` then `detect::findings::…`) counts as the named module's.
fn file_paths(text: &str, module: &[String]) -> Vec<(Vec<String>, usize)> {
    let (code, _) = split_code_and_docs(text);
    let inline = inline_depths(&code);
    let line_of = |pos: usize| 1 + code[..pos].iter().filter(|&&c| c == b'\n').count();
    let mut out = Vec::new();
    let mut i = 0;
    while i < code.len() {
        if !is_ident(code[i]) || (i > 0 && (is_ident(code[i - 1]) || code[i - 1] == b':')) {
            i += 1;
            continue;
        }
        let start = i;
        let id = ident_at(&code, i);
        i += id.len();
        let mut base: Vec<String> = match id {
            "crate" => Vec::new(),
            "self" => module.to_vec(),
            "super" => module[..module.len().saturating_sub(1)].to_vec(),
            _ => continue,
        };
        if inline[start] > 0 || !code[i..].starts_with(b"::") {
            continue;
        }
        let mut j = i;
        while code[j..].starts_with(b"::") {
            j = skip_space(&code, j + 2);
            if code.get(j) == Some(&b'{') {
                for head in group_heads(&code, j) {
                    let mut p = base.clone();
                    p.push(head);
                    out.push((p, line_of(start)));
                }
                break;
            }
            if j >= code.len() || !is_ident(code[j]) {
                break;
            }
            let next = ident_at(&code, j);
            j += next.len();
            if next == "super" {
                base.pop();
            } else {
                base.push(next.to_string());
            }
            if !code[j..].starts_with(b"::") {
                out.push((base.clone(), line_of(start)));
            }
        }
        i = j.max(i);
    }
    out
}

#[test]
fn the_files_of_src_import_one_another_without_a_cycle() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let src = root.join("src");
    let files = file_modules(&src);
    let mut graph: Graph = files.keys().map(|m| (m.clone(), BTreeMap::new())).collect();
    for (module, file) in &files {
        let own: Vec<String> = module.split("::").map(String::from).collect();
        let text = std::fs::read_to_string(file).expect("a readable source file");
        for (path, line) in file_paths(&text, &own) {
            // The longest prefix of the path that is a file.
            let Some(target) = (1..=path.len())
                .rev()
                .map(|k| path[..k].join("::"))
                .find(|m| files.contains_key(m))
            else {
                continue;
            };
            // A file may use its own module's ancestors and descendants (a parent declares and
            // re-exports its children; a child uses its parent's items).
            let related = |a: &str, b: &str| a == b || a.starts_with(&format!("{b}::"));
            if related(&target, module) || related(module, &target) {
                continue;
            }
            let shown = file.strip_prefix(root).unwrap().display().to_string();
            graph
                .get_mut(module)
                .unwrap()
                .entry(target)
                .or_default()
                .push(Ref {
                    at: format!("{shown}:{line}"),
                    doc: false,
                });
        }
    }
    if let Some(cycle) = find_cycle(&graph) {
        let mut msg = format!(
            "files import one another in a cycle: {}\n",
            cycle.join(" → ")
        );
        for pair in cycle.windows(2) {
            let r = &graph[&pair[0]][&pair[1]][0];
            writeln!(msg, "  {} → {} (first at {})", pair[0], pair[1], r.at).unwrap();
        }
        panic!("{msg}");
    }
    // The scanner sees the edges it must: a known one of each kind.
    let has = |from: &str, to: &str| graph[from].contains_key(to);
    assert!(has("report::realism", "report::text"), "a super:: group");
    assert!(has("report::study", "detect::findings"), "a crate:: path");
    assert!(
        has("engine::input", "engine::eccentricity"),
        "a super:: path"
    );
}

#[test]
fn the_scanner_reads_paths_groups_supers_and_skips_comments_and_strings() {
    let text = r####"
//! Links [`crate::doc_target`] and [text](crate::doc_paren); mentions `crate::prose`.
use crate::{alpha, beta::{gamma, delta}, epsilon::Zeta};
use crate::eta::Theta;
// crate::in_comment
/* crate::in_block /* nested crate::deeper */ */
const S: &str = "crate::in_string {";
const R: &str = r#"crate::in_raw " {"#;
const C: char = '{';
fn f<'a>(x: &'a str) -> &'a str { super::up_one::g(); x }
mod inner {
    fn h() { super::super::iota::k(); super::stays::m(); }
}
"####;
    let names: Vec<(String, bool)> = references(text, 1)
        .into_iter()
        .map(|(name, _, doc)| (name, doc))
        .collect();
    let want = [
        ("doc_target", true),
        ("doc_paren", true),
        ("alpha", false),
        ("beta", false),
        ("epsilon", false),
        ("eta", false),
        ("up_one", false),
        ("iota", false),
    ];
    let want: Vec<(String, bool)> = want.iter().map(|&(n, d)| (n.to_string(), d)).collect();
    assert_eq!(names, want);
}

/// The files and folders directly under src/, as module names (crate-root files left out).
fn top_level_modules(src: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for entry in std::fs::read_dir(src).expect("src/ is readable") {
        let path = entry.expect("a directory entry").path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.is_dir() {
            out.insert(name);
        } else if let Some(stem) = name.strip_suffix(".rs") {
            if !ROOT_FILES.contains(&name.as_str()) {
                out.insert(stem.to_string());
            }
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("a readable folder")
        .map(|e| e.expect("a directory entry").path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

fn graph(root: &Path, src: &Path, known: &BTreeSet<String>) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut graph: Graph = known.iter().map(|m| (m.clone(), BTreeMap::new())).collect();
    for file in files {
        let rel = file.strip_prefix(src).unwrap();
        let parts: Vec<String> = rel
            .iter()
            .map(|p| p.to_string_lossy().to_string())
            .collect();
        if parts.len() == 1 && ROOT_FILES.contains(&parts[0].as_str()) {
            continue;
        }
        let module = parts[0].trim_end_matches(".rs").to_string();
        // Module depth below the crate root: src/a.rs and src/a/mod.rs are 1, src/a/b.rs is 2.
        let last = parts.last().unwrap();
        let depth = if last == "mod.rs" {
            parts.len() - 1
        } else {
            parts.len()
        };
        let text = std::fs::read_to_string(&file).expect("a readable source file");
        let shown = file.strip_prefix(root).unwrap().display().to_string();
        for (target, line, doc) in references(&text, depth) {
            if target == module || !known.contains(&target) {
                continue;
            }
            graph
                .get_mut(&module)
                .unwrap()
                .entry(target)
                .or_default()
                .push(Ref {
                    at: format!("{shown}:{line}"),
                    doc,
                });
        }
    }
    graph
}

/// The module graph, one module a line, by layer, with each edge's reference count.
fn show(graph: &Graph, layer: &BTreeMap<&str, u8>) -> String {
    let mut mods: Vec<&String> = graph.keys().collect();
    mods.sort_by_key(|m| (std::cmp::Reverse(layer[m.as_str()]), m.as_str()));
    let mut out = String::new();
    for m in mods {
        let edges: Vec<String> = graph[m]
            .iter()
            .map(|(to, refs)| {
                if refs.iter().all(|r| r.doc) {
                    format!("{to} (doc only)")
                } else {
                    to.clone()
                }
            })
            .collect();
        writeln!(
            out,
            "  [{}] {m} → {}",
            layer[m.as_str()],
            if edges.is_empty() {
                "-".to_string()
            } else {
                edges.join(", ")
            }
        )
        .unwrap();
    }
    out
}

/// A cycle as its modules, first repeated at the end; `None` if the graph is acyclic.
fn find_cycle(graph: &Graph) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    fn visit(
        m: &str,
        graph: &Graph,
        mark: &mut BTreeMap<String, Mark>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        mark.insert(m.to_string(), Mark::Open);
        path.push(m.to_string());
        for to in graph[m].keys() {
            match mark[to] {
                Mark::Open => {
                    let start = path.iter().position(|p| p == to).unwrap();
                    let mut cycle = path[start..].to_vec();
                    cycle.push(to.clone());
                    return Some(cycle);
                }
                Mark::New => {
                    if let Some(c) = visit(to, graph, mark, path) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        path.pop();
        mark.insert(m.to_string(), Mark::Done);
        None
    }
    let mut mark: BTreeMap<String, Mark> = graph.keys().map(|m| (m.clone(), Mark::New)).collect();
    for m in graph.keys() {
        if mark[m] == Mark::New {
            if let Some(c) = visit(m, graph, &mut mark, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

/// Text of a source file split into code (comments and literals blanked, so braces balance)
/// and doc-comment text, both keeping their byte positions and newlines.
fn split_code_and_docs(text: &str) -> (Vec<u8>, Vec<u8>) {
    let b = text.as_bytes();
    let blank = |c: u8| if c == b'\n' { b'\n' } else { b' ' };
    let mut code = b.to_vec();
    let mut docs: Vec<u8> = b.iter().map(|&c| blank(c)).collect();
    let mut i = 0;
    while i < b.len() {
        let rest = &b[i..];
        if rest.starts_with(b"//") {
            let end = rest
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len(), |p| i + p);
            let is_doc =
                rest.starts_with(b"///") && !rest.starts_with(b"////") || rest.starts_with(b"//!");
            for k in i..end {
                if is_doc {
                    docs[k] = b[k];
                }
                code[k] = b' ';
            }
            i = end;
        } else if rest.starts_with(b"/*") {
            let mut depth = 0;
            let mut k = i;
            while k < b.len() {
                if b[k..].starts_with(b"/*") {
                    depth += 1;
                    code[k] = b' ';
                    code[k + 1] = b' ';
                    k += 2;
                } else if b[k..].starts_with(b"*/") {
                    depth -= 1;
                    code[k] = b' ';
                    code[k + 1] = b' ';
                    k += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    code[k] = blank(b[k]);
                    k += 1;
                }
            }
            i = k;
        } else if let Some(end) = raw_string_end(b, i) {
            for k in i..end {
                code[k] = blank(b[k]);
            }
            i = end;
        } else if b[i] == b'"' {
            let mut k = i + 1;
            while k < b.len() && b[k] != b'"' {
                k += if b[k] == b'\\' { 2 } else { 1 };
            }
            let end = (k + 1).min(b.len());
            for k in i..end {
                code[k] = blank(b[k]);
            }
            i = end;
        } else if b[i] == b'\'' {
            // A char literal ('x', '\n', '\u{..}', or a multi-byte char); else a lifetime.
            let end = if rest.get(1) == Some(&b'\\') {
                rest.iter()
                    .skip(2)
                    .position(|&c| c == b'\'')
                    .map(|p| i + 2 + p + 1)
            } else {
                let ch = text[i + 1..].chars().next().map_or(0, char::len_utf8);
                (rest.get(1 + ch) == Some(&b'\'')).then_some(i + 2 + ch)
            };
            match end {
                Some(end) => {
                    code[i..end].fill(b' ');
                    i = end;
                }
                None => i += 1,
            }
        } else {
            i += 1;
        }
    }
    (code, docs)
}

/// End (exclusive) of a raw string literal `r"…"`, `r#"…"#`, `br"…"` starting at `i`.
fn raw_string_end(b: &[u8], i: usize) -> Option<usize> {
    if i > 0 && is_ident(b[i - 1]) {
        return None;
    }
    let mut k = i;
    if b.get(k) == Some(&b'b') {
        k += 1;
    }
    if b.get(k) != Some(&b'r') {
        return None;
    }
    k += 1;
    let hashes = b[k..].iter().take_while(|&&c| c == b'#').count();
    k += hashes;
    if b.get(k) != Some(&b'"') {
        return None;
    }
    let close: Vec<u8> = std::iter::once(b'"')
        .chain(std::iter::repeat_n(b'#', hashes))
        .collect();
    let body = k + 1;
    let end = b[body..]
        .windows(close.len())
        .position(|w| w == close.as_slice())
        .map_or(b.len(), |p| body + p + close.len());
    Some(end)
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

fn ident_at(b: &[u8], i: usize) -> &str {
    let n = b[i..].iter().take_while(|&&c| is_ident(c)).count();
    std::str::from_utf8(&b[i..i + n]).unwrap()
}

fn skip_space(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i].is_ascii_whitespace() {
        i += 1;
    }
    i
}

/// Depth of inline modules (`mod name { … }`) at each byte of `code` (comments and literals
/// blanked).
fn inline_depths(code: &[u8]) -> Vec<usize> {
    let mut inline = vec![0usize; code.len()];
    let mut open: Vec<usize> = Vec::new(); // brace depth at which each inline module closes
    let mut braces = 0usize;
    let mut pending_mod = false;
    let mut i = 0;
    while i < code.len() {
        let c = code[i];
        if is_ident(c) && (i == 0 || !is_ident(code[i - 1])) {
            let id = ident_at(code, i);
            if id == "mod" {
                pending_mod = true;
            } else if pending_mod && !matches!(id, "pub" | "crate" | "super" | "in") {
                // `mod name` seen; a `{` next opens it, a `;` declares a file module.
                let j = skip_space(code, i + id.len());
                pending_mod = false;
                if code.get(j) == Some(&b'{') {
                    braces += 1;
                    open.push(braces);
                    for slot in inline.iter_mut().take(j + 1).skip(i) {
                        *slot = open.len() - 1;
                    }
                    i = j + 1;
                    continue;
                }
            }
            for slot in inline.iter_mut().skip(i).take(id.len()) {
                *slot = open.len();
            }
            i += id.len();
            continue;
        }
        if c == b'{' {
            braces += 1;
        } else if c == b'}' {
            if open.last() == Some(&braces) {
                open.pop();
            }
            braces = braces.saturating_sub(1);
        }
        inline[i] = open.len();
        i += 1;
    }
    inline
}

/// The top-level module names a file refers to: (name, 1-based line, from a doc comment).
/// `depth` is the file's module depth below the crate root (1 for src/a.rs and src/a/mod.rs).
fn references(text: &str, depth: usize) -> Vec<(String, usize, bool)> {
    let (code, docs) = split_code_and_docs(text);
    let line_of = |pos: usize| {
        1 + text.as_bytes()[..pos]
            .iter()
            .filter(|&&c| c == b'\n')
            .count()
    };
    let inline = inline_depths(&code);

    let mut out = Vec::new();
    for (buf, doc) in [(&code, false), (&docs, true)] {
        let mut i = 0;
        while i < buf.len() {
            if !is_ident(buf[i]) || (i > 0 && (is_ident(buf[i - 1]) || buf[i - 1] == b'$')) {
                i += 1;
                continue;
            }
            let id = ident_at(buf, i);
            let start = i;
            i += id.len();
            let mut j = i;
            let at_root = match id {
                "crate" => buf[j..].starts_with(b"::"),
                "super" => {
                    // Climb the `super::` chain; it reaches the root after `depth` levels.
                    let mut ups = 0;
                    while buf[j..].starts_with(b"::") && buf[j + 2..].starts_with(b"super") {
                        ups += 1;
                        j += 2 + "super".len();
                    }
                    i = j;
                    let level = depth + inline[start];
                    ups + 1 >= level && buf[j..].starts_with(b"::")
                }
                _ => false,
            };
            if !at_root || (doc && !is_link(buf, start)) {
                continue;
            }
            j = skip_space(buf, j + 2);
            if buf.get(j) == Some(&b'{') {
                for name in group_heads(buf, j) {
                    out.push((name, line_of(j), doc));
                }
            } else if j < buf.len() && is_ident(buf[j]) {
                out.push((ident_at(buf, j).to_string(), line_of(start), doc));
            }
        }
    }
    out.sort_by_key(|r| r.1);
    out
}

/// Whether the doc-comment path at `start` is an intra-doc link target: `[path]`, `[`path`]`,
/// `[text](path)` or `[text]: path`.
fn is_link(b: &[u8], start: usize) -> bool {
    let mut k = start;
    while k > 0 && b[k - 1] == b'`' {
        k -= 1;
    }
    let before = &b[..k];
    before.ends_with(b"[") || before.ends_with(b"](") || before.ends_with(b"]: ")
}

/// The first name of each item of the `{…}` group opening at `open`.
fn group_heads(b: &[u8], open: usize) -> Vec<String> {
    let mut out = Vec::new();
    let mut depth = 0;
    let mut expect_head = true;
    let mut i = open;
    while i < b.len() {
        match b[i] {
            b'{' => {
                depth += 1;
                i += 1;
            }
            b'}' => {
                depth -= 1;
                i += 1;
                if depth == 0 {
                    break;
                }
            }
            b',' if depth == 1 => {
                expect_head = true;
                i += 1;
            }
            c if depth == 1 && expect_head && is_ident(c) => {
                let id = ident_at(b, i);
                if id != "self" {
                    out.push(id.to_string());
                }
                expect_head = false;
                i += id.len();
            }
            _ => i += 1,
        }
    }
    out
}

/// Longest a file of src/ may be: a file past it holds more than one job and is split.
const MAX_FILE_LINES: usize = 1000;

#[test]
fn no_file_of_src_is_over_a_thousand_lines() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(
        files.len() > 50,
        "src/ holds the crate: {} files",
        files.len()
    );
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let n = std::fs::read_to_string(f).unwrap().lines().count();
            (n > MAX_FILE_LINES).then(|| format!("{} ({n} lines)", f.display()))
        })
        .collect();
    assert!(
        long.is_empty(),
        "files of src/ over {MAX_FILE_LINES} lines: {long:?}"
    );
}

/// The flags of the command line, which only it names (`cli`, `commands`, and the binary):
/// a service or core module refuses with a `remedy::Refusal` in the domain's words and the
/// command line adds the flag (`commands::hint`). The report, which tells its reader the
/// commands that reproduce it, may name them; `--set` is the scenario's own override syntax.
const CLI_FLAGS: &[&str] = &[
    "--resume",
    "--out",
    "--backend",
    "--model",
    "--shard",
    "--allow-partial",
    "--gpu-only",
    "--pfa",
    "--max-sensors",
];

#[test]
fn only_the_command_line_names_its_flags() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut found = Vec::new();
    for f in &files {
        let rel = f
            .strip_prefix(&src)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        if ["cli.rs", "main.rs"].contains(&rel.as_str())
            || rel.starts_with("commands/")
            || rel.starts_with("report/")
        {
            continue;
        }
        for (i, line) in std::fs::read_to_string(f).unwrap().lines().enumerate() {
            let code = line.trim_start();
            if code.starts_with("//") {
                continue;
            }
            for flag in CLI_FLAGS {
                let named = line.match_indices(flag).any(|(at, _)| {
                    let next = line[at + flag.len()..].chars().next();
                    !next.is_some_and(|c| c.is_ascii_alphanumeric() || c == '-')
                });
                if named {
                    found.push(format!("src/{rel}:{}: {flag}", i + 1));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "services and core name command-line flags (refuse with remedy::Refusal instead): \
         {found:#?}"
    );
}
