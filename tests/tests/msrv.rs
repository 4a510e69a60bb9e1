//! The workspace's `rust-version` is what the code really needs: at least
//! the newest `rust-version` any dependency declares.

use std::process::Command;

/// `1.89` and `1.89.0` alike, as (major, minor, patch).
fn version(v: &str) -> [u64; 3] {
    let mut parts = v.split('.').map(|p| p.parse().unwrap_or(0));
    std::array::from_fn(|_| parts.next().unwrap_or(0))
}

#[test]
fn rust_version_covers_every_dependency() {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The dependencies this machine builds (others may not be downloaded).
    let rustc = Command::new("rustc").arg("-vV").output().unwrap();
    let info = String::from_utf8_lossy(&rustc.stdout);
    let host = info.lines().find_map(|l| l.strip_prefix("host: ")).unwrap().to_string();
    let o = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--locked", "--offline", "--filter-platform", &host])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let members: Vec<&str> =
        meta["workspace_members"].as_array().unwrap().iter().map(|m| m.as_str().unwrap()).collect();
    let (mut ours, mut needed) = (Vec::new(), ([0, 0, 0], String::new()));
    for p in meta["packages"].as_array().unwrap() {
        let Some(rv) = p["rust_version"].as_str() else { continue };
        if members.contains(&p["id"].as_str().unwrap()) {
            ours.push((p["name"].as_str().unwrap().to_string(), version(rv)));
        } else if version(rv) > needed.0 {
            needed = (version(rv), format!("{} {}", p["name"].as_str().unwrap(), p["version"].as_str().unwrap()));
        }
    }
    assert!(!ours.is_empty());
    for (name, v) in ours {
        assert!(v >= needed.0, "{name} declares rust-version {v:?} but {} needs {:?}", needed.1, needed.0);
    }
}
