//! Whole output folders: a run writes into a fresh temporary folder beside its output folder
//! and renames it into place at the end, so an output folder always holds exactly one run's
//! files (the plots, the CSV and the summary of the same run), or the previous run's, never a
//! mix.
//!
//! For an output folder `runs/x`:
//!
//! 1. Before the simulation, [`RunDir::create`] creates the parent `runs/` if needed, takes the
//!    lock `runs/.x.lock`, checks that an existing `runs/x` is a run folder (see below), and
//!    creates the temporary folder `runs/.x.tmp-<pid>` with a probe file of the longest name a
//!    run writes: an unwritable, missing or over-long output location fails here, before any
//!    work.
//! 2. The run writes into [`RunDir::path`].
//! 3. [`RunDir::commit`] renames it to `runs/x`. An earlier run's `runs/x` is renamed aside
//!    (`runs/.x.old-<pid>`) first and removed after.
//!
//! A [`RunDir`] dropped without a commit (an error, SIGINT or SIGTERM) removes its temporary
//! folder and its lock.
//!
//! **Run folders.** towfleet replaces only a folder that is empty, or that holds a
//! `summary.json` and nothing but the files a run writes (`trajectory.csv`, `summary.json`,
//! `scene.json`, `<figure>.svg`, `<figure>.png`, and the hidden temporary files of those; a folder holding
//! only such temporary files, left by an older towfleet killed while writing, is one too).
//! Anything else (`--out .`, `--out ~`, a folder with a file of yours in it, a symbolic link,
//! a file) is refused with exit 2 and left untouched.
//!
//! **The lock.** `.x.lock` holds the pid of the run that writes `x`, and that run holds an
//! exclusive advisory lock (`flock`) on it while it runs. It is created complete (a private
//! file hard-linked into place, which fails if the lock exists), so a second run into `x`
//! stops with exit 3, naming the pid. A lock left behind by a run that was killed (SIGKILL,
//! power loss) is stale: nobody holds its advisory lock any more (the system releases it with
//! the process, whatever happens to the pid), so the next run takes it over: it removes the
//! stale file while holding its lock, after checking that the name still refers to that file,
//! and creates its own. On a file system without hard links (FAT) the lock is created in place
//! with `create_new`, and locked a moment later. The same run also removes the killed run's `.x.tmp-<pid>` and
//! `.x.old-<pid>` folders, but only those that hold nothing but run files.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use crate::output::{CABLE_FILE, OutputError, SCENE_FILE, SUMMARY_FILE, TOW_FILE, TRAJECTORY_FILE};
use crate::plot::Figure;

/// How many times [`RunDir::create`] tries to take a lock that keeps being released or found
/// stale under it before giving up (default 8).
const LOCK_TRIES: usize = 8;

/// The output folder of one run, being written: see the module docs.
#[derive(Debug)]
pub struct RunDir {
    target: PathBuf,
    temp: PathBuf,
    parent: PathBuf,
    name: String,
    committed: bool,
    _lock: Lock,
}

/// A file name a run writes, or the temporary name of one (`.<file>.tmp-<pid>`, optionally with
/// `.png` after it).
fn is_run_file(name: &str) -> bool {
    let known = |file: &str| {
        file == TRAJECTORY_FILE
            || file == SUMMARY_FILE
            || file == TOW_FILE
            || file == CABLE_FILE
            || file == SCENE_FILE
            || Figure::ALL.iter().any(|f| {
                file.strip_prefix(f.stem())
                    .is_some_and(|ext| ext == ".svg" || ext == ".png")
            })
    };
    if known(name) {
        return true;
    }
    let Some(hidden) = name.strip_prefix('.') else {
        return false;
    };
    let Some((file, pid)) = hidden.rsplit_once(".tmp-") else {
        return false;
    };
    let pid = pid.strip_suffix(".png").unwrap_or(pid);
    known(file) && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
}

/// Why `dir` (an existing folder) is not a run folder, or `None` if it is one. `need_summary`:
/// a run folder with any visible file must hold `summary.json` (a finished run's always does;
/// a killed run's temporary folder may not; a folder holding only the hidden temporary files
/// of an older towfleet killed while writing is a run folder).
fn not_run_folder(dir: &Path, need_summary: bool) -> io::Result<Option<String>> {
    let mut any = false;
    let mut summary = false;
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        let Some(name) = name.to_str().filter(|n| is_run_file(n)) else {
            return Ok(Some(format!(
                "it holds {}, which is not a file towfleet writes",
                entry.file_name().to_string_lossy()
            )));
        };
        if !entry.file_type()?.is_file() {
            return Ok(Some(format!("its {name} is not a regular file")));
        }
        any |= !name.starts_with('.');
        summary |= name == SUMMARY_FILE;
    }
    Ok((need_summary && any && !summary).then(|| format!("it holds no {SUMMARY_FILE}")))
}

