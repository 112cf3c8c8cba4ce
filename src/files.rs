//! Files in and out. Inputs are checked before they are read — a regular file, no larger than
//! what its kind may be — and read with that cap, so `/dev/zero` or a 3 GB text file is an
//! error at once, not a hang or an exhausted memory. Outputs are written whole: a file goes to
//! a temporary name beside it and is renamed over the old one, and a plan's output set goes
//! to a temporary directory beside its `--out` that replaces the old set in one rename, so a
//! reader sees the old set or the new one and never a mix.

use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The most bytes a scenario (TOML) or parameter file (CSV) may have.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;
/// The most bytes a DEM file may have (the largest tiles are ~30 MB; GeoTIFF mosaics more).
pub const MAX_DEM_BYTES: u64 = 1 << 30;

/// Reads a regular file of at most `max` bytes; `what` names it in errors ("scenario", …).
pub fn read_input(path: &Path, what: &str, max: u64) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|err| Error::Read { path: path.to_path_buf(), err })?;
    if !meta.is_file() {
        let kind = if meta.is_dir() { "a directory" } else { "not a regular file (a device, pipe or socket)" };
        return Err(Error::Input {
            path: path.to_path_buf(),
            message: format!("the {what} is {kind}; give the path of a regular file"),
        });
    }
    if meta.len() > max {
        return Err(too_large(path, what, meta.len(), max));
    }
    let f = std::fs::File::open(path).map_err(|err| Error::Read { path: path.to_path_buf(), err })?;
    let mut out = Vec::with_capacity(meta.len() as usize);
    f.take(max + 1).read_to_end(&mut out).map_err(|err| Error::Read { path: path.to_path_buf(), err })?;
    if out.len() as u64 > max {
        return Err(too_large(path, what, out.len() as u64, max));
    }
    Ok(out)
}

fn too_large(path: &Path, what: &str, len: u64, max: u64) -> Error {
    Error::Input {
        path: path.to_path_buf(),
        message: format!("the {what} has {}, more than the {} a {what} may have", human(len), human(max)),
    }
}

/// A size in bytes for people: "3.2 GB".
pub fn human(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.1} kB", b / 1e3)
    } else {
        format!("{bytes} B")
    }
}

/// Reads a text input (UTF-8) of at most [`MAX_TEXT_BYTES`].
pub fn read_text(path: &Path, what: &str) -> Result<String> {
    let bytes = read_input(path, what, MAX_TEXT_BYTES)?;
    String::from_utf8(bytes).map_err(|e| Error::Input {
        path: path.to_path_buf(),
        message: format!(
            "the {what} is not UTF-8 text (byte {} is not); save it as UTF-8",
            e.utf8_error().valid_up_to()
        ),
    })
}

/// Writes a file whole: to a temporary name beside it, then renamed over it, so a reader never
/// sees half a file and a failure leaves the old one as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(format!(".tmp{}", std::process::id()));
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(|err| Error::Write { path: tmp.clone(), err })?;
    std::fs::rename(&tmp, path).map_err(|err| {
        let _ = std::fs::remove_file(&tmp);
        Error::Write { path: path.to_path_buf(), err }
    })
}

/// A set of output files that replaces the set in `dir` whole: the files are written into a
/// temporary directory beside `dir` ([`OutputSet::path`]) and [`OutputSet::commit`] swaps it
/// in (rename the old set aside, rename the new one in, remove the old). Dropped uncommitted,
/// the temporary directory is removed and `dir` is untouched.
pub struct OutputSet {
    dir: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl OutputSet {
    /// Prepares the set for `dir`. `owned` lists the names noe writes there: an existing
    /// `dir` holding anything else is refused (replacing it would delete that), before any
    /// work is done; so is one that cannot be written beside.
    pub fn begin(dir: &Path, owned: &[&str]) -> Result<Self> {
        if dir.exists() {
            let meta = std::fs::metadata(dir).map_err(|err| Error::Read { path: dir.to_path_buf(), err })?;
            if !meta.is_dir() {
                return Err(Error::Input {
                    path: dir.to_path_buf(),
                    message: "--out names a file; give a directory".into(),
                });
            }
            let entries = std::fs::read_dir(dir).map_err(|err| Error::Read { path: dir.to_path_buf(), err })?;
            let foreign: Vec<String> = entries
                .filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !owned.contains(&n.as_str()))
                .take(5)
                .collect();
            if !foreign.is_empty() {
                return Err(Error::Input {
                    path: dir.to_path_buf(),
                    message: format!(
                        "--out holds files noe did not write ({}); the output set replaces the directory whole, so give a new or empty directory",
                        foreign.join(", ")
                    ),
                });
            }
        }
        let name = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
        let parent = match dir.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let unwritable = |err: std::io::Error| Error::Input {
            path: dir.to_path_buf(),
            message: format!(
                "--out: cannot write beside it, in {}: {err}; give a directory that can be written",
                parent.display()
            ),
        };
        std::fs::create_dir_all(&parent).map_err(unwritable)?;
        let tmp = parent.join(format!(".{name}.noe-tmp{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp).map_err(unwritable)?;
        Ok(OutputSet { dir: dir.to_path_buf(), tmp, committed: false })
    }

    /// Where a file of the set is written before the commit.
    pub fn path(&self, name: &str) -> PathBuf {
        self.tmp.join(name)
    }

    /// The directory the set will have once committed.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Swaps the new set in for the old one.
    pub fn commit(mut self) -> Result<()> {
        let old = self.tmp.with_extension("old");
        let had_old = self.dir.exists();
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
            std::fs::rename(&self.dir, &old).map_err(|err| Error::Write { path: self.dir.clone(), err })?;
        }
        if let Err(err) = std::fs::rename(&self.tmp, &self.dir) {
            if had_old {
                let _ = std::fs::rename(&old, &self.dir);
            }
            return Err(Error::Write { path: self.dir.clone(), err });
        }
        self.committed = true;
        if had_old {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}
