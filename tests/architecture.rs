//! The library's layers (the numbered list in src/lib.rs's doc, lowest
//! first): a module may use `crate::` paths into its own layer's module and
//! the layers below it, never one above (docs/architecture.md). The test
//! reads every `crate::` path in src/ outside the binary (src/main.rs,
//! src/cli/) and outside `#[cfg(test)]` items (a test may build its data
//! with the simulator above it), and fails naming FILE:LINE of each climbing
//! path. It also fails when lib.rs declares a module the list leaves out, or
//! the list names a module lib.rs does not declare.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layer list: lines `//! N. [`name`] ...` of src/lib.rs, in order.
fn layers(lib: &str) -> Vec<String> {
    lib.lines()
        .filter_map(|l| {
            let l = l.strip_prefix("//!")?.trim();
            let (num, rest) = l.split_once(". ")?;
            num.parse::<usize>().ok()?;
            let name = rest.strip_prefix("[`")?.split('`').next()?;
            Some(name.to_string())
        })
        .collect()
}

/// The modules lib.rs declares.
fn declared(lib: &str) -> Vec<String> {
    lib.lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod ").or(l.trim().strip_prefix("mod "))?.strip_suffix(';').map(String::from))
        .collect()
}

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

/// The lines of `text` outside `#[cfg(test)]` items, with their numbers,
/// comment lines left out.
fn code_lines(text: &str) -> Vec<(usize, &str)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let t = lines[i].trim_start();
        if t.starts_with("#[cfg(test)]") {
            // Skip the item: to the end of its braces, or its one line.
            i += 1;
            while i < lines.len() && lines[i].trim_start().starts_with("#[") {
                i += 1;
            }
            let mut depth = 0i64;
            let mut opened = false;
            while i < lines.len() {
                for c in lines[i].chars() {
                    match c {
                        '{' => {
                            depth += 1;
                            opened = true;
                        }
                        '}' => depth -= 1,
                        _ => {}
                    }
                }
                let ends = (opened && depth <= 0) || (!opened && lines[i].trim_end().ends_with(';'));
                i += 1;
                if ends {
                    break;
                }
            }
            continue;
        }
        if !t.starts_with("//") {
            out.push((i + 1, lines[i]));
        }
        i += 1;
    }
    out
}

/// The first path segments after each `crate::` in `line`
/// (`crate::a::b` → a; `crate::{a, b::c}` → a, b).
fn crate_paths(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = line;
    while let Some(i) = rest.find("crate::") {
        let before_ok = i == 0 || !rest.as_bytes()[i - 1].is_ascii_alphanumeric() && rest.as_bytes()[i - 1] != b'_';
        rest = &rest[i + "crate::".len()..];
        if !before_ok {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let (mut depth, mut start) = (1, 0);
            let b = group.as_bytes();
            for (k, &c) in b.iter().enumerate() {
                match c {
                    b'{' => depth += 1,
                    b'}' => depth -= 1,
                    _ => {}
                }
                if depth == 1 && c == b',' || depth == 0 {
                    let item = group[start..k].trim().trim_start_matches(',').trim();
                    let name: String = item.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
                    if !name.is_empty() {
                        out.push(name);
                    }
                    start = k + 1;
                }
                if depth == 0 {
                    break;
                }
            }
        } else {
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.push(name);
            }
        }
    }
    out
}

/// Files of modules declared `#[cfg(test)] mod NAME;` (NAME.rs or
/// NAME/mod.rs beside the declaring module).
fn test_only_files(files: &[PathBuf]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).unwrap();
        let lines: Vec<&str> = text.lines().map(str::trim).collect();
        for (i, l) in lines.iter().enumerate() {
            if !l.starts_with("#[cfg(test)]") {
                continue;
            }
            let Some(item) = lines[i + 1..].iter().find(|l| !l.starts_with("#[")) else { continue };
            // (any visibility: `pub`, `pub(crate)`, `pub(super)`)
            let item: &str = if item.starts_with("pub") { item.split_once(' ').map_or(item, |(_, r)| r) } else { item };
            let Some(name) = item.strip_prefix("mod ").and_then(|r| r.strip_suffix(';')) else {
                continue;
            };
            let stem = f.file_stem().unwrap();
            let dir = if stem == "mod" || stem == "lib" { f.parent().unwrap().to_path_buf() } else { f.with_extension("") };
            out.push(dir.join(format!("{name}.rs")));
            out.push(dir.join(name).join("mod.rs"));
        }
    }
    out
}

