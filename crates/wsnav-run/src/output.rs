//! Outputs that never destroy data, for every face.
//!
//! Before anything is opened for writing, every output path is resolved (symbolic links
//! followed, `..` and `.` taken out, against the working directory) and checked against every
//! input and every other output ([`OutputPlan::check`]): two names of one file (the same
//! resolved path, or the same device and inode where the file exists: a hard link) are an
//! [`OutputError::Clash`] naming both, and nothing is written.
//!
//! Every output is then written to a temporary file in the folder of its resolved path
//! ([`Staged`]) and renamed into place when complete ([`Staged::commit`]): a run that fails or
//! is interrupted leaves the file it would have replaced as it was (and at worst a hidden
//! `.NAME.wsnav-*.tmp` beside it, removed when the run ends normally).

use std::fs::File;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::ErrorClass;

/// Why outputs cannot be written.
#[derive(Debug)]
#[non_exhaustive]
pub enum OutputError {
    /// An output is another input or output under a second name.
    Clash {
        /// The option that names the output (`--csv`).
        output: String,
        /// Its path as given.
        output_path: PathBuf,
        /// The input or output it is (`--can`, `--events`).
        other: String,
        /// Its path as given.
        other_path: PathBuf,
        /// Both resolve to this file.
        resolved: PathBuf,
    },
    /// An output path names a directory (or its folder is not one).
    NotAFile {
        /// The option.
        output: String,
        /// The path.
        path: PathBuf,
        /// What it is instead.
        what: &'static str,
    },
    /// The operating system refused to create, write or rename an output.
    Io {
        /// The file.
        file: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The cause.
        source: std::io::Error,
    },
}

impl OutputError {
    /// Clashes and directories are usage errors; the rest happen at run time.
    pub fn class(&self) -> ErrorClass {
        match self {
            Self::Clash { .. } | Self::NotAFile { .. } => ErrorClass::Usage,
            Self::Io { .. } => ErrorClass::Runtime,
        }
    }
}

impl core::fmt::Display for OutputError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Clash { output, output_path, other, other_path, resolved } => {
                write!(f, "{output} {} is {other} {}", output_path.display(), other_path.display())?;
                if resolved != output_path || resolved != other_path {
                    write!(f, " (both are {})", resolved.display())?;
                }
                f.write_str(": nothing written; give the output another name")
            }
            Self::NotAFile { output, path, what } => {
                write!(f, "{output} {}: {what}, not a file to write", path.display())
            }
            Self::Io { file, action, source } => write!(f, "{}: cannot {action}: {source}", file.display()),
        }
    }
}

/// The OS error's text is in the message: no cause beside it.
impl std::error::Error for OutputError {}

/// A path with `.` and `..` taken out lexically (after symbolic links were resolved where they
/// exist: see [`resolve`]).
fn normalise(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// The file a path names: symbolic links followed (a dangling link: its target, as creating the
/// file would), `..` taken out, relative paths against the working directory. Paths whose
/// folders do not exist yet are resolved as far as they exist.
pub fn resolve(path: &Path) -> PathBuf {
    resolve_depth(path, 0)
}

fn resolve_depth(path: &Path, depth: usize) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().map_or_else(|_| path.to_path_buf(), |d| d.join(path))
    };
    if let Ok(p) = std::fs::canonicalize(&absolute) {
        return p;
    }
    if depth < 40
        && let Ok(meta) = std::fs::symlink_metadata(&absolute)
        && meta.file_type().is_symlink()
        && let Ok(target) = std::fs::read_link(&absolute)
    {
        let parent = absolute.parent().unwrap_or(Path::new("/"));
        return resolve_depth(&parent.join(target), depth + 1);
    }
    match (absolute.parent(), absolute.file_name()) {
        (Some(parent), Some(name)) if parent != absolute => resolve_depth(parent, depth + 1).join(name),
        _ => normalise(&absolute),
    }
}

