//! ARCHITECTURE.md stays true: every file it names exists, and every code name it puts in
//! backticks (`module::path`, `Type`, `Type::item`, `function`) is defined in the code.

use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file below `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The backticked spans of `markdown`, outside fenced blocks.
fn code_spans(markdown: &str) -> Vec<String> {
    let mut spans = Vec::new();
    let mut fenced = false;
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            continue;
        }
        let mut parts = line.split('`');
        parts.next();
        while let (Some(inside), Some(_)) = (parts.next(), parts.next()) {
            spans.push(inside.to_string());
        }
    }
    spans
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Whether `source` defines `name` as an item, a field, a variant or a re-export.
fn defines(source: &str, name: &str) -> bool {
    let words: Vec<&str> = source
        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|w| !w.is_empty())
        .collect();
    let keywords = ["fn", "struct", "enum", "trait", "type", "const", "static", "mod", "use"];
    let item = words.windows(2).any(|w| w[1] == name && keywords.contains(&w[0]));
    // Fields (`name: T`), enum variants (`Name {`, `Name(`, `Name,`) and `pub use …::name`.
    let field_or_variant = source.lines().any(|line| {
        let line = line.trim_start().trim_start_matches("pub ").trim_start();
        line.strip_prefix(name).is_some_and(|rest| {
            rest.starts_with(':') && !rest.starts_with("::")
                || rest.starts_with(" {")
                || rest.starts_with('(')
                || rest.starts_with(',')
        })
    });
    let reexport = source.lines().any(|line| line.contains("use ") && line.contains(name));
    item || field_or_variant || reexport
}

/// The source file of library module `segments` (`["geometry", "contours"]`), if any.
fn module_file(segments: &[&str]) -> Option<PathBuf> {
    let base = root().join("src").join(segments.join("/"));
    [base.with_extension("rs"), base.join("mod.rs")].into_iter().find(|p| p.is_file())
}

#[test]
fn every_name_in_architecture_md_exists() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let mut files = Vec::new();
    rust_files(&root().join("src"), &mut files);
    let sources: Vec<String> =
        files.iter().map(|f| std::fs::read_to_string(f).unwrap_or_default()).collect();
    let defined_anywhere = |name: &str| sources.iter().any(|s| defines(s, name));
    let manifest = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let mut external: Vec<String> = ["std", "core"].map(String::from).to_vec();
    external.extend(manifest.lines().filter_map(|l| {
        let name = l.split(['=', ' ']).next()?;
        (is_identifier(&name.replace('-', "_")) && l.contains('=')).then(|| name.replace('-', "_"))
    }));
    let external: Vec<&str> = external.iter().map(String::as_str).collect();
    let mut project_files = files.clone();
    for dir in ["scripts", "docker"] {
        for e in std::fs::read_dir(root().join(dir)).into_iter().flatten().flatten() {
            project_files.push(e.path());
        }
    }
    project_files.push(root().join("build.rs"));
    let project_text: Vec<String> =
        project_files.iter().map(|f| std::fs::read_to_string(f).unwrap_or_default()).collect();

    let mut missing = Vec::new();
    let mut checked = 0;
    for span in code_spans(&text) {
        let span = span.trim();
        let looks_like_file = span.contains('/')
            && !span.contains(' ')
            && [".rs", ".md", ".yaml", ".sh", ".sql", "/"].iter().any(|e| span.ends_with(e));
        if looks_like_file {
            if span.starts_with("target/") {
                continue; // made by the tests
            }
            checked += 1;
            let exists = if let Some((dir, pattern)) = span.rsplit_once('/')
                && let Some((prefix, suffix)) = pattern.split_once('*')
            {
                std::fs::read_dir(root().join(dir)).into_iter().flatten().flatten().any(|e| {
                    let name = e.file_name().to_string_lossy().to_string();
                    name.starts_with(prefix) && name.ends_with(suffix)
                })
            } else {
                root().join(span).exists()
            };
            if !exists {
                missing.push(format!("file `{span}`"));
            }
            continue;
        }
        let segments: Vec<&str> = span.split("::").collect();
        if !segments.iter().all(|s| is_identifier(s)) || span.starts_with('_') {
            continue; // prose, JSON, commands, maths, suffix conventions (`_px`)
        }
        if external.contains(&segments[0]) && segments.len() > 1 {
            continue; // another crate's item (`tokio::task::spawn_blocking`)
        }
        if span.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_') {
            checked += 1; // an environment variable: set or read somewhere in the project
            if !project_text.iter().any(|t| {
                t.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).any(|w| w == span)
            }) {
                missing.push(format!("variable `{span}`"));
            }
            continue;
        }
        let test_file = |dir: &str| root().join(dir).join(format!("{span}.rs")).is_file();
        if test_file("tests") || test_file("tests/integration") {
            checked += 1; // a test binary or a module of the integration tests
            continue;
        }
        if sources.iter().any(|s| s.contains(&format!("\"{span}\""))) {
            checked += 1; // a name the code writes out (a metric, a JSON field)
            continue;
        }
        let single_lowercase = segments.len() == 1 && span.starts_with(|c: char| c.is_lowercase());
        if single_lowercase && module_file(&segments).is_none() && !span.contains('_') {
            continue; // a plain word (`queued`, `eval`, `height`): not necessarily code
        }
        checked += 1;
        // The longest prefix that is a module; the rest must be defined in it.
        let modules =
            (0..=segments.len()).rev().find(|&k| k == 0 || module_file(&segments[..k]).is_some());
        let (module, items) = segments.split_at(modules.unwrap_or(0));
        let found = match (module_file(module), items) {
            (_, []) => true,
            (Some(file), [item, rest @ ..]) => {
                let source = std::fs::read_to_string(&file).unwrap_or_default();
                defines(&source, item) && rest.iter().all(|r| defined_anywhere(r))
            }
            (None, names) => names.iter().all(|n| defined_anywhere(n)),
        };
        if !found {
            missing.push(format!("`{span}`"));
        }
    }
    assert!(checked > 50, "only {checked} names checked: is the parser still reading the file?");
    assert!(missing.is_empty(), "ARCHITECTURE.md names what the code lacks: {missing:?}");
}

