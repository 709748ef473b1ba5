//! The library's shape, checked on its source: no cycle among the modules at any level (sibling
//! modules form a directed acyclic graph of `use`s), the top-level layers import only the layers
//! below them, no verb reaches into another verb, and no library string names a command-line flag
//! (the binary, `src/cli`, maps errors to their advice).
//!
//! A module's imports are the `crate::` and `super::` paths in its file, `use` trees included,
//! outside comments, strings and its `#[cfg(test)]` unit tests (which may use anything, as the
//! integration tests do). An import of `a::b::c` from a file in `a::x` is an edge `x → b` among
//! the children of `a`; imports between a module and its own ancestors are not edges.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Module = Vec<String>;

/// Every `.rs` file under `dir`, as (module path, source).
fn modules(dir: &Path) -> BTreeMap<Module, String> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(dir, &mut files);
    let mut out = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(dir).unwrap().with_extension("");
        let mut m: Module = rel
            .iter()
            .map(|c| c.to_string_lossy().into_owned())
            .collect();
        if m.last().is_some_and(|l| l == "mod") {
            m.pop();
        }
        if m == ["main"] {
            continue;
        }
        if m == ["lib"] {
            m.clear();
        }
        out.insert(m, std::fs::read_to_string(&f).unwrap());
    }
    out
}

/// The code of a file without comments, the contents of string and char literals, and the
/// `#[cfg(test)]` module.
fn code(src: &str) -> String {
    scan(src).0
}

/// The string literals of a file's code, outside its `#[cfg(test)]` module.
fn literals(src: &str) -> Vec<String> {
    let src = match src.find("#[cfg(test)]\nmod ") {
        Some(at) => &src[..at],
        None => src,
    };
    scan(src).1
}

/// A file's code (as [`code`] describes it) and its string literals.
fn scan(src: &str) -> (String, Vec<String>) {
    let b = src.as_bytes();
    let mut strings = Vec::new();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(b"//") {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i..].starts_with(b"/*") {
            let mut depth = 0;
            while i < b.len() {
                if b[i..].starts_with(b"/*") {
                    depth += 1;
                    i += 2;
                } else if b[i..].starts_with(b"*/") {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
        } else if b[i] == b'r'
            && (b.get(i + 1) == Some(&b'#') || b.get(i + 1) == Some(&b'"'))
            && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_'))
        {
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push('r');
                i += 1;
                continue;
            }
            let close: Vec<u8> = std::iter::once(b'"')
                .chain(std::iter::repeat_n(b'#', hashes))
                .collect();
            j += 1;
            let from = j;
            while j < b.len() && !b[j..].starts_with(&close) {
                j += 1;
            }
            strings.push(String::from_utf8_lossy(&b[from..j.min(b.len())]).into_owned());
            out.push_str("\"\"");
            i = j + close.len();
        } else if b[i] == b'"' {
            i += 1;
            let from = i;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            strings.push(String::from_utf8_lossy(&b[from..i.min(b.len())]).into_owned());
            i += 1;
            out.push_str("\"\"");
        } else if b[i] == b'\'' && b.get(i + 2) == Some(&b'\'') {
            out.push_str("' '");
            i += 3;
        } else if b[i] == b'\'' && b.get(i + 1) == Some(&b'\\') {
            let mut j = i + 2;
            while j < b.len() && b[j] != b'\'' {
                j += 1;
            }
            out.push_str("' '");
            i = j + 1;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    // the unit tests: `#[cfg(test)] mod NAME { … }` up to its closing brace
    while let Some(at) = out.find("#[cfg(test)]") {
        let rest = out[at + 12..].trim_start();
        if !rest.starts_with("mod ") {
            out.replace_range(at..at + 12, "");
            continue;
        }
        let open = at + out[at..].find('{').unwrap();
        let mut depth = 0;
        let mut end = open;
        for (k, c) in out[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + k + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        out.replace_range(at..end, "");
    }
    (out, strings)
}

fn ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// The paths a `use` tree names, each split into segments.
fn use_tree(prefix: &[String], tree: &str, out: &mut Vec<Vec<String>>) {
    let tree = tree.trim();
    if let Some(inner) = tree.strip_prefix('{').and_then(|t| t.strip_suffix('}')) {
        let mut depth = 0;
        let mut start = 0;
        for (k, c) in inner.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    use_tree(prefix, &inner[start..k], out);
                    start = k + 1;
                }
                _ => {}
            }
        }
        use_tree(prefix, &inner[start..], out);
        return;
    }
    if tree.is_empty() {
        return;
    }
    match tree.split_once("::") {
        Some((head, rest)) => {
            let mut p = prefix.to_vec();
            p.push(head.trim().to_string());
            use_tree(&p, rest, out);
        }
        None => {
            let name = tree.split_whitespace().next().unwrap_or("");
            let mut p = prefix.to_vec();
            if name != "self" && name != "*" {
                p.push(name.to_string());
            }
            out.push(p);
        }
    }
}

