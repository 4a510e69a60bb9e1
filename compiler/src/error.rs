//! Netlist errors: every one names the file, the line and column, the
//! element and the rule it broke.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a netlist file something is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Loc {
    /// The file.
    pub file: PathBuf,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
}

impl Loc {
    /// The location of byte `offset` in `text`.
    pub fn at(file: &Path, text: &str, offset: usize) -> Self {
        let mut end = offset.min(text.len());
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        let before = &text[..end];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        Loc { file: file.to_path_buf(), line, column }
    }
}

impl fmt::Display for Loc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.column)
    }
}

/// A netlist that cannot be compiled.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{loc}: {element}{sep}{rule}", sep = if element.is_empty() { "" } else { ": " })]
pub struct NetlistError {
    /// Where.
    pub loc: Loc,
    /// The culprit, e.g. `population 'e'` or `connection 3`.
    pub element: String,
    /// The rule it broke, as a sentence.
    pub rule: String,
}

impl NetlistError {
    /// An error at `loc`.
    pub fn new(loc: &Loc, element: impl Into<String>, rule: impl Into<String>) -> Self {
        NetlistError { loc: loc.clone(), element: element.into(), rule: rule.into() }
    }
}
