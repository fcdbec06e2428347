//! The documentation works as written (issue 30): the README and the book in `docs/`.
//!
//! - Their commands run verbatim: every ```sh block of the README, then of the book's
//!   chapters in `docs/SUMMARY.md`'s order (except the two-command block, which is what CI
//!   itself runs), is executed by bash with `-euo pipefail` in one scratch directory laid out
//!   like a fresh checkout after `scripts/test.sh` (the `examples/` folder and the built
//!   binary at `target/release/human-perspective`, no `out/`), with the service started on a
//!   free port and `HP_URL` pointing at it. The reports' own commands, which run for tens
//!   of minutes, are plain ``` blocks: they record how a report was made.
//! - The book builds (`scripts/book.sh`, mdBook) without a warning, and every link and
//!   picture of its pages — and of the README — leads somewhere: a file that exists, and
//!   the heading its `#fragment` names.

#[path = "service/common/mod.rs"]
mod service_common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use service_common::Server;

/// The fenced blocks of `markdown` whose info string is `lang`, in order.
fn fenced_blocks(markdown: &str, lang: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in markdown.lines() {
        match (&mut current, line.trim_start().strip_prefix("```")) {
            (None, Some(info)) if info.trim() == lang => current = Some(String::new()),
            (Some(block), Some(_)) => {
                blocks.push(std::mem::take(block));
                current = None;
            }
            (Some(block), None) => {
                block.push_str(line);
                block.push('\n');
            }
            (None, _) => {}
        }
    }
    blocks
}

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The book's chapters, `docs/SUMMARY.md`'s links in order (paths relative to `docs/`).
fn book_chapters() -> Vec<String> {
    let summary = std::fs::read_to_string(format!("{ROOT}/docs/SUMMARY.md")).unwrap();
    summary
        .lines()
        .filter_map(|line| line.split_once("](")?.1.split_once(')').map(|(target, _)| target))
        .map(str::to_string)
        .collect()
}

/// The README followed by the book's chapters, as (name, text).
fn documentation() -> Vec<(String, String)> {
    let mut pages = vec![("README.md".to_string(), read(Path::new(ROOT).join("README.md")))];
    for chapter in book_chapters() {
        pages.push((format!("docs/{chapter}"), read(Path::new(ROOT).join("docs").join(&chapter))));
    }
    pages
}

fn read(path: impl AsRef<Path>) -> String {
    let path = path.as_ref();
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The scratch checkout: `examples/` and the binary where the README expects them.
fn scratch_checkout(dir: &Path) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::os::unix::fs::symlink(root.join("examples"), dir.join("examples")).unwrap();
    std::fs::create_dir_all(dir.join("target/release")).unwrap();
    std::os::unix::fs::symlink(
        env!("CARGO_BIN_EXE_human-perspective"),
        dir.join("target/release/human-perspective"),
    )
    .unwrap();
}

