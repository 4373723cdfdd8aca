//! The library's layers (the numbered list in src/lib.rs's doc, lowest
//! first): a module may use `crate::` paths into its own layer's module and
//! the layers below it, never one above (docs/architecture.md). The test
//! reads every `crate::` path in src/ outside the binary (src/main.rs,
//! src/cli/) and outside `#[cfg(test)]` items (a test may build its data
//! with the simulator above it), and fails naming FILE:LINE of each climbing
//! path. It also fails when lib.rs declares a module the list leaves out, or
//! the list names a module lib.rs does not declare.

use std::collections::BTreeMap;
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

/// The file paths docs/architecture.md names (`a/b.rs`, `docs/x.md`, ...):
/// words with a `/` ending in a file extension, as written (backticks,
/// parentheses and trailing punctuation stripped).
fn doc_paths(doc: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in doc.lines().enumerate() {
        for w in line.split(|c: char| c.is_whitespace() || "`(),;:*".contains(c)) {
            let w = w.trim_end_matches(['.', '\'']);
            let ext = w.rsplit_once('.').map(|x| x.1);
            if w.contains('/') && matches!(ext, Some("rs" | "py" | "md" | "toml" | "csv")) && !w.contains("NAME") && !w.contains("<") {
                out.push((i + 1, w.to_string()));
            }
        }
    }
    out
}

/// docs/architecture.md is the map: every path it names exists (from the
/// repository, from src/, or as the tail of a file under src/), and every
/// file under src/ is named in it (a new file's place is written down).
#[test]
fn the_map_names_every_file_and_only_files_that_exist() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("docs/architecture.md")).unwrap();
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    let rel: Vec<String> = files.iter().map(|f| f.strip_prefix(root).unwrap().to_string_lossy().replace('\\', "/")).collect();
    let paths = doc_paths(&doc);
    assert!(paths.len() > 30, "too few paths read from the map: {paths:?}");
    let missing: Vec<String> = paths
        .iter()
        .filter(|(_, p)| !(root.join(p).exists() || root.join("src").join(p).exists() || rel.iter().any(|r| r.ends_with(&format!("/{p}")))))
        .map(|(l, p)| format!("docs/architecture.md:{l}: {p} does not exist"))
        .collect();
    assert!(missing.is_empty(), "{}", missing.join("\n"));
    let unnamed: Vec<&String> = rel
        .iter()
        .filter(|r| {
            let name = r.rsplit('/').next().unwrap();
            name != "mod.rs" && name != "lib.rs" && name != "main.rs" && !doc.contains(name)
        })
        .collect();
    assert!(unnamed.is_empty(), "files under src/ docs/architecture.md does not name: {unnamed:?}");
}