/// The climbing paths of the library under `src`, as "FILE:LINE: a (layer i)
/// uses crate::b (layer j)".
fn climbing(src: &Path) -> Vec<String> {
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let order = layers(&lib);
    let mut problems = Vec::new();
    let decl = declared(&lib);
    for d in &decl {
        if !order.contains(d) {
            problems.push(format!("src/lib.rs: module {d} is missing from the layer list"));
        }
    }
    for o in &order {
        if !decl.contains(o) {
            problems.push(format!("src/lib.rs: the layer list names {o}, which lib.rs does not declare"));
        }
    }
    let rank: BTreeMap<&str, usize> = order.iter().enumerate().map(|(i, m)| (m.as_str(), i)).collect();
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let test_only = test_only_files(&files);
    for f in files {
        if test_only.contains(&f) {
            continue;
        }
        let rel = f.strip_prefix(src).unwrap();
        let top = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
        // The binary and the crate root.
        if top == "main" || top == "cli" || top == "lib" {
            continue;
        }
        let Some(&mine) = rank.get(top.as_str()) else {
            problems.push(format!("src/{}: its module {top} is not in the layer list", rel.display()));
            continue;
        };
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in code_lines(&text) {
            for m in crate_paths(line) {
                let Some(&theirs) = rank.get(m.as_str()) else { continue };
                if theirs > mine {
                    problems.push(format!(
                        "src/{}:{n}: {top} (layer {}) uses crate::{m} (layer {}), a layer above it",
                        rel.display(),
                        mine + 1,
                        theirs + 1
                    ));
                }
            }
        }
    }
    problems
}

#[test]
fn no_module_imports_from_a_layer_above_it() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let order = layers(&lib);
    assert!(order.len() >= 10, "the layer list in src/lib.rs was not found (lines '//! N. [`module`] ...'): {order:?}");
    println!("layers, lowest first: {}", order.join(" → "));
    let problems = climbing(&src);
    assert!(problems.is_empty(), "{} import(s) climb the layers:\n{}", problems.len(), problems.join("\n"));
}

/// The checker itself: grouped paths, comments and test items.
#[test]
fn the_checker_reads_paths_as_written() {
    assert_eq!(crate_paths("use crate::calib::{Robot, Dataset};"), ["calib"]);
    assert_eq!(crate_paths("use crate::{geom::Vec3, kin::{Chain, Joint}, tol};"), ["geom", "kin", "tol"]);
    assert_eq!(crate_paths("let x = crate::io::read(p)? + crate::tol::EPS; // crate::report"), ["io", "tol", "report"]);
    assert!(crate_paths("use axcal_crate::io;").is_empty());
    let text =
        "use crate::geom;\n// use crate::report;\n#[cfg(test)]\nmod tests {\n    use crate::sim;\n    fn f() {}\n}\nuse crate::kin;\n";
    let lines: Vec<usize> = code_lines(text).into_iter().filter(|(_, l)| !crate_paths(l).is_empty()).map(|(n, _)| n).collect();
    assert_eq!(lines, [1, 8]);
}

/// What docs/architecture.md's map names, each path word resolved to one
/// file: `named` (repository-relative paths) and the words that resolve to
/// none or to two (`errors`, `docs/architecture.md:LINE: …`).
struct Map {
    named: BTreeSet<String>,
    errors: Vec<String>,
    words: usize,
}