/// Why `target` cannot be replaced, or `None` if it does not exist or is a run folder.
fn refusal(target: &Path) -> Result<Option<String>, OutputError> {
    let meta = match fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(folder_error(target, "reading", target, source)),
    };
    if meta.file_type().is_symlink() {
        return Ok(Some(
            "it is a symbolic link (give the folder it points to)".into(),
        ));
    }
    if !meta.is_dir() {
        return Ok(Some("it is a file, not a folder".into()));
    }
    not_run_folder(target, true).map_err(|source| folder_error(target, "reading", target, source))
}

fn folder_error(path: &Path, action: &'static str, at: &Path, source: io::Error) -> OutputError {
    OutputError::Folder {
        path: path.to_path_buf(),
        action,
        at: at.to_path_buf(),
        source,
    }
}

impl RunDir {
    /// Prepares the output folder `target`: takes its lock, checks that an existing `target`
    /// may be replaced, removes what killed runs left, and creates the empty temporary folder
    /// the run writes into (module docs).
    ///
    /// # Errors
    ///
    /// [`OutputError::NotARunFolder`] if `target` exists and is not a run folder;
    /// [`OutputError::Locked`] if another run holds the lock; [`OutputError::Folder`] if the
    /// parent, the lock or the temporary folder cannot be created or written (a missing
    /// permission, a file in the way, a name too long).
    pub fn create(target: &Path) -> Result<Self, OutputError> {
        let (parent, name) = split(target)?;
        fs::create_dir_all(&parent)
            .map_err(|source| folder_error(target, "creating", &parent, source))?;
        let lock = Lock::acquire(target, &parent.join(format!(".{name}.lock")))?;
        if let Some(reason) = refusal(target)? {
            return Err(OutputError::NotARunFolder {
                path: target.to_path_buf(),
                reason,
            });
        }
        remove_leftovers(&parent, &name);
        let temp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
        fs::create_dir(&temp).map_err(|source| folder_error(target, "creating", &temp, source))?;
        let dir = RunDir {
            target: target.to_path_buf(),
            temp,
            parent,
            name,
            committed: false,
            _lock: lock,
        };
        // The longest name written inside: the temporary name of a PNG plot.
        let longest = Figure::ALL
            .iter()
            .map(|f| format!(".{}.png.tmp-{}.png", f.stem(), std::process::id()))
            .max_by_key(String::len)
            .unwrap_or_default();
        let probe = dir.temp.join(longest);
        File::create(&probe)
            .and_then(|_| fs::remove_file(&probe))
            .map_err(|source| folder_error(target, "writing", &probe, source))?;
        Ok(dir)
    }

    /// The temporary folder to write the run's files into.
    pub fn path(&self) -> &Path {
        &self.temp
    }

    /// The output folder the run goes to.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Syncs the temporary folder and renames it into place, replacing an earlier run's
    /// folder (renamed aside first, removed after). Returns the output folder.
    ///
    /// # Errors
    ///
    /// [`OutputError::NotARunFolder`] if the target was changed into something else than a
    /// run folder during the run (the new run's files are then removed with the temporary
    /// folder, and the target is left alone); [`OutputError::Folder`] if a rename fails (an
    /// earlier run's folder is then put back).
    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        if let Ok(d) = File::open(&self.temp) {
            let _ = d.sync_all();
        }
        if let Some(reason) = refusal(&self.target)? {
            return Err(OutputError::NotARunFolder {
                path: self.target.clone(),
                reason,
            });
        }
        let old = self
            .parent
            .join(format!(".{}.old-{}", self.name, std::process::id()));
        let had_old = match fs::rename(&self.target, &old) {
            Ok(()) => true,
            Err(e) if e.kind() == io::ErrorKind::NotFound => false,
            Err(source) => return Err(folder_error(&self.target, "moving aside", &old, source)),
        };
        if let Err(source) = fs::rename(&self.temp, &self.target) {
            if had_old {
                let _ = fs::rename(&old, &self.target);
            }
            return Err(folder_error(
                &self.target,
                "renaming into place",
                &self.temp,
                source,
            ));
        }
        self.committed = true;
        if had_old {
            // Best effort: a failure leaves `.x.old-<pid>`, which the next run removes.
            let _ = fs::remove_dir_all(&old);
        }
        if let Ok(d) = File::open(&self.parent) {
            let _ = d.sync_all();
        }
        Ok(self.target.clone())
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.temp);
        }
    }
}