/// The device and inode of an existing file (hard links share them).
#[cfg(unix)]
fn identity(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt as _;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn identity(_path: &Path) -> Option<(u64, u64)> {
    None
}

/// One path of a plan: what names it, as given, and the file it is.
#[derive(Clone, Debug)]
struct Entry {
    option: String,
    given: PathBuf,
    resolved: PathBuf,
    id: Option<(u64, u64)>,
}

impl Entry {
    fn new(option: &str, given: &Path) -> Self {
        let resolved = resolve(given);
        Self { option: option.to_owned(), given: given.to_path_buf(), id: identity(&resolved), resolved }
    }

    fn same_file(&self, other: &Self) -> bool {
        self.resolved == other.resolved || (self.id.is_some() && self.id == other.id)
    }
}

/// The inputs and outputs of a run, checked before anything is written.
#[derive(Clone, Debug, Default)]
pub struct OutputPlan {
    inputs: Vec<Entry>,
    outputs: Vec<Entry>,
}

impl OutputPlan {
    /// An empty plan.
    pub fn new() -> Self {
        Self::default()
    }

    /// An input, named by `option` in messages (`log`, `--can`, `--truth`).
    pub fn input(&mut self, option: &str, path: &Path) -> &mut Self {
        self.inputs.push(Entry::new(option, path));
        self
    }

    /// An output file, named by `option` in messages.
    pub fn output(&mut self, option: &str, path: &Path) -> &mut Self {
        self.outputs.push(Entry::new(option, path));
        self
    }

    /// Every output against every input and every other output; a directory as an output is
    /// refused too. The first problem found.
    pub fn check(&self) -> Result<(), OutputError> {
        for (i, out) in self.outputs.iter().enumerate() {
            if out.resolved.is_dir() {
                return Err(OutputError::NotAFile {
                    output: out.option.clone(),
                    path: out.given.clone(),
                    what: "a directory",
                });
            }
            let clash = |other: &Entry| OutputError::Clash {
                output: out.option.clone(),
                output_path: out.given.clone(),
                other: other.option.clone(),
                other_path: other.given.clone(),
                resolved: out.resolved.clone(),
            };
            if let Some(input) = self.inputs.iter().find(|input| out.same_file(input)) {
                return Err(clash(input));
            }
            if let Some(other) = self.outputs[..i].iter().find(|o| out.same_file(o)) {
                return Err(clash(other));
            }
        }
        Ok(())
    }

    /// The resolved path of the output named by `option` (the file a staged write replaces).
    pub fn resolved(&self, option: &str) -> Option<&Path> {
        self.outputs.iter().find(|o| o.option == option).map(|o| o.resolved.as_path())
    }
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A file being written under a temporary name in its folder, renamed into place by
/// [`Staged::commit`]; dropped without a commit, it is removed and the file it would have
/// replaced stays as it was.
#[derive(Debug)]
pub struct Staged {
    /// The file it becomes (resolved: a symbolic link is written through, not replaced).
    target: PathBuf,
    /// The name given, for messages.
    name: PathBuf,
    temp: PathBuf,
    file: Option<File>,
}

impl Staged {
    /// Start writing `path` (resolved here: see [`resolve`]).
    pub fn create(path: &Path) -> Result<Self, OutputError> {
        let target = resolve(path);
        let dir = target.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        let base = target.file_name().map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = dir.join(format!(".{base}.wsnav-{}-{n}.tmp", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .read(true)
            .create_new(true)
            .open(&temp)
            .map_err(|source| OutputError::Io { file: path.to_path_buf(), action: "create", source })?;
        Ok(Self { target, name: path.to_path_buf(), temp, file: Some(file) })
    }

    /// The open file (a second handle on the same open file: writes through either land in it).
    pub fn file(&self) -> Result<File, OutputError> {
        let f = self.file.as_ref().ok_or_else(|| OutputError::Io {
            file: self.name.clone(),
            action: "write",
            source: std::io::Error::other("already committed"),
        })?;
        f.try_clone().map_err(|source| OutputError::Io { file: self.name.clone(), action: "write", source })
    }

    /// The name it was given.
    pub fn name(&self) -> &Path {
        &self.name
    }

    /// Flush and rename into place.
    pub fn commit(mut self) -> Result<(), OutputError> {
        let err = |action, source| OutputError::Io { file: self.name.clone(), action, source };
        if let Some(mut f) = self.file.take() {
            f.flush().map_err(|e| err("write", e))?;
        }
        std::fs::rename(&self.temp, &self.target).map_err(|e| err("rename into place", e))
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}

/// Write `bytes` to `path` through a [`Staged`] file: all of it, or the old file untouched.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let staged = Staged::create(path)?;
    let mut f = staged.file()?;
    f.write_all(bytes).map_err(|source| OutputError::Io {
        file: path.to_path_buf(),
        action: "write",
        source,
    })?;
    staged.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("wsnav-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn links_and_dots_name_the_same_file() {
        let d = temp_dir("links");
        let log = d.join("drive.mcap");
        std::fs::write(&log, b"log").unwrap();
        let mut plan = OutputPlan::new();
        plan.input("log", &log).output("--csv", &d.join("sub/../drive.mcap"));
        std::fs::create_dir_all(d.join("sub")).unwrap();
        let e = plan.check().unwrap_err().to_string();
        assert!(e.contains("--csv") && e.contains("is log") && e.contains("nothing written"), "{e}");
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&log, d.join("link.csv")).unwrap();
            std::fs::hard_link(&log, d.join("hard.csv")).unwrap();
            std::os::unix::fs::symlink(d.join("nowhere.csv"), d.join("dangling.csv")).unwrap();
            for name in ["link.csv", "hard.csv"] {
                let mut plan = OutputPlan::new();
                plan.input("log", &log).output("--csv", &d.join(name));
                assert!(matches!(plan.check(), Err(OutputError::Clash { .. })), "{name}");
            }
            // A dangling link is the file it would create.
            let mut plan = OutputPlan::new();
            plan.output("--csv", &d.join("dangling.csv")).output("--events", &d.join("nowhere.csv"));
            assert!(plan.check().unwrap_err().to_string().contains("--events"));
        }
        let mut plan = OutputPlan::new();
        plan.output("--csv", &d.join("a.csv")).output("--out", &d);
        assert!(plan.check().unwrap_err().to_string().contains("a directory"));
        let mut plan = OutputPlan::new();
        plan.input("log", &log).output("--csv", &d.join("a.csv")).output("--events", &d.join("b.jsonl"));
        plan.check().unwrap();
    }

    #[test]
    fn a_staged_file_replaces_the_old_one_only_when_committed() {
        let d = temp_dir("staged");
        let p = d.join("out.csv");
        std::fs::write(&p, b"good").unwrap();
        {
            let s = Staged::create(&p).unwrap();
            s.file().unwrap().write_all(b"half").unwrap();
            // dropped: not committed
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"good");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "the temporary file is removed");
        let s = Staged::create(&p).unwrap();
        s.file().unwrap().write_all(b"new").unwrap();
        s.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        write_file(&p, b"again").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"again");
        #[cfg(unix)]
        {
            // Through a link: the target is written, the link stays.
            let target = d.join("target.csv");
            std::os::unix::fs::symlink(&target, d.join("link.csv")).unwrap();
            write_file(&d.join("link.csv"), b"through").unwrap();
            assert_eq!(std::fs::read(&target).unwrap(), b"through");
            assert!(std::fs::symlink_metadata(d.join("link.csv")).unwrap().file_type().is_symlink());
        }
        let e = Staged::create(&d.join("missing/out.csv")).unwrap_err().to_string();
        assert!(e.contains("missing/out.csv: cannot create"), "{e}");
    }
}