/// Reads the map `doc` against the files under src/ (`files`,
/// repository-relative, as `src/calib/variance.rs`) and the rest of the
/// repository (`exists`, for a path from its root). Words are paths ending
/// in .rs (or .py, .md, .toml, .csv with a `/`), or folders ending in `/`
/// (backticks, bold, parentheses and trailing punctuation stripped).
///
/// A folder word in a list item (`refine/`, `**calib/**`) is the folder its
/// later names are read in, and its sub-items' names (until the next item
/// at its depth, a heading, or a paragraph at the margin). A name is looked
/// for in that folder, then in each folder above it (`linalg.rs` after
/// `geom/` is src/linalg.rs), then from the repository's root; else it is
/// the one file under src/ whose path ends with it. Two such files: it is
/// ambiguous (an error: write its folder, `refine/variance.rs`); none: it
/// does not exist (an error).
fn read_map(doc: &str, files: &[String], exists: impl Fn(&str) -> bool) -> Map {
    let dirs: BTreeSet<String> =
        files.iter().flat_map(|f| f.match_indices('/').map(move |(i, _)| f[..i].to_string()).collect::<Vec<_>>()).collect();
    let is_file = |p: &str| files.iter().any(|f| f == p) || (!p.starts_with("src/") && exists(p));
    let mut map = Map { named: BTreeSet::new(), errors: Vec::new(), words: 0 };
    // (indent of the list item, the folder it reads names in)
    let mut items: Vec<(usize, Option<String>)> = Vec::new();
    let (mut fenced, mut blank) = (false, false);
    for (i, line) in doc.lines().enumerate() {
        let t = line.trim_start();
        let indent = line.len() - t.len();
        if t.starts_with("```") {
            fenced = !fenced;
            items.clear();
            continue;
        }
        let item = !fenced
            && (t.starts_with("- ") || t.split_once(". ").is_some_and(|(n, _)| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit())));
        if t.starts_with('#') || (!item && indent == 0 && blank) {
            items.clear();
        }
        blank = t.is_empty();
        if item {
            while items.last().is_some_and(|(d, _)| *d >= indent) {
                items.pop();
            }
            items.push((indent, None));
        }
        for w in line.split(|c: char| c.is_whitespace() || "`(),;:*".contains(c)) {
            let w = w.trim_end_matches(['.', '\'']);
            if w.is_empty() || w.contains("NAME") || w.contains('<') || w.contains("..") && !w.starts_with("../") {
                continue;
            }
            // the folder the item reads names in, and those above it, then the root
            let here = items.iter().rev().find_map(|(_, c)| c.clone()).unwrap_or_else(|| "src".to_string());
            let mut bases: Vec<String> = here.match_indices('/').map(|(k, _)| here[..k].to_string()).collect();
            bases.push(here.clone());
            bases.reverse();
            bases.push(String::new());
            let join = |b: &str, w: &str| if b.is_empty() { w.to_string() } else { format!("{b}/{w}") };
            if let Some(folder) = w.strip_suffix('/') {
                if let (Some(d), Some(last)) = (bases.iter().map(|b| join(b, folder)).find(|d| dirs.contains(d)), items.last_mut()) {
                    last.1 = Some(d);
                }
                continue;
            }
            let ext = w.rsplit_once('.').map(|x| x.1);
            if !(ext == Some("rs") || w.contains('/') && matches!(ext, Some("py" | "md" | "toml" | "csv"))) || w.starts_with('.') {
                continue;
            }
            map.words += 1;
            if let Some(p) = bases.iter().map(|b| join(b, w)).find(|p| is_file(p)) {
                map.named.insert(p);
                continue;
            }
            let tails: Vec<&String> = files.iter().filter(|f| f.ends_with(&format!("/{w}"))).collect();
            match tails.as_slice() {
                [one] => {
                    map.named.insert(one.to_string());
                }
                [] => map.errors.push(format!("docs/architecture.md:{}: {w} does not exist", i + 1)),
                many => map.errors.push(format!(
                    "docs/architecture.md:{}: {w} is ambiguous ({}): write its folder, or name it under its folder's heading",
                    i + 1,
                    many.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
                )),
            }
        }
    }
    map
}

/// docs/architecture.md is the map: every path it names exists and names
/// one file ([`read_map`]), and every file under src/ is named in it (a new
/// file's place is written down).
#[test]
fn the_map_names_every_file_and_only_files_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/architecture.md")).unwrap();
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let rel: Vec<String> = files.iter().map(|f| f.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/")).collect();
    let map = read_map(&doc, &rel, |p| root.join(p).exists());
    assert!(map.words > 100, "too few paths read from the map: {}", map.words);
    let mut errors = map.errors;
    errors.extend(rel.iter().filter(|r| !map.named.contains(*r)).map(|r| format!("{r}: docs/architecture.md does not name it")));
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

/// The map's reader resolves a name in its item's folder and refuses one
/// it cannot place: a second `variance.rs` is unnamed until written down,
/// and a bare name two folders hold is ambiguous.
#[test]
fn the_map_reader_places_each_name_in_its_folder() {
    let files: Vec<String> =
        ["src/lib.rs", "src/a/mod.rs", "src/a/variance.rs", "src/b/mod.rs", "src/b/variance.rs", "src/b/c/d.rs", "src/e.rs"]
            .map(String::from)
            .to_vec();
    let doc =
        "`src/lib.rs`\n\n- **a/**: `mod.rs`, `variance.rs`\n- `b/`:\n  - `c/` (`d.rs`), `e.rs` and `mod.rs`\n\ntests in `tests/x.rs`\n";
    let map = read_map(doc, &files, |p| p == "tests/x.rs");
    let named: Vec<&str> = map.named.iter().map(String::as_str).collect();
    // in the sub-item `e.rs` is looked for in c/, b/, then src/; `mod.rs` is b/'s;
    // src/b/variance.rs is named nowhere
    assert_eq!(named, ["src/a/mod.rs", "src/a/variance.rs", "src/b/c/d.rs", "src/b/mod.rs", "src/e.rs", "src/lib.rs", "tests/x.rs"]);
    assert!(map.errors.is_empty(), "{:?}", map.errors);
    let map = read_map("- `b/`: `mod.rs`\n\n`variance.rs` and `nothing.rs`\n", &files, |_| false);
    assert_eq!(map.named.iter().map(String::as_str).collect::<Vec<_>>(), ["src/b/mod.rs"]);
    assert_eq!(map.errors.len(), 2, "{:?}", map.errors);
    assert!(map.errors[0].contains(":3: variance.rs is ambiguous (src/a/variance.rs, src/b/variance.rs)"), "{}", map.errors[0]);
    assert!(map.errors[1].contains(":3: nothing.rs does not exist"), "{}", map.errors[1]);
}
