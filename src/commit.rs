//! Atomic commits. A bake's directory is staged whole beside its target (`.NAME.iblbake-XXXXXX`
//! in the same parent) and swapped in by one `renameat2(RENAME_EXCHANGE)`, so at every instant
//! the target is the earlier complete bake or the new complete one. A single file (a LUT, a
//! preview, a summary) goes to an exclusive temporary beside it and is renamed over it.
//!
//! Files in the target that the earlier bake's `bake.json` does not list are not iblbake's:
//! regular files and symlinks are hard-linked (or copied, where links are refused) into the
//! staged directory before the swap, so they are present throughout; directories and other
//! entries, and files that appeared during the bake, are moved into the new directory just
//! after the swap. Files the earlier bake listed and the new one does not write are removed
//! with the earlier directory. A staged directory is locked (`flock`) by its bake while it
//! lives; an unlocked one is a leftover of a killed bake and is removed by the next bake into
//! the same target, after any entry that is not iblbake's was moved back.

use crate::error::{Error, Result};
use crate::manifest;
use std::collections::BTreeSet;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The marker a staged directory holds until it is swapped in.
const MARKER: &str = ".iblbake-staging";

fn write_err(path: &Path, source: std::io::Error) -> Error {
    Error::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// The absolute target of `out_dir`: a symlink to a directory is followed (the directory it
/// names is replaced, the link stays), a missing path is made absolute as written.
fn resolve_target(out_dir: &Path) -> Result<PathBuf> {
    let abs = std::path::absolute(out_dir).map_err(|e| write_err(out_dir, e))?;
    match std::fs::symlink_metadata(&abs) {
        Ok(m) if m.file_type().is_symlink() || m.is_dir() => {
            let real = abs.canonicalize().map_err(|e| write_err(out_dir, e))?;
            if !real.is_dir() {
                return Err(write_err(
                    out_dir,
                    std::io::Error::other("exists and is not a directory"),
                ));
            }
            Ok(real)
        }
        Ok(_) => Err(write_err(
            out_dir,
            std::io::Error::other("exists and is not a directory"),
        )),
        // Missing: `.` and `..` resolved as written, so its parent is where it will live.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            crate::paths::lexical_absolute(out_dir).map_err(|e| write_err(out_dir, e))
        }
        Err(e) => Err(write_err(out_dir, e)),
    }
}

/// An exclusive lock on a directory, released when dropped.
struct DirLock {
    _held: File,
}

impl DirLock {
    fn lock(dir: &Path) -> Result<Self> {
        let f = File::open(dir).map_err(|e| write_err(dir, e))?;
        f.lock().map_err(|e| write_err(dir, e))?;
        Ok(DirLock { _held: f })
    }

    fn try_lock(dir: &Path) -> Option<Self> {
        let f = File::open(dir).ok()?;
        f.try_lock().ok()?;
        Some(DirLock { _held: f })
    }
}

/// A bake's directory being staged: files are added, then [`StagedDir::commit`] swaps it in.
/// Dropped uncommitted, it is removed.
pub(crate) struct StagedDir {
    target: PathBuf,
    staging: Option<tempfile::TempDir>,
    _lock: DirLock,
    names: Vec<String>,
    protect: Vec<PathBuf>,
}

/// A file name a bake may write: one plain component.
fn check_name(name: &str) -> std::io::Result<()> {
    let plain = !name.is_empty()
        && name != "."
        && name != ".."
        && name != MARKER
        && !name.contains('/')
        && !name.contains('\\')
        && !name.contains('\0');
    if plain {
        Ok(())
    } else {
        Err(std::io::Error::other(format!(
            "{name:?} is not a plain file name"
        )))
    }
}

/// Writes `bytes` to a new file `path` (never through an existing name) and syncs it.
fn write_new(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)?;
    f.write_all(bytes)?;
    f.sync_all()
}

fn leftover_prefix(target: &Path) -> String {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!(".{name}.iblbake-")
}

/// The names the bake.json in `dir` lists (its products' files and bake.json itself); empty
/// when there is none or it does not parse.
fn listed_names(dir: &Path) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    if let Ok(m) = manifest::read(dir) {
        names.extend(manifest::listed_files(&m).into_iter().map(|(path, _)| path));
        names.insert("bake.json".into());
    }
    names
}

/// Moves every entry of `from` that `to` lacks into `to`, except `skip`'s names and the
/// marker: what a swapped-out directory holds that is not iblbake's.
fn move_foreign(from: &Path, to: &Path, skip: &BTreeSet<String>) {
    let Ok(entries) = std::fs::read_dir(from) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let n = name.to_string_lossy();
        if n == MARKER || skip.contains(n.as_ref()) {
            continue;
        }
        let dest = to.join(&name);
        if std::fs::symlink_metadata(&dest).is_err() {
            let _ = rename_noreplace(&e.path(), &dest);
        }
    }
}

