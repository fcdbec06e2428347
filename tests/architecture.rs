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
    let reexport = use_paths(source).iter().any(|path| path.last().is_some_and(|s| s == name));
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

/// The module path of a library file (`src/geometry/contours/view.rs` →
/// `geometry::contours::view`; a `mod.rs` names its folder, `lib.rs` the crate).
fn module_of(file: &Path) -> Vec<String> {
    let relative = file.strip_prefix(root().join("src")).unwrap_or(file).with_extension("");
    let mut segments: Vec<String> =
        relative.iter().map(|s| s.to_string_lossy().to_string()).collect();
    if segments.last().is_some_and(|s| s == "mod" || s == "lib") {
        segments.pop();
    }
    segments
}

/// The paths `code` names from its start: `a::b::C`, or each member of a group
/// `a::{b::C, d::{E, F}}`, as segment lists (`self` in a group, and `*`, stand for the
/// group's prefix itself).
fn paths_at(code: &str) -> Vec<Vec<String>> {
    let mut prefix = Vec::new();
    let mut i = 0;
    loop {
        let length = code[i..].find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'));
        let end = i + length.unwrap_or(code.len() - i);
        if end > i && (&code[i..end] != "self" || prefix.is_empty()) {
            prefix.push(code[i..end].to_string());
        }
        i = end;
        if !code[i..].starts_with("::") {
            return vec![prefix];
        }
        i += 2;
        if code[i..].starts_with('{') {
            break;
        }
    }
    // The group's members, split at its top-level commas.
    let (mut depth, mut member, mut paths) = (0, i + 1, Vec::new());
    for (j, c) in code[i..].char_indices().map(|(j, c)| (i + j, c)) {
        match c {
            '{' => depth += 1,
            '}' | ',' if depth == 1 => {
                let text = code[member..j].trim_start();
                if !text.is_empty() {
                    for tail in paths_at(&code[j - text.len()..]) {
                        let tail = if tail == ["self"] { Vec::new() } else { tail };
                        paths.push([prefix.clone(), tail].concat());
                    }
                }
                if c == '}' {
                    break;
                }
                member = j + 1;
            }
            '}' => depth -= 1,
            _ => {}
        }
    }
    paths
}

