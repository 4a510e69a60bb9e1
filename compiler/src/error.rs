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
    /// The location of byte `offset` in `text` (scans the text; for many
    /// lookups in one file use [`Lines`]).
    pub fn at(file: &Path, text: &str, offset: usize) -> Self {
        Lines::new(text).loc(file, offset)
    }
}

/// Where each line of a text starts, so that a byte offset becomes a line
/// and column without rescanning the text.
pub struct Lines<'a> {
    text: &'a str,
    starts: Vec<usize>,
}

impl<'a> Lines<'a> {
    /// Indexes `text`.
    pub fn new(text: &'a str) -> Self {
        let starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        Lines { text, starts }
    }

    /// The location of byte `offset` (1-based line and column in characters).
    pub fn loc(&self, file: &Path, offset: usize) -> Loc {
        let mut end = offset.min(self.text.len());
        while !self.text.is_char_boundary(end) {
            end -= 1;
        }
        let line = self.starts.partition_point(|&s| s <= end);
        let start = self.starts[line - 1];
        let column = self.text[start..end].chars().count() + 1;
        Loc { file: file.to_path_buf(), line, column }
    }
}

impl fmt::Display for Loc {
    /// `file:line:column`, or just `file` for the file as a whole (line 0).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            return write!(f, "{}", self.file.display());
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_become_lines_and_columns() {
        let text = "a\nbé c\n\nd";
        let at = |o| {
            let l = Lines::new(text).loc(Path::new("f"), o);
            (l.line, l.column)
        };
        assert_eq!(at(0), (1, 1));
        assert_eq!(at(2), (2, 1));
        assert_eq!(at(5), (2, 3), "é is one character of two bytes");
        assert_eq!(at(4), (2, 2), "inside é: the character's start");
        assert_eq!(at(9), (4, 1));
        assert_eq!(at(99), (4, 2), "past the end: the end");
    }
}