/// Every `crate::`/`super::`/`self::` path a module's code names.
fn paths(code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    let chars: Vec<(usize, char)> = code.char_indices().collect();
    for (n, &(at, _)) in chars.iter().enumerate() {
        if n > 0 && (ident(chars[n - 1].1) || chars[n - 1].1 == ':') {
            continue;
        }
        let rest = &code[at..];
        if let Some(u) = rest.strip_prefix("use ") {
            let end = u.find(';').unwrap_or(u.len());
            let tree = u[..end].trim();
            if ["crate::", "super::", "self::"]
                .iter()
                .any(|r| tree.starts_with(r))
            {
                use_tree(&[], tree, &mut out);
            }
            continue;
        }
        for root in ["crate::", "super::"] {
            if rest.starts_with(root) {
                let len = rest
                    .find(|c: char| !(ident(c) || c == ':'))
                    .unwrap_or(rest.len());
                let p: Vec<String> = rest[..len]
                    .split("::")
                    .filter(|s| !s.is_empty())
                    .map(String::from)
                    .collect();
                out.push(p);
            }
        }
    }
    out
}

/// The module a path from `from` leads to: the longest prefix that is a module.
fn resolve(from: &Module, path: &[String], known: &BTreeSet<Module>) -> Option<Module> {
    let mut p: Vec<String> = match path.first().map(String::as_str) {
        Some("crate") => path[1..].to_vec(),
        Some("self") => from.iter().chain(&path[1..]).cloned().collect(),
        Some("super") => {
            let ups = path.iter().take_while(|s| *s == "super").count();
            let base = &from[..from.len().saturating_sub(ups)];
            base.iter().chain(&path[ups..]).cloned().collect()
        }
        _ => return None,
    };
    while !known.contains(&p) {
        p.pop()?;
    }
    Some(p)
}

/// Edges among siblings: (parent, from child, to child) → an example (file, path).
fn edges(mods: &BTreeMap<Module, String>) -> BTreeMap<(Module, String, String), String> {
    let known: BTreeSet<Module> = mods.keys().cloned().collect();
    let mut out = BTreeMap::new();
    for (m, src) in mods {
        for p in paths(&code(src)) {
            let Some(t) = resolve(m, &p, &known) else {
                continue;
            };
            let common = m.iter().zip(&t).take_while(|(a, b)| a == b).count();
            if common == m.len() || common == t.len() {
                continue; // a module and its ancestor
            }
            out.entry((m[..common].to_vec(), m[common].clone(), t[common].clone()))
                .or_insert_with(|| format!("{} uses {}", m.join("::"), p.join("::")));
        }
    }
    out
}

