//! `host experiment paper` as a user runs it: every experiment of the
//! paper, results.json twice the same, every acceptance check met by the
//! shipped parameters, a results page whose figures exist; bad controller
//! files refused.

use std::process::Command;

use e2e::{bin, Scratch};

fn paper(out: &std::path::Path, doc: &std::path::Path) -> std::process::Output {
    Command::new(bin("host"))
        .args(["experiment", "paper", "--out", out.to_str().unwrap(), "--doc", doc.to_str().unwrap()])
        .output()
        .unwrap()
}

#[test]
fn the_paper_experiments_are_deterministic_and_meet_the_acceptance_criteria() {
    let dir = Scratch::new("paper");
    let (a, b) = (dir.path("a"), dir.path("b"));
    let doc = dir.path("results.md");
    for out in [&a, &b] {
        let o = paper(out, &doc);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let json = std::fs::read_to_string(a.join("results.json")).unwrap();
    assert_eq!(json, std::fs::read_to_string(b.join("results.json")).unwrap(), "the same results twice");
    let r: serde_json::Value = serde_json::from_str(&json).unwrap();
    let checks = r["checks"].as_array().unwrap();
    assert!(checks.len() >= 10, "{} checks", checks.len());
    for c in checks {
        // A check either holds or says why the paper's number was given up.
        let given_up = c["given_up"].as_str().is_some_and(|why| !why.is_empty());
        assert!(c["pass"] == true || given_up, "{} measured {} against {}", c["name"], c["value"], c["bound"]);
    }
    // Only Table I's timing can be given up, and only while a GO signal shapes the step.
    let given_up: Vec<&str> =
        checks.iter().filter(|c| c.get("given_up").is_some()).map(|c| c["name"].as_str().unwrap()).collect();
    assert!(given_up.iter().all(|n| n.ends_with(" rise") || n.ends_with(" settling (20 % band)")), "{given_up:?}");
    assert_eq!(r["table1"].as_array().map(Vec::len), Some(3));
    // Every check says it restates a tuned number; the held-out suite is reported beside them.
    assert!(checks.iter().all(|c| c["restates_tuning"] == true));
    let held = r["held_out"].as_array().unwrap();
    // Both arms toward steps, then both toward a minimum-jerk reference.
    let arms: Vec<(&str, &str)> =
        held.iter().map(|h| (h["arm"].as_str().unwrap(), h["reference"]["shape"].as_str().unwrap())).collect();
    assert_eq!(arms, [("jaco", "step"), ("reacher", "step"), ("jaco", "min-jerk"), ("reacher", "min-jerk")]);
    assert!(held.iter().all(|h| h["summary"].as_array().map(Vec::len) == Some(4)), "four controllers per arm");
    assert!(a.join("suite_jaco").join("suite.json").exists());
    assert!(a.join("suite_reacher_min_jerk").join("suite.json").exists());
    assert_eq!(r["ablation"].as_array().map(Vec::len), Some(3));
    assert_eq!(r["resources"]["compartments"], 84);
    assert_eq!(r["resources"]["connections"], 102);
    assert_eq!(r["resources"]["cores"], 1);
    // The page links every figure, relative to itself, and each is a PNG.
    let page = std::fs::read_to_string(&doc).unwrap();
    for section in [
        "## 1. Table I",
        "## 2. Smoothness",
        "## 3. Ablation",
        "## 4. Human-like",
        "## 5. Jaco multi-point",
        "## 6. Resources",
        "## 7. Held-out movements",
        "## 8. Held-out movements toward a minimum-jerk reference",
    ] {
        assert!(page.contains(section), "{section}");
    }
    let links: Vec<&str> =
        page.split("](").skip(1).filter_map(|s| s.split(')').next()).filter(|l| l.ends_with(".png")).collect();
    assert!(links.len() >= 7, "{links:?}");
    for l in links {
        let bytes = std::fs::read(doc.parent().unwrap().join(l)).unwrap_or_else(|e| panic!("{l}: {e}"));
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n"), "{l}");
    }
    // The paper's checks all pass or are marked "not met" with the reason;
    // the held-out criteria are reported as they stand, pass or FAIL.
    let checks = &page[..page.find("## 1. Table I").unwrap()];
    assert!(checks.contains("| pass |") && !checks.contains("FAIL"), "{checks}");
    assert!(page.contains("| criterion (held out) | bound | snn-cpu | snn-chip |"));
}

#[test]
fn a_bad_controllers_file_is_refused_with_its_name() {
    let dir = Scratch::new("paperbad");
    let file = dir.path("bad.toml");
    let shipped = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../host/controllers.toml")).unwrap();
    std::fs::write(&file, shipped.replace("w_motor", "w_motr")).unwrap();
    let o = Command::new(bin("host"))
        .args(["experiment", "paper", "--no-doc", "--out", dir.path("o").to_str().unwrap()])
        .args(["--controllers", file.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml") && err.contains("w_motr"), "{err}");
}