/// `source` without comments and without its `#[cfg(test)]` part (tests may reach anywhere).
fn code_of(source: &str) -> String {
    source
        .lines()
        .take_while(|line| !line.trim_start().starts_with("#[cfg(test)]"))
        .map(|line| line.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Whether position `at` of `code` starts a word that is not inside a path (`a::b`).
fn starts_a_path(code: &str, at: usize) -> bool {
    let before = code[..at].chars().next_back();
    !before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':')
}

/// The paths of every `use` item in `source`, each group member separately.
fn use_paths(source: &str) -> Vec<Vec<String>> {
    let code = code_of(source);
    code.match_indices("use ")
        .filter(|&(at, _)| starts_a_path(&code, at))
        .flat_map(|(at, _)| paths_at(code[at + 4..].trim_start()))
        .collect()
}

/// The children `code` declares with `mod`.
fn child_modules(code: &str) -> Vec<String> {
    code.lines()
        .filter_map(|l| l.trim().trim_start_matches("pub ").strip_prefix("mod "))
        .map(|l| l.trim_end_matches(';').trim().to_string())
        .collect()
}

/// The longest prefix of `path` that is a module with a file.
fn module_prefix(path: &[String]) -> Option<Vec<String>> {
    let names: Vec<&str> = path.iter().map(String::as_str).collect();
    let k = (1..=names.len()).rev().find(|&k| module_file(&names[..k]).is_some())?;
    Some(path[..k].to_vec())
}

/// The library modules that `source`, the file of `module`, refers to (through `crate::`,
/// `super::`, `self::` or a child it declares with `mod`), each the longest prefix of the
/// path that is a module with a file. A path into an ancestor of `module` counts as the
/// ancestor's child it re-exports the item from, and not at all for the ancestor's own
/// items: a folder's `mod.rs` declaring and re-exporting its files is its table of
/// contents, not a dependency.
fn modules_referred_to(module: &[String], source: &str) -> Vec<Vec<String>> {
    let code = code_of(source);
    let children = child_modules(&code);
    let mut found = Vec::new();
    for (at, _) in code.char_indices().filter(|&(at, _)| starts_a_path(&code, at)) {
        let word: String =
            code[at..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
        let known = ["crate", "self", "super"].contains(&word.as_str()) || children.contains(&word);
        if !known || !code[at + word.len()..].starts_with("::") {
            continue;
        }
        for path in paths_at(&code[at..]) {
            let Some(target) = resolve(module, &path) else { continue };
            let ancestor = target.len() < module.len() && module.starts_with(&target);
            if !ancestor {
                found.push(target);
                continue;
            }
            // Through the ancestor's `pub use child::…::item`, if the item is one.
            let full = absolute(module, &path);
            let Some(item) = full.get(target.len()) else { continue };
            let names: Vec<&str> = target.iter().map(String::as_str).collect();
            let Some(file) = module_file(&names) else { continue };
            let ancestor_source = std::fs::read_to_string(file).unwrap_or_default();
            let from = use_paths(&ancestor_source)
                .into_iter()
                .filter(|p| p.last() == Some(item))
                .find_map(|p| resolve(&target, &[vec!["self".to_string()], p].concat()));
            found.extend(from.filter(|m| m.len() > target.len()));
        }
    }
    found.retain(|m| m.as_slice() != module);
    found.sort();
    found.dedup();
    found
}

/// `path` as named in `module` (starting with `crate`, `self`, `super` or a child of
/// `module`), from the crate's root.
fn absolute(module: &[String], path: &[String]) -> Vec<String> {
    let mut base = module.to_vec();
    let mut segments = path.iter().peekable();
    if segments.next_if(|s| *s == "crate").is_some() {
        base.clear();
    } else if segments.next_if(|s| *s == "self").is_none() {
        while segments.next_if(|s| *s == "super").is_some() {
            base.pop();
        }
    }
    base.extend(segments.cloned());
    base
}

/// The module `path` (named in `module`) leads into.
fn resolve(module: &[String], path: &[String]) -> Option<Vec<String>> {
    module_prefix(&absolute(module, path))
}

/// Every pair of library modules that refer to each other, directly or through others
/// (`a → b → … → a`), as `a ⇄ b` with the shortest way back.
fn circles(graph: &std::collections::BTreeMap<Vec<String>, Vec<Vec<String>>>) -> Vec<String> {
    let name = |m: &[String]| m.join("::");
    let mut found = Vec::new();
    for (from, targets) in graph {
        for to in targets {
            // Breadth-first from `to` back to `from`.
            let mut previous = std::collections::BTreeMap::from([(to.clone(), to.clone())]);
            let mut queue = std::collections::VecDeque::from([to.clone()]);
            while let Some(at) = queue.pop_front() {
                if at == *from {
                    let mut way = vec![name(from)];
                    let mut step = from.clone();
                    while step != *to {
                        step = previous[&step].clone();
                        way.push(name(&step));
                    }
                    way.reverse();
                    found.push(format!("{} → {}", name(from), way.join(" → ")));
                    break;
                }
                for next in graph.get(&at).into_iter().flatten() {
                    if !previous.contains_key(next) {
                        previous.insert(next.clone(), at.clone());
                        queue.push_back(next.clone());
                    }
                }
            }
        }
    }
    found
}

#[test]
fn no_two_library_modules_depend_on_each_other() {
    let mut files = Vec::new();
    rust_files(&root().join("src"), &mut files);
    let graph: std::collections::BTreeMap<Vec<String>, Vec<Vec<String>>> = files
        .iter()
        .map(|file| {
            let module = module_of(file);
            let source = std::fs::read_to_string(file).unwrap_or_default();
            let refers = modules_referred_to(&module, &source);
            (module, refers)
        })
        .collect();
    let edges: usize = graph.values().map(Vec::len).sum();
    assert!(edges > 200, "only {edges} references found: is the parser still reading the code?");
    let found = circles(&graph);
    assert!(found.is_empty(), "modules that depend on each other:\n{}", found.join("\n"));
}

#[test]
fn the_circle_check_notices_a_circle() {
    let path = |p: &str| p.split("::").map(String::from).collect::<Vec<_>>();
    assert_eq!(
        paths_at("super::{types::{A, B}, chain::Chain, self};"),
        [
            path("super::types::A"),
            path("super::types::B"),
            path("super::chain::Chain"),
            path("super")
        ]
    );
    let view = path("geometry::contours::view");
    let refers = modules_referred_to(
        &view,
        "use super::chain::Chain;\nuse super::CurveKind;\nuse crate::io::{camera::Eye, mesh};\n\
         // crate::render\n#[cfg(test)]\nmod tests { use crate::learning::X; }",
    );
    // `super::CurveKind` is `geometry::contours`' re-export from `types`.
    let expected =
        ["geometry::contours::chain", "geometry::contours::types", "io::camera", "io::mesh"];
    assert_eq!(refers, expected.map(path));
    let graph = std::collections::BTreeMap::from([
        (path("a"), vec![path("b")]),
        (path("b"), vec![path("c")]),
        (path("c"), vec![path("a")]),
        (path("d"), vec![path("a")]),
    ]);
    assert_eq!(circles(&graph).len(), 3, "{:?}", circles(&graph));
}
