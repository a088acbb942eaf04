//! Writing artefacts: JSON and CSV files written atomically (to a temporary name, then renamed), so a
//! failed or interrupted command never leaves a half-written result behind. Errors are one line that
//! names the path.

use serde::Serialize;
use std::fs;
use std::io::Write;
use std::path::Path;

/// Where a command writes when not told (`--out`): `runs/<command>-<UTC time>/`, so looking at
/// results never rewrites the shipped `docs/` and `models/` (only `policy report` and training with
/// an explicit `--out` write there).
pub fn run_dir(command: &str) -> std::path::PathBuf {
    let stamp = marq_cli::utc_stamp_now();
    Path::new("runs").join(format!("{command}-{stamp}"))
}

/// Write `bytes` to `path` atomically, creating the parent directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let tmp = path.with_extension(format!(
        "{}.partial",
        path.extension().and_then(|e| e.to_str()).unwrap_or("tmp")
    ));
    let mut f =
        fs::File::create(&tmp).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    fs::rename(&tmp, path).map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Pretty JSON of `value` to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), String> {
    let mut text = serde_json::to_string_pretty(value)
        .map_err(|e| format!("cannot encode {}: {e}", path.display()))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// A CSV with a header row; each row is already formatted as fields.
pub fn write_csv(
    path: &Path,
    header: &[&str],
    rows: impl IntoIterator<Item = Vec<String>>,
) -> Result<(), String> {
    let mut text = header.join(",");
    text.push('\n');
    for row in rows {
        text.push_str(&row.join(","));
        text.push('\n');
    }
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_leave_no_partial_file_and_errors_name_the_path() {
        let dir = std::env::temp_dir().join(format!("marq-output-{}", std::process::id()));
        let p = dir.join("sub/x.csv");
        write_csv(&p, &["a", "b"], vec![vec!["1".into(), "2".into()]]).unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "a,b\n1,2\n");
        assert!(!dir.join("sub/x.csv.partial").exists());
        let e = write_json(Path::new("/proc/no-such/x.json"), &1).unwrap_err();
        assert!(e.contains("/proc/no-such"), "{e}");
    }
}
