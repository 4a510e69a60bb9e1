//! Reading input files within bounds: a regular file (not a FIFO or a
//! device, which could block or never end) no larger than its kind allows,
//! checked before a byte is read.

use std::io::{Error, ErrorKind};
use std::path::Path;

/// The bytes of `path`, refused if it is not a regular file or holds more
/// than `limit` bytes; `kind` names what such a file is, for the message.
pub fn read_bounded(path: &Path, limit: u64, kind: &str) -> std::io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    if meta.len() > limit {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("{} bytes, over the {limit} bytes of {kind}", meta.len()),
        ));
    }
    std::fs::read(path)
}

/// [`read_bounded`], as UTF-8 text.
pub fn read_text_bounded(path: &Path, limit: u64, kind: &str) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, limit, kind)?).map_err(|e| Error::new(ErrorKind::InvalidData, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_and_oversized_files_are_refused_before_reading() {
        let e = read_bounded(Path::new("/dev/zero"), 10, "a test file").unwrap_err();
        assert_eq!(e.to_string(), "not a regular file");
        let path = std::env::temp_dir().join(format!("chipemu-files-{}", std::process::id()));
        std::fs::write(&path, [0u8; 11]).unwrap();
        let e = read_bounded(&path, 10, "a test file").unwrap_err();
        assert_eq!(e.to_string(), "11 bytes, over the 10 bytes of a test file");
        assert_eq!(read_bounded(&path, 11, "a test file").unwrap().len(), 11);
        std::fs::remove_file(path).unwrap();
    }
}
