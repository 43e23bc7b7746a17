//! Shared pieces of the fuzz targets: the parsers read paths, so each input is written to a
//! file in a per-process temporary directory first.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The per-process scratch directory (removed by the OS's temp cleaning, not by us: libFuzzer
/// exits without running destructors).
pub fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("adacred-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    })
}

/// Writes `data` to `scratch()/name` and calls `f` with the path.
pub fn with_file(name: &str, data: &[u8], f: impl FnOnce(&Path)) {
    let p = scratch().join(name);
    std::fs::write(&p, data).unwrap();
    f(&p);
}

/// Every rejection must name the file it is about: the property the targets check beyond
/// "no panic".
pub fn assert_names_file(msg: &str, file: &Path) {
    let name = file.file_name().unwrap().to_string_lossy();
    assert!(msg.contains(name.as_ref()), "error does not name {name}: {msg}");
}