/// The parent folder (`.` for a bare name) and the final name of `target`. A path without a
/// final name (`.`, `..`, `/`, or ending in one of them) is refused: the current folder, a
/// parent or the root is never a run folder to replace.
pub(crate) fn split(target: &Path) -> Result<(PathBuf, String), OutputError> {
    let (Some(name), Some(parent)) = (target.file_name(), target.parent()) else {
        return Err(OutputError::NotARunFolder {
            path: target.to_path_buf(),
            reason: "it names the current folder, a parent or the root (give a folder name)".into(),
        });
    };
    let parent = if parent.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        parent.to_path_buf()
    };
    Ok((parent, name.to_string_lossy().into_owned()))
}

/// Removes the `.<name>.tmp-<pid>` and `.<name>.old-<pid>` folders of killed runs in `parent`
/// (called under the lock, so no live run owns one), if they hold only run files.
fn remove_leftovers(parent: &Path, name: &str) {
    let Ok(entries) = fs::read_dir(parent) else {
        return;
    };
    let prefix = format!(".{name}.");
    for entry in entries.flatten() {
        let file = entry.file_name();
        let Some(rest) = file.to_str().and_then(|f| f.strip_prefix(&prefix)) else {
            continue;
        };
        let Some(pid) = rest
            .strip_prefix("tmp-")
            .or_else(|| rest.strip_prefix("old-"))
        else {
            continue;
        };
        let path = entry.path();
        if !pid.is_empty()
            && pid.bytes().all(|b| b.is_ascii_digit())
            && entry.file_type().is_ok_and(|t| t.is_dir())
            && matches!(not_run_folder(&path, false), Ok(None))
        {
            let _ = fs::remove_dir_all(&path);
        }
    }
}

/// The lock of an output folder: a file holding the owner's pid, with the owner's advisory
/// lock on it (module docs). Dropping it removes the file, then releases the lock.
#[derive(Debug)]
pub(crate) struct Lock {
    path: PathBuf,
    file: File,
}

impl Lock {
    /// Takes the lock file `path` of the output folder `target` (module docs).
    pub(crate) fn acquire(target: &Path, path: &Path) -> Result<Self, OutputError> {
        let err = |action, at: &Path, source| folder_error(target, action, at, source);
        let pid = std::process::id();
        let mine = path.with_file_name(format!(
            "{}.{pid}",
            path.file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into_owned())
        ));
        for _ in 0..LOCK_TRIES {
            // A complete lock of our own, locked, then linked into place: the lock file never
            // exists without its pid and its advisory lock.
            let _ = fs::remove_file(&mine);
            let mut file = OpenOptions::new()
                .write(true)
                .read(true)
                .create_new(true)
                .open(&mine)
                .map_err(|source| err("creating the lock", &mine, source))?;
            let written = writeln!(file, "{pid}").and_then(|()| lock_now(&file));
            let linked = written.and_then(|()| fs::hard_link(&mine, path));
            let _ = fs::remove_file(&mine);
            match linked {
                Ok(()) => {
                    return Ok(Lock {
                        path: path.to_path_buf(),
                        file,
                    });
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => drop(file),
                // The folder is writable (`mine` was written): no hard links here (FAT, some
                // network mounts), so the lock is created in place.
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::Unsupported | io::ErrorKind::PermissionDenied
                    ) =>
                {
                    drop(file);
                    match Lock::create_in_place(path) {
                        Ok(lock) => return Ok(lock),
                        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                        Err(source) => return Err(err("creating the lock", path, source)),
                    }
                }
                Err(source) => return Err(err("creating the lock", path, source)),
            }
            // Someone's lock: held (a live run), or stale (its run was killed).
            let mut theirs = match File::open(path) {
                Ok(f) => f,
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(source) => return Err(err("opening the lock", path, source)),
            };
            match theirs.try_lock() {
                Ok(()) => {
                    // Stale: nobody holds it. Remove it if the name still means this file.
                    if same_file(&theirs, path) {
                        let _ = fs::remove_file(path);
                    }
                }
                Err(fs::TryLockError::WouldBlock) => {
                    let mut text = String::new();
                    let _ = theirs.read_to_string(&mut text);
                    return Err(OutputError::Locked {
                        path: target.to_path_buf(),
                        lock: path.to_path_buf(),
                        pid: text.trim().parse().ok(),
                    });
                }
                Err(fs::TryLockError::Error(source)) => {
                    return Err(err("locking", path, source));
                }
            }
        }
        Err(err(
            "taking the lock",
            path,
            io::Error::other("the lock kept changing hands"),
        ))
    }
}

