//! Writing files so that an interrupted run leaves either the old file or the new one.

use std::io::Write;
use std::path::Path;

/// Writes `contents` to `path` through a temporary file in the same directory and a rename.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("neolung-doc-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("a.txt");
/// neolung::fsutil::write_atomic(&p, b"hello").unwrap();
/// assert_eq!(std::fs::read(&p).unwrap(), b"hello");
/// ```
pub fn write_atomic(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Opens a journal of one record per line for appending: a new, empty one, or (`resume`) the
/// existing one with a last line cut short by a hard kill removed, so that appended records
/// start on a line of their own.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("neolung-doc-journal-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let p = dir.join("j.jsonl");
/// std::fs::write(&p, "{\"a\":1}\n{\"a\":").unwrap(); // the second record was cut short
/// let mut f = neolung::fsutil::open_journal(&p, true).unwrap();
/// std::io::Write::write_all(&mut f, b"{\"a\":2}\n").unwrap();
/// assert_eq!(std::fs::read_to_string(&p).unwrap(), "{\"a\":1}\n{\"a\":2}\n");
/// ```
pub fn open_journal(path: &Path, resume: bool) -> std::io::Result<std::fs::File> {
    if resume && let Ok(text) = std::fs::read(path) {
        let whole = text.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        if whole < text.len() {
            let f = std::fs::OpenOptions::new().write(true).open(path)?;
            f.set_len(whole as u64)?;
        }
    }
    std::fs::OpenOptions::new()
        .create(true)
        .append(resume)
        .write(true)
        .truncate(!resume)
        .open(path)
}
