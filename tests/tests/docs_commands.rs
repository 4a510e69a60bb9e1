//! Every runnable example in README.md and docs/ (the ```sh blocks) runs as
//! written, from a directory outside the checkout, with the workspace's
//! binaries first on PATH, as after the README's install line. `cargo`
//! lines are the checkout's own commands and are left out; ```text blocks
//! are synopses, not commands.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use e2e::{bin, Scratch};

/// The ```sh blocks of a Markdown file, in order.
fn sh_blocks(text: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        match (&mut current, line.trim_end()) {
            (None, "```sh") => current = Some(String::new()),
            (Some(b), "```") => {
                blocks.push(std::mem::take(b));
                current = None;
            }
            (Some(b), l) if !l.trim_start().starts_with("cargo ") => {
                b.push_str(l);
                b.push('\n');
            }
            _ => {}
        }
    }
    blocks
}

fn pages() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut pages = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
}

#[test]
fn every_documented_command_runs_as_written_outside_the_checkout() {
    let bin_dir = bin("host").parent().unwrap().to_path_buf();
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let mut ran = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        let name = page.file_name().unwrap().to_string_lossy().to_string();
        let dir = Scratch::new(&format!("docs-{name}"));
        for block in sh_blocks(&text).iter().filter(|b| !b.trim().is_empty()) {
            let mut child = Command::new("bash")
                .args(["-e", "-c", block])
                .current_dir(dir.path(""))
                .env("PATH", &path)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            let start = Instant::now();
            let status = loop {
                if let Some(s) = child.try_wait().unwrap() {
                    break s;
                }
                if start.elapsed() > Duration::from_secs(120) {
                    let _ = child.kill();
                    panic!("{name}: this block ran for 2 minutes:\n{block}");
                }
                std::thread::sleep(Duration::from_millis(20));
            };
            let err = child.wait_with_output().unwrap().stderr;
            assert!(status.success(), "{name}: this block failed:\n{block}\n{}", String::from_utf8_lossy(&err));
            ran += 1;
        }
    }
    assert!(ran >= 7, "only {ran} blocks found");
}

#[test]
fn sh_blocks_are_found_and_cargo_lines_left_out() {
    let blocks = sh_blocks("x\n```sh\ncargo test\nnetlist shipped -o n\n```\n```text\nhost run [--x]\n```\n");
    assert_eq!(blocks, ["netlist shipped -o n\n"]);
}