/// Removes leftovers of killed bakes into `target` (staged directories no bake holds),
/// moving back into `target` what was not iblbake's.
fn clean_leftovers(parent: &Path, target: &Path) {
    let prefix = leftover_prefix(target);
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let path = e.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else {
            continue;
        };
        if !meta.is_dir() {
            continue;
        }
        let Some(_held) = DirLock::try_lock(&path) else {
            continue; // a live bake's
        };
        if std::fs::symlink_metadata(path.join(MARKER)).is_err() {
            // Swapped out: an earlier generation, whose foreign entries may not have moved.
            if target.is_dir() {
                move_foreign(&path, target, &listed_names(&path));
            }
        }
        let _ = std::fs::remove_dir_all(&path);
    }
}

/// Carries what `old` holds that is not iblbake's and that the new bake does not write into
/// `staging`, by hard link (a copy where links are refused); symlinks are made anew.
fn carry_foreign(old: &Path, staging: &Path, new: &BTreeSet<String>) -> Result<()> {
    let listed = listed_names(old);
    let entries = std::fs::read_dir(old).map_err(|e| write_err(old, e))?;
    for e in entries {
        let e = e.map_err(|e| write_err(old, e))?;
        let name = e.file_name();
        let n = name.to_string_lossy();
        if n == MARKER || listed.contains(n.as_ref()) || new.contains(n.as_ref()) {
            continue;
        }
        let (src, dest) = (e.path(), staging.join(&name));
        let ft = e.file_type().map_err(|e| write_err(&src, e))?;
        let carried = if ft.is_file() {
            std::fs::hard_link(&src, &dest).or_else(|_| std::fs::copy(&src, &dest).map(|_| ()))
        } else if ft.is_symlink() {
            link_again(&src, &dest)
        } else {
            continue; // directories and the rest move after the swap
        };
        carried.map_err(|e| write_err(&src, e))?;
    }
    Ok(())
}

#[cfg(unix)]
fn link_again(src: &Path, dest: &Path) -> std::io::Result<()> {
    std::os::unix::fs::symlink(std::fs::read_link(src)?, dest)
}

#[cfg(not(unix))]
fn link_again(src: &Path, dest: &Path) -> std::io::Result<()> {
    std::fs::copy(src, dest).map(|_| ())
}

#[cfg(target_os = "linux")]
fn renameat2(from: &Path, to: &Path, flags: libc::c_uint) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| {
        std::ffi::CString::new(p.as_os_str().as_bytes())
            .map_err(|_| std::io::Error::other("a path holds a NUL byte"))
    };
    let (a, b) = (c(from)?, c(to)?);
    // SAFETY: both are valid NUL-terminated paths; AT_FDCWD with absolute or relative paths.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            a.as_ptr(),
            libc::AT_FDCWD,
            b.as_ptr(),
            flags,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Renames `from` to `to` unless `to` exists.
fn rename_noreplace(from: &Path, to: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        renameat2(from, to, libc::RENAME_NOREPLACE)
    }
    #[cfg(not(target_os = "linux"))]
    {
        if std::fs::symlink_metadata(to).is_ok() {
            return Err(std::io::ErrorKind::AlreadyExists.into());
        }
        std::fs::rename(from, to)
    }
}

/// Swaps the directories `a` and `b`.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        renameat2(a, b, libc::RENAME_EXCHANGE)
    }
    #[cfg(not(target_os = "linux"))]
    {
        // No exchange: the target is absent for the instant between the two renames (never
        // a mix), and a kill there leaves the earlier bake at `a`'s side name.
        let aside = a.with_extension("old");
        std::fs::rename(b, &aside)?;
        std::fs::rename(a, b)?;
        std::fs::rename(&aside, a)
    }
}

fn sync_dir(dir: &Path) {
    if let Ok(f) = File::open(dir) {
        let _ = f.sync_all();
    }
}