#[test]
fn the_checker_notices_what_is_missing() {
    assert!(defines("pub struct Surface {", "Surface"));
    assert!(defines("    pub data_weight: f64,", "data_weight"));
    assert!(defines("pub async fn complete_job(", "complete_job"));
    assert!(!defines("let surface = Surface::new();", "Surface"));
    assert!(module_file(&["geometry", "contours"]).is_some());
    assert!(module_file(&["geometry", "no_such_module"]).is_none());
    assert_eq!(code_spans("a `x::y` b `c`\n```\n`z`\n```\n"), ["x::y", "c"]);
}

/// The library layers below `api` that `src/service/**` must not name (issue 26: the
/// service reaches the library only through `api`).
const BELOW_THE_FRONT_DOOR: [&str; 4] = ["learning", "geometry", "matching", "render"];

/// Where `source` names a layer below the front door: `crate::learning…` in a path or a
/// `use crate::{…}` group. (line number, line) of each.
fn front_door_breaches(source: &str) -> Vec<(usize, String)> {
    source
        .lines()
        .enumerate()
        .filter(|(_, line)| {
            let code = line.split("//").next().unwrap_or("");
            BELOW_THE_FRONT_DOOR.iter().any(|layer| {
                code.contains(&format!("crate::{layer}"))
                    || code.contains("crate::{") && code.contains(&format!("{layer}::"))
            })
        })
        .map(|(i, line)| (i + 1, line.trim().to_string()))
        .collect()
}

#[test]
fn the_service_reaches_the_library_only_through_api() {
    let mut files = Vec::new();
    rust_files(&root().join("src/service"), &mut files);
    assert!(files.len() > 20, "the service's files: {files:?}");
    let mut breaches = Vec::new();
    for file in &files {
        let source = std::fs::read_to_string(file).unwrap();
        for (line, text) in front_door_breaches(&source) {
            breaches.push(format!("{}:{line}: {text}", file.display()));
        }
    }
    assert!(breaches.is_empty(), "the service names a layer below `api`:\n{}", breaches.join("\n"));
}

#[test]
fn the_front_door_check_notices_a_breach() {
    assert_eq!(front_door_breaches("use crate::learning::train::LossTerms;").len(), 1);
    assert_eq!(
        front_door_breaches("let x = crate::geometry::surface::Surface::new(m, p);").len(),
        1
    );
    assert_eq!(front_door_breaches("use crate::{api, render::drawing};").len(), 1);
    assert!(front_door_breaches("use crate::api::{Surface, TrainConfig};").is_empty());
    assert!(front_door_breaches("// crate::learning is below").is_empty());
}
