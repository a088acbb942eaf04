//! The parameter file on disk (`autopilot --params FILE`): read once at start, rewritten whole
//! whenever a ground station sets a parameter, so values survive a restart as they do in an
//! autopilot's EEPROM. The format is MAVProxy's `.parm` (`param save`/`param load` read the same
//! file). Writes go to a temporary file renamed over the old one, so a crash never leaves half a file.

use flight::params::Params;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct ParamFile {
    path: PathBuf,
}

impl ParamFile {
    /// Open `path` and apply it to the defaults. A file that does not exist yet is not an error: the
    /// defaults fly and the first set creates it. A file that cannot be read or parsed is.
    pub fn open(path: &Path) -> Result<(ParamFile, Params, Option<usize>), String> {
        let mut params = Params::default();
        let loaded = match std::fs::read_to_string(path) {
            Ok(text) => Some(
                params
                    .load_parm(&text)
                    .map_err(|e| format!("parameter file {}: {e}", path.display()))?,
            ),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => {
                return Err(format!(
                    "cannot read parameter file {}: {e}",
                    path.display()
                ))
            }
        };
        Ok((
            ParamFile {
                path: path.to_path_buf(),
            },
            params,
            loaded,
        ))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn save(&self, params: &Params) -> Result<(), String> {
        let tmp = self.path.with_extension("parm.tmp");
        std::fs::write(&tmp, params.to_parm())
            .and_then(|_| std::fs::rename(&tmp, &self.path))
            .map_err(|e| format!("cannot write {}: {e}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flight::params::SER_W;

    #[test]
    fn a_missing_file_starts_from_defaults_and_a_save_is_read_back() {
        let dir = std::env::temp_dir().join(format!("marq-parm-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("marq.parm");
        let _ = std::fs::remove_file(&path);
        let (file, mut p, loaded) = ParamFile::open(&path).unwrap();
        assert_eq!((loaded, p.get(SER_W)), (None, 0.5));
        p.set_saved(SER_W, 0.75).unwrap();
        file.save(&p).unwrap();
        let (_, q, loaded) = ParamFile::open(&path).unwrap();
        assert_eq!((loaded, q.get(SER_W)), (Some(p.len()), 0.75));
        std::fs::write(&path, "SER_W 3\n").unwrap();
        let e = ParamFile::open(&path).unwrap_err();
        assert!(e.contains("marq.parm: line 1: SER_W refused"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
