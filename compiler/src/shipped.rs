//! The paper's controllers, built into the binaries so that they work
//! wherever they are installed: `compiler/netlists/` at build time.
//! `netlist shipped -o DIR` writes them out to read or change.

use std::path::{Path, PathBuf};

use crate::netlist::{self, Network};
use crate::{Compiled, NetlistError};

/// Every shipped netlist file: (file name, text).
pub const FILES: [(&str, &str); 4] = [
    ("one_joint.toml", include_str!("../netlists/one_joint.toml")),
    ("reacher_joint.toml", include_str!("../netlists/reacher_joint.toml")),
    ("reacher.toml", include_str!("../netlists/reacher.toml")),
    ("jaco.toml", include_str!("../netlists/jaco.toml")),
];

/// The directory the shipped files appear to live in (in error messages).
pub const DIR: &str = "<shipped>";

/// The shipped netlists' names (`jaco`, …).
pub fn names() -> impl Iterator<Item = &'static str> {
    FILES.iter().map(|(f, _)| f.trim_end_matches(".toml"))
}

/// The shipped file at `path` (`<shipped>/NAME.toml`).
fn read(path: &Path) -> std::io::Result<Vec<u8>> {
    let in_dir = path.parent() == Some(Path::new(DIR));
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    match FILES.iter().find(|(f, _)| in_dir && *f == name) {
        Some((_, text)) => Ok(text.as_bytes().to_vec()),
        None => Err(std::io::Error::new(std::io::ErrorKind::NotFound, "not a shipped netlist")),
    }
}

/// The path a shipped netlist is known by.
pub fn path(name: &str) -> PathBuf {
    Path::new(DIR).join(format!("{name}.toml"))
}

/// Resolves the shipped netlist `name` (`jaco`, `reacher`, `one_joint`).
pub fn load(name: &str) -> Result<Network, NetlistError> {
    netlist::load_with(&path(name), &read)
}

/// Compiles the shipped netlist `name`.
pub fn compile(name: &str) -> Result<Compiled, NetlistError> {
    crate::compile(&load(name)?)
}

/// Writes every shipped file into `dir` (created if missing).
pub fn write_all(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    FILES
        .iter()
        .map(|(name, text)| {
            let p = dir.join(name);
            std::fs::write(&p, text).map(|_| p)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_copies_compile_like_the_files() {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("netlists");
        for name in names() {
            let built_in = compile(name).unwrap();
            let file = crate::compile_file(&src.join(format!("{name}.toml"))).unwrap();
            assert_eq!(built_in.image, file.image, "{name}");
        }
        let e = load("nope").unwrap_err();
        assert!(e.to_string().starts_with("<shipped>/nope.toml"), "{e}");
    }
}