/// The cycles among the children of each module, each as the list of its edges.
fn cycles(edges: &BTreeMap<(Module, String, String), String>) -> Vec<String> {
    let mut by_parent: BTreeMap<&Module, BTreeMap<&str, BTreeSet<&str>>> = BTreeMap::new();
    for (parent, a, b) in edges.keys() {
        by_parent
            .entry(parent)
            .or_default()
            .entry(a)
            .or_default()
            .insert(b);
    }
    let mut found = Vec::new();
    for (parent, graph) in by_parent {
        // a child is in a cycle when it reaches itself
        for &start in graph.keys() {
            let mut seen = BTreeSet::new();
            let mut stack: Vec<&str> = graph[start].iter().copied().collect();
            while let Some(n) = stack.pop() {
                if n == start {
                    let inside: Vec<String> = edges
                        .iter()
                        .filter(|((p, a, _), _)| p == parent && a == start)
                        .map(|((_, a, b), why)| format!("{a} → {b} ({why})"))
                        .collect();
                    found.push(format!(
                        "in {}: {start} is on a cycle: {}",
                        parent.join("::"),
                        inside.join("; ")
                    ));
                    break;
                }
                if seen.insert(n) {
                    stack.extend(graph.get(n).into_iter().flatten().copied());
                }
            }
        }
    }
    found
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The library, without the binary's `cli`.
fn library() -> BTreeMap<Module, String> {
    modules(&src())
        .into_iter()
        .filter(|(m, _)| m.first().map(String::as_str) != Some("cli"))
        .collect()
}

#[test]
fn no_module_of_the_library_or_the_cli_is_on_a_cycle() {
    let lib = library();
    assert!(
        lib.len() > 50,
        "the library's modules were not found: {}",
        lib.len()
    );
    let mut found = cycles(&edges(&lib));
    // the binary's modules, rooted at src/cli
    let cli = modules(&src().join("cli"));
    found.extend(
        cycles(&edges(&cli))
            .into_iter()
            .map(|c| format!("cli: {c}")),
    );
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// The layers, bottom first; a layer imports only those before it. The verbs share the top layer
/// and import none of each other.
const LAYERS: [&[&str]; 6] = [
    &["core"],
    &["geometry"],
    &["input"],
    &["output"],
    &["render"],
    &["convert", "split", "mix", "stats", "eval", "info", "synth"],
];

#[test]
fn each_layer_imports_only_the_layers_below_it() {
    let lib = library();
    let level = |m: &str| LAYERS.iter().position(|l| l.contains(&m));
    let tops: BTreeSet<&str> = lib
        .keys()
        .filter_map(|m| m.first())
        .map(String::as_str)
        .collect();
    for t in &tops {
        assert!(
            level(t).is_some(),
            "src/{t} is in no layer of tests/layers.rs"
        );
    }
    let mut wrong = Vec::new();
    for ((parent, a, b), why) in edges(&lib) {
        if !parent.is_empty() {
            continue;
        }
        let (la, lb) = (level(&a).unwrap(), level(&b).unwrap());
        if lb >= la {
            wrong.push(format!("{a} (layer {la}) imports {b} (layer {lb}): {why}"));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The checker itself finds what it must: a cycle of two siblings and one through a `use` tree.
#[test]
fn the_checker_finds_a_cycle_it_is_given() {
    let mods: BTreeMap<Module, String> = [
        (vec![], "mod a; mod b; mod c;".to_string()),
        (vec!["a".into()], "use crate::b::{x, y::z};".into()),
        (vec!["b".into()], "fn f() { super::c::g() }".into()),
        (vec!["b".into(), "y".into()], "".into()),
        (vec!["c".into()], "// use crate::a;\nconst S: &str = \"crate::a\";\n#[cfg(test)]\nmod tests { use crate::a; }".into()),
    ]
    .into_iter()
    .collect();
    assert!(
        cycles(&edges(&mods)).is_empty(),
        "comments, strings and unit tests are no imports"
    );
    let mut with_cycle = mods.clone();
    with_cycle.insert(vec!["c".into()], "pub fn g() { crate::a::h() }".into());
    let found = cycles(&edges(&with_cycle));
    assert_eq!(found.len(), 3, "a → b → c → a: {found:?}");
}

/// Whether a string names a command-line flag: `--word` not inside a longer token.
fn names_a_flag(s: &str) -> Option<&str> {
    let b = s.as_bytes();
    (0..b.len().saturating_sub(2)).find_map(|i| {
        let before_ok = i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'-');
        (before_ok && b[i] == b'-' && b[i + 1] == b'-' && b[i + 2].is_ascii_lowercase()).then(
            || {
                let end = s[i + 2..]
                    .find(|c: char| !(c.is_ascii_lowercase() || c == '-'))
                    .map_or(s.len(), |k| i + 2 + k);
                &s[i..end]
            },
        )
    })
}

#[test]
fn no_library_string_names_a_flag() {
    let mut found = Vec::new();
    for (m, src) in library() {
        for l in literals(&src) {
            if let Some(flag) = names_a_flag(&l) {
                found.push(format!("src/{}: {flag} in {l:?}", m.join("/")));
            }
        }
    }
    assert!(
        found.is_empty(),
        "the library's messages name no flag (the binary words its advice, src/cli/advice.rs):\n{}",
        found.join("\n")
    );
    // the check finds what it must
    assert_eq!(
        names_a_flag("pass --drop-invalid to drop"),
        Some("--drop-invalid")
    );
    assert_eq!(names_a_flag("x--y and a -- b and -1"), None);
    assert_eq!(
        literals("let s = \"give --out\";\n#[cfg(test)]\nmod tests { const T: &str = \"--x\"; }"),
        vec!["give --out".to_string()]
    );
}

/// The cache contract's file names are written once, in `output::cache::files`; every other
/// module names the constant.
#[test]
fn the_cache_file_names_are_written_once() {
    let all: Vec<(Module, String)> = modules(&src()).into_iter().collect();
    let names = [
        "manifest.json",
        "meta.json",
        ".lasermix-sources.json",
        "range.npy",
        "range_index.npy",
        "point_pixel.npy",
        "range_label.npy",
        "point_label.npy",
        "voxel_coord.npy",
        "voxel_cells.npy",
        "voxel_label.npy",
    ];
    for name in names {
        let at: Vec<String> = all
            .iter()
            .filter(|(_, src)| literals(src).iter().any(|l| l == name))
            .map(|(m, _)| m.join("::"))
            .collect();
        assert_eq!(
            at,
            ["output::cache::files"],
            "{name:?} is written in {at:?}"
        );
    }
}
