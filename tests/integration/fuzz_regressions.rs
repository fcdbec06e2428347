//! Replays every input the fuzzers ever failed on (`tests/fuzz-regressions/<target>/`, where
//! `<target>` names a `cargo fuzz` target) through the same code the fuzz target runs
//! (`fuzz/harness.rs`), each in a child process with an address-space cap and a wall-time
//! budget: an input passes when its reader returns (an error is fine) within both. A panic,
//! an abort (a failed allocation past the cap, a stack overflow), a kill or a timeout fails,
//! and the failure names the file and what the child printed.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[path = "../../fuzz/harness.rs"]
mod harness;

/// Set in a child: `<target>:<path>` of the one input it replays.
const CHILD_ENV: &str = "HP_FUZZ_REPLAY";
/// This test's name as libtest filters it, for the children to run only it.
const THIS_TEST: &str = "fuzz_regressions::every_fuzz_regression_returns_within_its_budget";
/// The child's address space (`ulimit -v`), with glibc's arenas capped (`MALLOC_ARENA_MAX`)
/// so that the machine's core count does not change it. This binary with libtorch loaded
/// replays every seed within 1 GiB; the fuzzers cap resident memory at 1 GiB.
const ADDRESS_SPACE_KIB: u64 = 1280 * 1024;
/// Generous next to the fuzzers' 5 s, for slower machines: far below "runs for minutes".
const TIME_BUDGET: Duration = Duration::from_secs(30);

fn corpus_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-regressions")
}

/// Every `(target, file)` in the corpus; a directory that names no target is an error, so a
/// misspelt one cannot go unreplayed.
fn corpus() -> Vec<(String, PathBuf)> {
    let mut inputs = Vec::new();
    for dir in std::fs::read_dir(corpus_root()).expect("the corpus directory exists") {
        let dir = dir.expect("readable corpus entry").path();
        if !dir.is_dir() {
            assert_eq!(dir.file_name().unwrap(), "README.md", "stray file {}", dir.display());
            continue;
        }
        let target = dir.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            harness::TARGETS.iter().any(|(name, _)| *name == target),
            "{} names no fuzz target (fuzz/harness.rs TARGETS)",
            dir.display()
        );
        for file in std::fs::read_dir(&dir).expect("readable target directory") {
            inputs.push((target.clone(), file.expect("readable corpus file").path()));
        }
    }
    inputs.sort();
    inputs
}

/// In a child: runs the one input through its target's harness.
fn replay_here(spec: &str) {
    let (target, path) = spec.split_once(':').expect("HP_FUZZ_REPLAY is target:path");
    let data = std::fs::read(path).expect("the input is readable");
    let (_, body) = harness::TARGETS.iter().find(|(name, _)| *name == target).expect("target");
    body(&data);
}

/// Replays one input in a child; `Err` says how it failed.
fn replay_in_child(target: &str, path: &Path) -> Result<(), String> {
    let exe = std::env::current_exe().expect("the test binary's path");
    let mut log = tempfile::tempfile().expect("a temporary file for the child's output");
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {ADDRESS_SPACE_KIB} && exec \"$0\" \"$@\""))
        .arg(exe)
        .args([THIS_TEST, "--exact", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, format!("{target}:{}", path.display()))
        .env("MALLOC_ARENA_MAX", "2")
        .stdin(Stdio::null())
        .stdout(log.try_clone().expect("the log's handle"))
        .stderr(log.try_clone().expect("the log's handle"))
        .spawn()
        .expect("the test binary runs");
    let start = Instant::now();
    let outcome = loop {
        if let Some(status) = child.try_wait().expect("the child's status") {
            break if status.success() { Ok(()) } else { Err(format!("exited with {status}")) };
        }
        if start.elapsed() > TIME_BUDGET {
            child.kill().expect("the child can be killed");
            child.wait().expect("the killed child is reaped");
            break Err(format!("still running after {TIME_BUDGET:?} (killed)"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    outcome.map_err(|reason| {
        use std::io::{Read, Seek};
        let mut output = String::new();
        log.rewind().expect("the log rewinds");
        log.read_to_string(&mut output).expect("the log reads");
        let tail: Vec<&str> = output.lines().rev().take(15).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        format!("{reason}; its output ends:\n    {}", tail.join("\n    "))
    })
}

#[test]
fn every_fuzz_regression_returns_within_its_budget() {
    if let Ok(spec) = std::env::var(CHILD_ENV) {
        replay_here(&spec);
        return;
    }
    let inputs = corpus();
    assert!(!inputs.is_empty(), "the regression corpus is empty");
    let failures: Vec<String> = inputs
        .iter()
        .filter_map(|(target, path)| {
            replay_in_child(target, path).err().map(|e| format!("{target} {}: {e}", path.display()))
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} of {} fuzz regressions failed (cap {} MiB address space, {TIME_BUDGET:?}):\n{}",
        failures.len(),
        inputs.len(),
        ADDRESS_SPACE_KIB >> 10,
        failures.join("\n")
    );
}
