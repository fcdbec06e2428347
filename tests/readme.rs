//! The README's commands run verbatim: every ```sh block (except the two-command block,
//! which is what CI itself runs) is executed in order by bash with `-euo pipefail`, in a
//! scratch directory laid out like a fresh checkout after `scripts/test.sh` (the
//! `examples/` folder and the built binary at `target/release/human-perspective`, no
//! `out/`), with the service started on a free port and `HP_URL` pointing at it.

#[path = "service/common/mod.rs"]
mod service_common;

use std::path::Path;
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
fn the_readme_commands_run_verbatim() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("README.md is readable");
    let blocks: Vec<String> = fenced_blocks(&readme, "sh")
        .into_iter()
        .filter(|b| !b.contains("./scripts/run.sh"))
        .collect();
    assert!(blocks.len() >= 4, "expected the README's command blocks, found {}", blocks.len());
    assert!(
        blocks.iter().any(|b| b.contains("/v1/training-jobs")),
        "the quick start with curl is among the blocks"
    );

    let dir = tempfile::tempdir().unwrap();
    scratch_checkout(dir.path());
    let server = Server::start(&dir.path().join("server-data"), &[]);
    for (k, block) in blocks.iter().enumerate() {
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
            "README block {k} failed ({}):\n{block}\n--- stdout\n{stdout}\n--- stderr\n{stderr}\n\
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