impl Lock {
    /// The lock created in place with `create_new`, for file systems without hard links: the
    /// pid is written and the advisory lock taken a moment after the file appears, a window in
    /// which another run starting at that instant could take it for stale.
    fn create_in_place(path: &Path) -> io::Result<Self> {
        let mut file = OpenOptions::new()
            .write(true)
            .read(true)
            .create_new(true)
            .open(path)?;
        let locked = lock_now(&file).and_then(|()| writeln!(file, "{}", std::process::id()));
        if let Err(e) = locked {
            let _ = fs::remove_file(path);
            return Err(e);
        }
        Ok(Lock {
            path: path.to_path_buf(),
            file,
        })
    }
}

/// Takes the advisory lock of a file nobody else has opened yet.
fn lock_now(file: &File) -> io::Result<()> {
    file.try_lock().map_err(|e| match e {
        fs::TryLockError::Error(e) => e,
        fs::TryLockError::WouldBlock => io::Error::other("a fresh lock file was locked"),
    })
}

/// Whether `path` still names the open file `file`.
#[cfg(unix)]
fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Whether `path` still names the open file `file` (without inode numbers: assumed).
#[cfg(not(unix))]
fn same_file(_file: &File, path: &Path) -> bool {
    path.exists()
}

impl Drop for Lock {
    fn drop(&mut self) {
        // Removed while still locked, so that nobody takes a lock about to vanish; the advisory
        // lock goes with the file handle.
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_files_are_the_outputs_and_their_temporary_names() {
        for name in [
            "trajectory.csv",
            "summary.json",
            "scene.json",
            ".scene.json.tmp-9",
            "paths.svg",
            "yaw.png",
            "clearance.svg",
            ".trajectory.csv.tmp-123",
            ".paths.png.tmp-77.png",
        ] {
            assert!(is_run_file(name), "{name}");
        }
        for name in [
            "notes.txt",
            "paths.pdf",
            ".trajectory.csv.tmp-",
            ".trajectory.csv.tmp-12x",
            ".bashrc",
            "Cargo.toml",
            "trajectory.csv.bak",
        ] {
            assert!(!is_run_file(name), "{name}");
        }
    }

    /// A lock created in place (no hard links) is held: another run is refused, naming the
    /// pid; dropped, it is gone and the folder free again.
    #[test]
    fn a_lock_created_in_place_is_held_and_released() {
        let dir = std::env::temp_dir().join(format!("towfleet-rundir-lock-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("mkdir");
        let path = dir.join(".out.lock");
        let target = dir.join("out");
        let held = Lock::create_in_place(&path).expect("create");
        assert_eq!(
            fs::read_to_string(&path).expect("read").trim(),
            std::process::id().to_string()
        );
        match Lock::acquire(&target, &path) {
            Err(OutputError::Locked { pid, .. }) => assert_eq!(pid, Some(std::process::id())),
            other => panic!("not refused: {other:?}"),
        }
        drop(held);
        assert!(!path.exists());
        let again = Lock::acquire(&target, &path).expect("free again");
        drop(again);
        assert!(!path.exists());
        let _ = fs::remove_dir_all(&dir);
    }

    /// What counts as a run folder: empty; a summary with run files; only hidden temporary
    /// run files. Not: run files without a summary, a foreign file, a sub-folder.
    #[test]
    fn run_folders_are_recognised() {
        let root =
            std::env::temp_dir().join(format!("towfleet-rundir-kinds-{}", std::process::id()));
        let _ = fs::remove_dir_all(&root);
        let case = |name: &str, files: &[&str]| {
            let dir = root.join(name);
            fs::create_dir_all(&dir).expect("mkdir");
            for f in files {
                fs::write(dir.join(f), "x").expect("write");
            }
            not_run_folder(&dir, true).expect("read")
        };
        assert_eq!(case("empty", &[]), None);
        assert_eq!(
            case("run", &["summary.json", "trajectory.csv", "paths.png"]),
            None
        );
        assert_eq!(case("killed", &[".trajectory.csv.tmp-42"]), None);
        assert!(case("no-summary", &["trajectory.csv"]).is_some());
        assert!(case("foreign", &["summary.json", "notes.txt"]).is_some());
        fs::create_dir_all(root.join("nested/summary.json")).expect("mkdir");
        assert!(
            not_run_folder(&root.join("nested"), true)
                .expect("read")
                .is_some()
        );
        let _ = fs::remove_dir_all(&root);
    }

    #[test]
    fn split_takes_the_parent_and_refuses_dot_and_root() {
        let (parent, name) = split(Path::new("runs/x")).expect("split");
        assert_eq!((parent.as_path(), name.as_str()), (Path::new("runs"), "x"));
        let (parent, name) = split(Path::new("x")).expect("split");
        assert_eq!((parent.as_path(), name.as_str()), (Path::new("."), "x"));
        for path in [".", "..", "/", "runs/..", "./."] {
            assert!(
                matches!(
                    split(Path::new(path)),
                    Err(OutputError::NotARunFolder { .. })
                ),
                "{path}"
            );
        }
    }
}