impl StagedDir {
    /// Stages a bake into `out_dir`, after removing what killed bakes into it left.
    pub(crate) fn new(out_dir: &Path) -> Result<Self> {
        let target = resolve_target(out_dir)?;
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .ok_or_else(|| {
                write_err(
                    out_dir,
                    std::io::Error::other("has no parent directory to stage in"),
                )
            })?
            .to_path_buf();
        std::fs::create_dir_all(&parent).map_err(|e| write_err(&parent, e))?;
        let _parent_lock = DirLock::lock(&parent)?;
        clean_leftovers(&parent, &target);
        let prefix = leftover_prefix(&target);
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix);
        #[cfg(unix)]
        {
            // Made through the umask, as mkdir makes a directory.
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o777));
        }
        let staging = builder
            .tempdir_in(&parent)
            .map_err(|e| write_err(&parent, e))?;
        let lock = DirLock::lock(staging.path())?;
        write_new(&staging.path().join(MARKER), b"").map_err(|e| write_err(staging.path(), e))?;
        Ok(StagedDir {
            target,
            staging: Some(staging),
            _lock: lock,
            names: Vec::new(),
            protect: Vec::new(),
        })
    }

    /// Refuses a commit that would replace or remove any of `inputs`.
    pub(crate) fn protect(mut self, inputs: &[PathBuf]) -> Self {
        self.protect = inputs
            .iter()
            .filter_map(|p| p.canonicalize().ok())
            .collect();
        self
    }

    fn staging_path(&self) -> &Path {
        self.staging.as_ref().expect("live until committed").path()
    }

    /// Writes every `(name, bytes)` into the staged directory, in parallel; staged in order.
    pub(crate) fn add_all(&mut self, files: &[(&str, &[u8])]) -> Result<()> {
        use rayon::prelude::*;
        let dir = self.staging_path().to_path_buf();
        let target = &self.target;
        let results: Vec<Result<()>> = files
            .par_iter()
            .map(|&(name, bytes)| {
                check_name(name)
                    .and_then(|_| write_new(&dir.join(name), bytes))
                    .map_err(|e| write_err(&target.join(name), e))
            })
            .collect();
        for r in results {
            r?;
        }
        self.names.extend(files.iter().map(|(n, _)| n.to_string()));
        crate::interrupt::check()
    }

    /// Writes `bytes` as `name` into the staged directory.
    pub(crate) fn add(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        self.add_all(&[(name, bytes)])
    }

    /// Swaps the staged directory in for the target: the paths of the files, in the order
    /// added.
    pub(crate) fn commit(mut self) -> Result<Vec<PathBuf>> {
        crate::interrupt::check()?;
        let target = self.target.clone();
        let parent = target.parent().expect("checked in new").to_path_buf();
        let _parent_lock = DirLock::lock(&parent)?;
        let staging = self.staging_path().to_path_buf();
        let new: BTreeSet<String> = self.names.iter().cloned().collect();
        let old_exists = std::fs::symlink_metadata(&target).is_ok_and(|m| m.is_dir());
        if old_exists {
            let listed = listed_names(&target);
            for p in &self.protect {
                let Some(n) = p.file_name().map(|n| n.to_string_lossy().into_owned()) else {
                    continue;
                };
                if p.parent() != Some(target.as_path()) {
                    continue;
                }
                let verb = if new.contains(&n) {
                    "overwrite"
                } else if listed.contains(&n) {
                    "remove"
                } else {
                    continue;
                };
                return Err(Error::Option(format!(
                    "{}: the bake would {verb} its own input",
                    p.display()
                )));
            }
            for n in &new {
                let p = target.join(n);
                if std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_dir()) {
                    return Err(write_err(
                        &p,
                        std::io::Error::other("a directory is in the way"),
                    ));
                }
            }
            carry_foreign(&target, &staging, &new)?;
            copy_owner_and_mode(&target, &staging);
        }
        std::fs::remove_file(staging.join(MARKER)).map_err(|e| write_err(&staging, e))?;
        sync_dir(&staging);
        let swapped = if old_exists {
            exchange(&staging, &target)
        } else {
            rename_noreplace(&staging, &target).or_else(|e| {
                // Made meanwhile by someone else: swap with it.
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    exchange(&staging, &target)
                } else {
                    Err(e)
                }
            })
        };
        if let Err(e) = swapped {
            // Still ours: restore the marker so the leftover reads as staged.
            let _ = write_new(&staging.join(MARKER), b"");
            let e = if e.raw_os_error() == Some(16) {
                std::io::Error::other("is busy (a mount point?): bake into a directory inside it")
            } else {
                e
            };
            return Err(write_err(&target, e));
        }
        sync_dir(&parent);
        let dir = self.staging.take().expect("live until committed");
        if old_exists {
            // `staging` now names the earlier bake: what is not iblbake's moves on.
            move_foreign(&staging, &target, &listed_names(&staging));
        }
        let _ = dir.close();
        Ok(self.names.iter().map(|n| target.join(n)).collect())
    }
}

/// Gives `staging` the mode (and, where allowed, the owner) of the directory it replaces.
fn copy_owner_and_mode(old: &Path, staging: &Path) {
    let Ok(m) = std::fs::metadata(old) else {
        return;
    };
    let _ = std::fs::set_permissions(staging, m.permissions());
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let _ = std::os::unix::fs::chown(staging, Some(m.uid()), Some(m.gid()));
    }
}

/// Writes `bytes` to `path` atomically: an exclusive temporary beside it, synced, renamed over.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| write_err(path, std::io::Error::other("not a file name")))?;
    if path.is_dir() {
        return Err(write_err(path, std::io::Error::other("is a directory")));
    }
    std::fs::create_dir_all(parent).map_err(|e| write_err(path, e))?;
    let prefix = format!(".{}.iblbake-", name.to_string_lossy());
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        // An output is made as `File::create` makes one (tempfile's default is 0600).
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(parent)
        .map_err(|e| write_err(path, e))?;
    tmp.write_all(bytes).map_err(|e| write_err(path, e))?;
    tmp.as_file().sync_all().map_err(|e| write_err(path, e))?;
    crate::interrupt::check()?;
    tmp.persist(path).map_err(|e| write_err(path, e.error))?;
    sync_dir(parent);
    Ok(())
}