#[test]
fn the_documentations_commands_run_verbatim() {
    let blocks: Vec<(String, String)> = documentation()
        .into_iter()
        .flat_map(|(page, text)| {
            fenced_blocks(&text, "sh").into_iter().map(move |b| (page.clone(), b))
        })
        .filter(|(_, b)| !b.starts_with("./scripts/run.sh "))
        .collect();
    assert!(
        blocks.len() >= 7,
        "expected the documentation's command blocks, found {}",
        blocks.len()
    );
    for page in ["README.md", "docs/service.md", "docs/learning.md"] {
        assert!(blocks.iter().any(|(p, _)| p == page), "{page} has command blocks");
    }
    assert!(
        blocks.iter().any(|(_, b)| b.contains("/v1/training-jobs")),
        "the quick start with curl is among the blocks"
    );

    let dir = tempfile::tempdir().unwrap();
    scratch_checkout(dir.path());
    let server = Server::start(&dir.path().join("server-data"), &[]);
    for (k, (page, block)) in blocks.iter().enumerate() {
        let output = Command::new("bash")
            .args(["-euo", "pipefail", "-c", block])
            .current_dir(dir.path())
            .env("HP_URL", &server.base)
            .output()
            .expect("bash runs");
        let stdout = String::from_utf8_lossy(&output.stdout);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success(),
            "block {k} ({page}) failed ({}):\n{block}\n--- stdout\n{stdout}\n--- stderr\n{stderr}\n\
             --- server log\n{}",
            output.status,
            server.log()
        );
    }

    // What the blocks promise to make, and that each is what its name says.
    let out = dir.path().join("out");
    for svg in [
        "scene.svg",
        "sketch.svg",
        "match.svg",
        "render.svg",
        "az30.svg",
        "post.svg",
        "contours.svg",
    ] {
        let text = std::fs::read_to_string(out.join(svg))
            .unwrap_or_else(|e| panic!("out/{svg} was written: {e}"));
        assert!(text.contains("<svg") && text.contains("<path"), "out/{svg} is a drawing");
    }
    for json in ["scene.json", "truth.json", "render.json", "az-15.json", "turntable.json"] {
        let text = std::fs::read_to_string(out.join(json))
            .unwrap_or_else(|e| panic!("out/{json} was written: {e}"));
        let value: serde_json::Value = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("out/{json} is JSON: {e}\n{text}"));
        assert!(value.get("status").is_none(), "out/{json} is not a problem: {text}");
    }
    for name in ["az30.png", "render.png"] {
        let png = std::fs::read(out.join(name)).unwrap_or_else(|e| panic!("out/{name}: {e}"));
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "out/{name} is a picture");
    }
    let layered = std::fs::read_to_string(out.join("render-sketch.svg")).unwrap();
    assert!(layered.contains(r#"<g id="sketch""#), "the model's own sketch is drawn");
    for hpm in ["scene.hpm", "model.hpm"] {
        let bytes = std::fs::read(out.join(hpm)).unwrap_or_else(|e| panic!("out/{hpm}: {e}"));
        assert!(bytes.starts_with(b"HPM1\n"), "out/{hpm} is a model file");
    }
    server.kill();
}

#[test]
fn fenced_blocks_are_found_in_order() {
    let md = "text\n```sh\na\nb\n```\n```json\n{}\n```\n  ```sh\nc\n  ```\n";
    assert_eq!(fenced_blocks(md, "sh"), ["a\nb\n", "c\n"]);
    assert_eq!(fenced_blocks(md, "json"), ["{}\n"]);
}

/// The values of `attribute="…"` in `html`, in order.
fn attribute_values<'a>(html: &'a str, attribute: &str) -> Vec<&'a str> {
    let needle = format!(" {attribute}=\"");
    html.match_indices(&needle)
        .filter_map(|(at, _)| {
            let rest = &html[at + needle.len()..];
            rest.split_once('"').map(|(value, _)| value)
        })
        .collect()
}

/// A link to somewhere else (a scheme), which the offline check cannot follow.
fn is_external(target: &str) -> bool {
    target.split_once(':').is_some_and(|(scheme, _)| {
        !scheme.is_empty() && scheme.chars().all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
    })
}

/// Every `href` and `src` of every page of the built book: `(page, target)` where the
/// target's file or `#id` does not exist.
fn broken_links(book: &Path) -> Vec<(String, String)> {
    let mut pages: BTreeMap<PathBuf, String> = BTreeMap::new();
    let mut pending = vec![book.to_path_buf()];
    while let Some(dir) = pending.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "html") {
                let html = read(&path);
                pages.insert(path, html);
            }
        }
    }
    let ids: BTreeMap<&PathBuf, BTreeSet<&str>> = pages
        .iter()
        .map(|(path, html)| (path, attribute_values(html, "id").into_iter().collect()))
        .collect();
    let mut broken = Vec::new();
    for (page, html) in &pages {
        let links = attribute_values(html, "href").into_iter().chain(attribute_values(html, "src"));
        for target in links.filter(|t| !t.is_empty() && !is_external(t)) {
            let (file, fragment) = target.split_once('#').unwrap_or((target, ""));
            let file = file.split_once('?').map_or(file, |(f, _)| f);
            let mut resolved = match file.strip_prefix('/') {
                Some(from_root) => book.join(from_root), // 404.html's `<base href="/">`
                None if file.is_empty() => page.clone(),
                None => page.parent().unwrap().join(file),
            };
            if resolved.is_dir() {
                resolved = resolved.join("index.html");
            }
            let exists =
                resolved.is_file() && resolved.canonicalize().is_ok_and(|p| p.starts_with(book));
            let anchored = fragment.is_empty()
                || ids.get(&resolved).is_some_and(|ids| ids.contains(fragment))
                || resolved.extension().is_none_or(|e| e != "html");
            if !exists || !anchored {
                broken.push((
                    page.strip_prefix(book).unwrap().display().to_string(),
                    target.to_string(),
                ));
            }
        }
    }
    broken
}

