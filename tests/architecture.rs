//! The layering of DESIGN.md ("The flow"), checked on the sources: a module may name
//! (`crate::…`) only modules of its own layer or below, and the two edges of one layer never
//! name each other. Unit tests (`#[cfg(test)]` to the end of a file) may use the synthetic
//! generator and are not checked.
//!
//! Layers, bottom up: model, geometry → synth → analysis, stats → store → jobs → app →
//! http → api, dashboard → web → cli. `http` is the plumbing both edges share (problem+json
//! errors, auth extractors, request ids and logs, the accept loop); `api` and `dashboard`
//! are siblings on it, and `web` composes their routers.

use std::path::{Path, PathBuf};

fn layer(module: &str) -> Option<u8> {
    Some(match module {
        "model" | "geometry" => 0,
        "synth" => 1,
        "analysis" | "stats" => 2,
        "store" => 3,
        "jobs" => 4,
        "app" => 5,
        "http" => 6,
        "api" | "dashboard" => 7,
        "web" => 8,
        "cli" => 9,
        _ => return None,
    })
}

/// Pairs (module, sibling) of one layer where the module must not name the sibling.
const APART: &[(&str, &str)] = &[("api", "dashboard"), ("dashboard", "api")];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable").flatten() {
        let p = entry.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level module a file under src/ belongs to (`src/jobs/worker.rs` → `jobs`).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src/");
    let first = rel.components().next().expect("a component");
    first
        .as_os_str()
        .to_string_lossy()
        .trim_end_matches(".rs")
        .to_string()
}

/// Every `crate::NAME` in `code`.
fn crate_refs(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let after = &rest[i + "crate::".len()..];
        let ident = |s: &str| -> String {
            s.trim_start()
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect()
        };
        if let Some(group) = after.strip_prefix('{') {
            // `use crate::{a, b::c}`: the first name of each item.
            let inner = group.split('}').next().unwrap_or("");
            out.extend(inner.split(',').map(ident).filter(|n| !n.is_empty()));
        } else {
            let name = ident(after);
            if !name.is_empty() {
                out.push(name);
            }
        }
        rest = after;
    }
    out
}

/// `code` without its comment lines (`//`, `//!`, `///`): a doc link to a higher layer
/// names it for the reader, not for the compiler.
fn without_comment_lines(code: &str) -> String {
    code.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn lower_layers_never_name_higher_ones() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(files.len() > 30, "found only {} source files", files.len());
    let mut violations = Vec::new();
    for file in &files {
        let module = module_of(&src, file);
        let Some(own) = layer(&module) else { continue };
        let text = std::fs::read_to_string(file).expect("readable source");
        let code = without_comment_lines(text.split("#[cfg(test)]").next().unwrap_or(""));
        for name in crate_refs(&code) {
            if let Some(theirs) = layer(&name) {
                if theirs > own || APART.contains(&(module.as_str(), name.as_str())) {
                    violations.push(format!("{} ({module}) names crate::{name}", file.display()));
                }
            }
        }
    }
    assert!(violations.is_empty(), "{}", violations.join("\n"));
}

#[test]
fn the_checker_sees_an_upward_reference() {
    // The test above cannot pass vacuously: the same scan finds a planted violation.
    let refs = crate_refs("use crate::api::AppState; use crate::{cli, store::x}; crate::jobs::y()");
    assert_eq!(refs, ["api", "cli", "store", "jobs"]);
    assert!(layer("api") > layer("app") && layer("app") > layer("jobs"));
    assert!(layer("jobs") > layer("store") && layer("http") > layer("app"));
    assert!(layer("api") > layer("http") && layer("dashboard") == layer("api"));
    assert!(APART.contains(&("api", "dashboard")));
    let code = without_comment_lines("//! see crate::web\n/// [`crate::cli`]\nuse crate::store;");
    assert_eq!(crate_refs(&code), ["store"]);
}
