//! The repository's shape: no module imports the module that imports it,
//! the kernel never names the speed schedule, and no file of core is longer
//! than 600 lines before its tests.
//!
//! Imports are read from the source text: every `crate::a::b` and
//! `super::a` path outside comments and test modules, resolved to the
//! longest prefix that is a file of the crate.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The workspace's root folder.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is in the workspace")
        .to_path_buf()
}

/// Every `.rs` file under `src`, by module path (`kernel/mod.rs` is `kernel`).
fn modules(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).expect("read the source folder") {
            let path = entry.expect("a folder entry").path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    let mut files = Vec::new();
    walk(src, &mut files);
    files
        .into_iter()
        .map(|path| {
            let rel = path
                .strip_prefix(src)
                .expect("under src")
                .with_extension("");
            let mut parts: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            if matches!(
                parts.last().map(String::as_str),
                Some("mod" | "lib" | "main")
            ) {
                parts.pop();
            }
            (parts, path)
        })
        .collect()
}

/// The code of a file without its line comments and its inline test module.
fn code(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("read a source file");
    let mut out = String::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        if line == "#[cfg(test)]" {
            let next = lines.peek().copied().unwrap_or("");
            if next.starts_with("mod tests {") || next.starts_with("#[allow(") {
                break;
            }
        }
        let line = line.split("//").next().unwrap_or("");
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The files a module's code names (itself excluded).
fn imports(
    module: &[String],
    code: &str,
    files: &BTreeMap<Vec<String>, PathBuf>,
) -> BTreeSet<Vec<String>> {
    let resolve = |path: Vec<String>| {
        (1..=path.len())
            .rev()
            .map(|n| path[..n].to_vec())
            .find(|p| files.contains_key(p))
    };
    let parent = module[..module.len().saturating_sub(1)].to_vec();
    let mut found = BTreeSet::new();
    let bytes: Vec<char> = code.chars().collect();
    let text: String = bytes.iter().collect();
    for (start, _) in text
        .match_indices("crate::")
        .chain(text.match_indices("super::"))
    {
        // a whole word: not `foo_crate::` or `railgreen_core::`
        let before = text[..start].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
            continue;
        }
        let rest = &text[start..];
        let is_crate = rest.starts_with("crate::");
        let rest = rest.split_once("::").map_or("", |(_, r)| r);
        let mut path = if is_crate { Vec::new() } else { parent.clone() };
        let mut group = Vec::new();
        if let Some(inner) = rest.strip_prefix('{') {
            // `super::{a, b::c}`: each item's first segment
            let inner = inner.split('}').next().unwrap_or("");
            for item in inner.split(',') {
                let seg: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !seg.is_empty() && seg != "self" {
                    group.push(seg);
                }
            }
        } else {
            for seg in rest.split("::") {
                let seg: String = seg
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if seg.is_empty() {
                    break;
                }
                path.push(seg);
            }
        }
        let candidates = if group.is_empty() {
            vec![path]
        } else {
            group
                .into_iter()
                .map(|g| {
                    let mut p = path.clone();
                    p.push(g);
                    p
                })
                .collect()
        };
        for p in candidates {
            if let Some(target) = resolve(p) {
                if target != module {
                    found.insert(target);
                }
            }
        }
    }
    found
}

/// The import graph of one crate's `src`: module → the modules it names.
fn graph(src: &str) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let files = modules(&root().join(src));
    files
        .iter()
        .filter(|(_, path)| !path.ends_with("tests.rs"))
        .map(|(module, path)| (module.clone(), imports(module, &code(path), &files)))
        .collect()
}

#[test]
fn no_module_imports_the_module_that_imports_it() {
    let mut circles = Vec::new();
    for src in ["core/src", "core/capi/src", "precompute/src", "host/src"] {
        let g = graph(src);
        for (a, targets) in &g {
            for b in targets {
                if a < b && g.get(b).is_some_and(|t| t.contains(a)) {
                    circles.push(format!("{src}: {} <-> {}", a.join("/"), b.join("/")));
                }
            }
        }
    }
    assert!(circles.is_empty(), "import circles: {circles:#?}");
}

#[test]
fn the_kernel_never_names_the_schedule() {
    let g = graph("core/src");
    for (module, targets) in &g {
        if module.first().is_some_and(|m| m == "kernel") {
            let named: Vec<_> = targets
                .iter()
                .filter(|t| t.first().is_some_and(|m| m == "schedule"))
                .collect();
            assert!(named.is_empty(), "{module:?} names {named:?}");
        }
    }
}

#[test]
fn no_core_file_is_longer_than_600_lines_before_its_tests() {
    let files = modules(&root().join("core/src"));
    let mut long = Vec::new();
    for path in files.values() {
        if path.ends_with("tests.rs") || path.ends_with("test_table.rs") {
            continue;
        }
        let lines = code(path).lines().count();
        if lines > 600 {
            long.push(format!("{}: {lines}", path.display()));
        }
    }
    assert!(
        long.is_empty(),
        "over 600 lines before the tests: {long:#?}"
    );
}