#[test]
fn the_book_builds_and_its_links_lead_somewhere() {
    let chapters = book_chapters();
    let listed: BTreeSet<&str> = chapters.iter().map(String::as_str).collect();
    for entry in std::fs::read_dir(format!("{ROOT}/docs")).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().to_string();
        if name.ends_with(".md") && name != "SUMMARY.md" {
            assert!(
                listed.contains(name.as_str()),
                "docs/{name} is not in docs/SUMMARY.md: the book would hide it"
            );
        }
    }

    let dir = tempfile::tempdir().unwrap();
    let book = dir.path().join("book");
    let out =
        Command::new("bash").arg(format!("{ROOT}/scripts/book.sh")).arg(&book).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "scripts/book.sh failed:\n{stderr}");
    let warnings: Vec<&str> =
        stderr.lines().filter(|l| l.contains("WARN") || l.contains("ERROR")).collect();
    assert!(warnings.is_empty(), "mdBook warned:\n{}", warnings.join("\n"));
    let book = book.canonicalize().unwrap();
    for chapter in &chapters {
        let page = book.join(Path::new(chapter).with_extension("html"));
        assert!(page.is_file(), "the book has a page for {chapter}");
    }
    let broken = broken_links(&book);
    assert!(broken.is_empty(), "links of the book that lead nowhere (page, target): {broken:#?}");
}

/// GitHub's id of a heading: lower case, punctuation but `-` and `_` dropped, spaces `-`.
fn heading_id(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | ' '))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The ids of a Markdown text's headings (outside code blocks).
fn heading_ids(markdown: &str) -> BTreeSet<String> {
    let mut ids = BTreeSet::new();
    let mut in_fence = false;
    for line in markdown.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
        } else if let Some(heading) = line.strip_prefix('#').filter(|_| !in_fence) {
            ids.insert(heading_id(heading.trim_start_matches('#').trim()));
        }
    }
    ids
}

#[test]
fn the_readmes_links_lead_somewhere() {
    let readme = read(Path::new(ROOT).join("README.md"));
    let ids = heading_ids(&readme);
    let markdown_links =
        readme.match_indices("](").filter_map(|(at, _)| readme[at + 2..].split_once(')'));
    let html_links =
        attribute_values(&readme, "src").into_iter().chain(attribute_values(&readme, "href"));
    let targets: Vec<&str> = markdown_links.map(|(t, _)| t).chain(html_links).collect();
    assert!(targets.len() >= 5, "the README links to the book: {targets:?}");
    for target in targets.into_iter().filter(|t| !is_external(t)) {
        let (file, fragment) = target.split_once('#').unwrap_or((target, ""));
        if file.is_empty() {
            assert!(ids.contains(fragment), "README links to #{fragment}, which no heading is");
            continue;
        }
        let path = Path::new(ROOT).join(file);
        assert!(path.exists(), "README links to {target}, which does not exist");
        if !fragment.is_empty() && file.ends_with(".md") {
            let ids = heading_ids(&read(&path));
            assert!(ids.contains(fragment), "README links to {target}: {file} has no such heading");
        }
    }
}

#[test]
fn broken_links_are_found() {
    let dir = tempfile::tempdir().unwrap();
    let book = dir.path().canonicalize().unwrap();
    std::fs::write(
        book.join("a.html"),
        r#"<h1 id="top">A</h1><a href="b.html#there"></a><a href="a.html#top"></a>"#,
    )
    .unwrap();
    std::fs::write(
        book.join("b.html"),
        r#"<img src="pic.png"><a href="https://x.org/"></a><a href="a.html#gone"></a>"#,
    )
    .unwrap();
    let broken = broken_links(&book);
    let expected = [("a.html", "b.html#there"), ("b.html", "pic.png"), ("b.html", "a.html#gone")];
    let expected: Vec<(String, String)> =
        expected.iter().map(|(p, t)| (p.to_string(), t.to_string())).collect();
    assert_eq!(broken.iter().collect::<BTreeSet<_>>(), expected.iter().collect::<BTreeSet<_>>());
}
