//! Run folders that never lose or mix data: durable atomic writes, one writer at a time, a
//! manifest of the files the run owns, and staged commits.
//!
//! What a folder guarantees:
//! - **Atomic files.** Every file is written to a temporary name, flushed to disk, renamed into
//!   place and the folder's entry flushed ([`write_atomic`]): a crash or a full disk leaves the
//!   old file or the new one, never half of one.
//! - **Atomic steps.** A command that changes several files stages them in `.ilc/stage/` and
//!   commits them ([`RunFolder::commit`]): it writes the list of moves (`.ilc/stage/COMMIT`, the
//!   commit point), renames each file into place with `checkpoint.json` last, then removes the
//!   stage. The next command to open the folder finishes a commit that was cut short and drops a
//!   stage that never reached its commit point: the folder holds the old step or the new one.
//! - **One writer.** [`RunFolder::open`] takes an exclusive advisory lock on `.ilc/lock` for the
//!   command's lifetime; a second command is refused at once, naming the holder (pid, command,
//!   since when).
//! - **Ownership.** `.ilc/manifest.json` lists every file the run wrote (relative paths).
//!   [`RunFolder::remove_owned`] deletes those and nothing else; a file of the user's that has
//!   the name of a run file is never overwritten ([`RunFolder::claim`] refuses).
//!
//! Full-disk testing: with `ILC_FULL_AT=<file>` the write of that file fails as on a full disk
//! after half its bytes (same `<file>` names and `#<n>` as below).
//!
//! Crash testing: with `ILC_CRASH_AT=<point>` (or `<point>#<n>` for its n-th time) in the
//! environment, the process aborts — no destructors, no flushes: what `kill -9` does — at that
//! point. The points are `before <file>` (the temporary file is durable, not yet renamed) and
//! `after <file>` (renamed), with `<file>` the path relative to the folder when written through
//! a [`RunFolder`], else its file name; `commit` (the commit point is durable, no file moved
//! yet); and `move <file>` / `moved <file>` around each move of a commit.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use thiserror::Error;

/// Why a folder could not be opened, written or cleaned.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FolderError {
    /// Another command holds the folder.
    #[error("{}: in use by another ilc command ({holder}); wait for it to end", dir.display())]
    Busy {
        /// The folder.
        dir: PathBuf,
        /// Who holds it: pid, command, since.
        holder: String,
    },
    /// A file the run would write exists and is not the run's.
    #[error("{}: exists and was not written by this run; move it away (ilc never overwrites a file it did not write)", path.display())]
    Foreign {
        /// The file.
        path: PathBuf,
    },
    /// A path read from the folder (its manifest or a staged commit list) does not stay
    /// inside it: the folder is refused before anything is moved or deleted.
    #[error("{}: {list} names {entry:?}, {reason}; refusing the folder (nothing was changed)", dir.display())]
    Unsafe {
        /// The folder.
        dir: PathBuf,
        /// The list that names it (`.ilc/manifest.json`, `.ilc/stage/COMMIT`).
        list: &'static str,
        /// The entry, as written.
        entry: String,
        /// Why it is refused.
        reason: String,
    },
    /// The folder cannot be written (permissions, a read-only file system): reading it
    /// needs no [`RunFolder`].
    #[error("{}: read-only ({reason}): nothing can be written there", dir.display())]
    ReadOnly {
        /// The folder.
        dir: PathBuf,
        /// What the file system said.
        reason: String,
    },
    /// A data file differs from what `ilc` wrote (edited, replaced, cut short or missing).
    #[error("{}: {reason}; it is not what ilc wrote, so nothing is drawn or exported from it (restore it, or run again)", path.display())]
    Edited {
        /// The file.
        path: PathBuf,
        /// How it differs.
        reason: String,
    },
    /// The file system refused.
    #[error("{}: {reason}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What it said.
        reason: String,
    },
}

impl FolderError {
    fn io(path: &Path, e: impl std::fmt::Display) -> Self {
        Self::Io {
            path: path.to_owned(),
            reason: e.to_string(),
        }
    }
}

/// `point` is the one the environment variable `var` names (`<point>` or `<point>#<n>`, its
/// n-th time), counting hits in `hits`.
fn hit(var: &str, point: &str, hits: &AtomicUsize) -> bool {
    let Ok(want) = std::env::var(var) else {
        return false;
    };
    let (name, nth) = match want.rsplit_once('#') {
        Some((name, n)) => (name, n.parse().unwrap_or(1)),
        None => (want.as_str(), 1),
    };
    name == point && hits.fetch_add(1, Ordering::SeqCst) + 1 == nth
}

/// Aborts the process if `ILC_CRASH_AT` names this point (module docs): the crash tests' hook.
pub fn crash_point(point: &str) {
    static HITS: AtomicUsize = AtomicUsize::new(0);
    if hit("ILC_CRASH_AT", point, &HITS) {
        eprintln!("ILC_CRASH_AT: aborting at `{point}`");
        std::process::abort();
    }
}

/// With `ILC_FULL_AT=<file>` (or `<file>#<n>`), the write of that file finds the disk full
/// after half its bytes: the full-disk tests' hook where no small file system can be made.
fn disk_full(point: &str) -> bool {
    static HITS: AtomicUsize = AtomicUsize::new(0);
    hit("ILC_FULL_AT", point, &HITS)
}

/// Writes `bytes` to `path` atomically and durably (module docs), creating its folder;
/// `point` names the crash points around the rename.
fn write_durable(path: &Path, bytes: &[u8], point: &str) -> Result<(), FolderError> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| FolderError::io(&parent, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = parent.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = (|| {
        let mut f = File::create(&tmp)?;
        if disk_full(point) {
            f.write_all(&bytes[..bytes.len() / 2])?;
            return Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                "No space left on device (ILC_FULL_AT)",
            ));
        }
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        // Ours, and half written: a full disk must not leave it behind.
        let _ = std::fs::remove_file(&tmp);
        return Err(FolderError::io(path, e));
    }
    crash_point(&format!("before {point}"));
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(FolderError::io(path, e));
    }
    sync_dir(&parent)?;
    crash_point(&format!("after {point}"));
    Ok(())
}

/// Writes `bytes` to `path` atomically and durably: a temporary file flushed to disk, renamed
/// into place, the folder entry flushed. A crash or a full disk leaves the old file or the new
/// one; the temporary file of a failed write is removed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FolderError> {
    let point = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    write_durable(path, bytes, &point)
}

fn sync_dir(dir: &Path) -> Result<(), FolderError> {
    // A rename is durable once the folder's entry is; on systems where a folder cannot be
    // opened as a file this is a no-op.
    if let Ok(d) = File::open(dir) {
        d.sync_all().map_err(|e| FolderError::io(dir, e))?;
    }
    Ok(())
}

const META: &str = ".ilc";
const MANIFEST: &str = "manifest.json";
const STAGE: &str = "stage";
const COMMIT: &str = "COMMIT";
/// Digests of the run's data files, written when a run or step has finished.
const DIGESTS: &str = "digests.json";
/// The largest data file whose digest is checked.
use crate::config::MAX_DATA_BYTES;
/// Where `--replace` puts the run it replaces until the new one has finished.
const REPLACED: &str = "replaced";
/// Present while the replaced run's files are being moved aside: the next command moves them
/// back (a crash in the middle leaves the old run, never half of it).
const SETTING_ASIDE: &str = "replaced.pending";
/// Committed last: the file whose rename ends a step.
const LAST: &str = "checkpoint.json";

/// A run folder opened for writing by one command (module docs).
#[derive(Debug)]
pub struct RunFolder {
    dir: PathBuf,
    owned: BTreeSet<String>,
    // Held for the command's lifetime; the lock goes with the file.
    _lock: File,
    /// Tests: the file whose move aside fails, as a read-only folder would make it (root, who
    /// runs CI, is not stopped by permissions).
    #[cfg(test)]
    fail_move: Option<&'static str>,
}

impl RunFolder {
    /// Opens (creating) `dir` for `command` (e.g. `ilc run case2.toml`): takes the lock, reads
    /// the manifest, and finishes or drops a commit that an earlier command left half done.
    pub fn open(dir: &Path, command: &str) -> Result<Self, FolderError> {
        let meta = dir.join(META);
        // The folder's own bookkeeping must be in it: a `.ilc` or `.ilc/stage` that is a link
        // would put the lock, the manifest and the staged moves wherever it points.
        for part in [META.to_owned(), format!("{META}/{STAGE}")] {
            if let Some(reason) = linked_component(dir, &part) {
                return Err(FolderError::Unsafe {
                    dir: dir.to_owned(),
                    list: "the folder",
                    entry: part,
                    reason,
                });
            }
        }
        let read_only = |path: &Path, e: std::io::Error| match e.kind() {
            std::io::ErrorKind::PermissionDenied | std::io::ErrorKind::ReadOnlyFilesystem => FolderError::ReadOnly {
                dir: dir.to_owned(),
                reason: e.to_string(),
            },
            _ => FolderError::io(path, e),
        };
        std::fs::create_dir_all(&meta).map_err(|e| read_only(&meta, e))?;
        let lock_path = meta.join("lock");
        let mut lock = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(|e| read_only(&lock_path, e))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&lock_path).unwrap_or_default();
                let holder = holder.trim();
                return Err(FolderError::Busy {
                    dir: dir.to_owned(),
                    holder: if holder.is_empty() {
                        "unknown holder".into()
                    } else {
                        holder.into()
                    },
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(FolderError::io(&lock_path, e)),
        }
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let holder = format!("pid {}, `{command}`, since {}", std::process::id(), utc(now));
        lock.set_len(0).map_err(|e| FolderError::io(&lock_path, e))?;
        lock.write_all(holder.as_bytes())
            .map_err(|e| FolderError::io(&lock_path, e))?;
        let owned = read_manifest(dir)?;
        let mut folder = Self {
            dir: dir.to_owned(),
            owned,
            _lock: lock,
            #[cfg(test)]
            fail_move: None,
        };
        folder.recover()?;
        Ok(folder)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `rel` (a path relative to the folder) is one of the run's files.
    pub fn owns(&self, rel: &str) -> bool {
        self.owned.contains(rel)
    }

    /// Refuses, as [`RunFolder::claim`] would, a file of `rels` that exists and is not the
    /// run's, without claiming anything (a check before the work starts).
    pub fn check_claim<S: AsRef<str>>(&self, rels: impl IntoIterator<Item = S>) -> Result<(), FolderError> {
        for rel in rels {
            let rel = rel.as_ref();
            let path = self.dir.join(rel);
            if !self.owned.contains(rel) && path.exists() {
                return Err(FolderError::Foreign { path });
            }
        }
        Ok(())
    }

    /// Records `rels` as the run's files before they are written, so that a crash never leaves
    /// a file of the run's the manifest does not name. Refused for a file that exists and is
    /// not the run's.
    pub fn claim<S: AsRef<str>>(&mut self, rels: impl IntoIterator<Item = S>) -> Result<(), FolderError> {
        let rels: Vec<S> = rels.into_iter().collect();
        // All or nothing: a refused claim leaves the manifest as it was.
        self.check_claim(&rels)?;
        let before = self.owned.len();
        self.owned.extend(rels.iter().map(|r| r.as_ref().to_owned()));
        if self.owned.len() > before {
            self.save_manifest()?;
        }
        Ok(())
    }

    fn save_manifest(&self) -> Result<(), FolderError> {
        let json = serde_json::to_vec_pretty(&self.owned).map_err(|e| FolderError::io(&self.dir, e))?;
        write_durable(&self.dir.join(META).join(MANIFEST), &json, ".ilc/manifest.json")
    }

    /// Writes the run's file `rel` atomically and durably (claiming it).
    pub fn write(&mut self, rel: &str, bytes: &[u8]) -> Result<PathBuf, FolderError> {
        self.claim([rel])?;
        let path = self.dir.join(rel);
        write_durable(&path, bytes, rel)?;
        Ok(path)
    }

    /// Deletes the run's files (the manifest's, and the folders they leave empty) and nothing
    /// else; returns how many files it removed.
    pub fn remove_owned(&mut self) -> Result<usize, FolderError> {
        let mut removed = 0;
        // Checked again now, not only when read: a link may have appeared since.
        check_entries(&self.dir, ".ilc/manifest.json", &self.owned)?;
        for rel in &self.owned {
            let path = self.dir.join(rel);
            match std::fs::remove_file(&path) {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(FolderError::io(&path, e)),
            }
        }
        remove_empty_parents(&self.dir, self.owned.iter());
        self.owned.clear();
        self.save_manifest()?;
        sync_dir(&self.dir)?;
        Ok(removed)
    }

    /// Moves the run's files aside into `.ilc/replaced/` (the start of `--replace`) and
    /// clears the manifest, all or nothing: if a file cannot be moved (a read-only folder, say),
    /// those already moved go back and the folder is as it was. A crash during the moves is
    /// undone by the next command; after them the old run waits aside until
    /// [`RunFolder::drop_replaced`] (the new run finished) or [`RunFolder::restore_replaced`]
    /// (it failed). Returns how many files were moved.
    pub fn set_aside_owned(&mut self) -> Result<usize, FolderError> {
        check_entries(&self.dir, ".ilc/manifest.json", &self.owned)?;
        let aside = self.dir.join(META).join(REPLACED);
        if aside.exists() {
            // An earlier replacement that never finished: its old run was already given up.
            std::fs::remove_dir_all(&aside).map_err(|e| FolderError::io(&aside, e))?;
        }
        let marker = self.dir.join(META).join(SETTING_ASIDE);
        write_durable(&marker, b"", ".ilc/replaced.pending")?;
        let mut moved: Vec<&String> = Vec::new();
        let mut failure = None;
        for rel in self.owned.iter().filter(|r| !r.starts_with(".ilc/")) {
            let (from, to) = (self.dir.join(rel), aside.join(rel));
            if std::fs::symlink_metadata(&from).is_err() {
                continue;
            }
            let done = to.parent().map_or(Ok(()), std::fs::create_dir_all).and_then(|()| {
                #[cfg(test)]
                if self.fail_move == Some(rel.as_str()) {
                    return Err(std::io::Error::from(std::io::ErrorKind::PermissionDenied));
                }
                std::fs::rename(&from, &to)
            });
            if let Err(e) = done {
                failure = Some(FolderError::io(
                    &from,
                    format!("{e}; nothing was replaced, the run in the folder is as it was"),
                ));
                break;
            }
            moved.push(rel);
        }
        if let Some(e) = failure {
            for rel in moved.iter().rev() {
                let _ = std::fs::rename(aside.join(rel), self.dir.join(rel));
            }
            let _ = std::fs::remove_dir_all(&aside);
            let _ = std::fs::remove_file(&marker);
            return Err(e);
        }
        let n = moved.len();
        remove_empty_parents(&self.dir, self.owned.iter());
        self.owned.clear();
        self.save_manifest()?;
        sync_dir(&self.dir)?;
        std::fs::remove_file(&marker).map_err(|e| FolderError::io(&marker, e))?;
        Ok(n)
    }

    /// Records the digest of every data file of the run (reports, design, records, checkpoint,
    /// signals, logs, commands): what [`verify_digests`] checks. Called once a run or a step
    /// has finished; [`RunFolder::unseal`] before it writes again.
    pub fn seal(&self) -> Result<(), FolderError> {
        let json = digests_json(&self.owned, |rel| self.dir.join(rel))?;
        write_durable(&self.dir.join(META).join(DIGESTS), &json, ".ilc/digests.json")
    }

    /// Drops the digests before the run's files change (a run or step in progress is
    /// unverified until it seals again).
    pub fn unseal(&self) -> Result<(), FolderError> {
        let path = self.dir.join(META).join(DIGESTS);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(FolderError::io(&path, e)),
            _ => sync_dir(&self.dir.join(META)),
        }
    }

    /// Deletes the run that `--replace` set aside (the new run has finished).
    pub fn drop_replaced(&self) -> Result<(), FolderError> {
        let aside = self.dir.join(META).join(REPLACED);
        match std::fs::remove_dir_all(&aside) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(FolderError::io(&aside, e)),
            _ => Ok(()),
        }
    }

    /// Puts the run that `--replace` set aside back in place of the new run's files (the new
    /// run failed); `false` when nothing was set aside.
    pub fn restore_replaced(&mut self) -> Result<bool, FolderError> {
        let aside = self.dir.join(META).join(REPLACED);
        if !aside.exists() {
            return Ok(false);
        }
        self.remove_owned()?;
        self.move_back(&aside)?;
        Ok(true)
    }

    /// Moves every file under `aside` back into the folder and makes them the run's.
    fn move_back(&mut self, aside: &Path) -> Result<(), FolderError> {
        let mut files = Vec::new();
        collect(aside, Path::new(""), &mut files).map_err(|e| FolderError::io(aside, e))?;
        check_entries(&self.dir, ".ilc/replaced", &files)?;
        for f in &files {
            let to = self.dir.join(f);
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|e| FolderError::io(parent, e))?;
            }
            std::fs::rename(aside.join(f), &to).map_err(|e| FolderError::io(&to, e))?;
        }
        self.owned.extend(files);
        self.save_manifest()?;
        std::fs::remove_dir_all(aside).map_err(|e| FolderError::io(aside, e))?;
        sync_dir(&self.dir)
    }

    /// An empty stage: files written under it become the run's in one [`RunFolder::commit`].
    pub fn stage(&self) -> Result<PathBuf, FolderError> {
        let stage = self.dir.join(META).join(STAGE);
        if stage.exists() {
            std::fs::remove_dir_all(&stage).map_err(|e| FolderError::io(&stage, e))?;
        }
        std::fs::create_dir_all(&stage).map_err(|e| FolderError::io(&stage, e))?;
        Ok(stage)
    }

    /// Moves every file of the stage to the same place in the folder as one step (module docs):
    /// `checkpoint.json` last, after every other file is in place.
    pub fn commit(&mut self) -> Result<(), FolderError> {
        let stage = self.dir.join(META).join(STAGE);
        let mut files = Vec::new();
        collect(&stage, Path::new(""), &mut files).map_err(|e| FolderError::io(&stage, e))?;
        self.check_claim(&files)?;
        // The new manifest travels with the step: moved first, so that it names every file
        // before the file appears.
        let mut owned = self.owned.clone();
        owned.extend(files.iter().cloned());
        let manifest = format!("{META}/{MANIFEST}");
        let json = serde_json::to_vec_pretty(&owned).map_err(|e| FolderError::io(&self.dir, e))?;
        write_durable(&stage.join(&manifest), &json, &manifest)?;
        files.push(manifest.clone());
        // The digests of the step's result travel with it: the new files from the stage, the
        // others from the folder.
        let digests = format!("{META}/{DIGESTS}");
        let staged: BTreeSet<&String> = files.iter().collect();
        let json = digests_json(&owned, |rel| {
            if staged.contains(&rel.to_string()) {
                stage.join(rel)
            } else {
                self.dir.join(rel)
            }
        })?;
        write_durable(&stage.join(&digests), &json, &digests)?;
        files.push(digests);
        files.sort_by_key(|f| (*f != manifest, f == LAST, f.clone()));
        for f in &files {
            // Durable before the commit point names it.
            File::open(stage.join(f))
                .and_then(|h| h.sync_all())
                .map_err(|e| FolderError::io(&stage.join(f), e))?;
        }
        let list = serde_json::to_vec(&files).map_err(|e| FolderError::io(&stage, e))?;
        write_durable(&stage.join(COMMIT), &list, "COMMIT")?;
        crash_point("commit");
        self.owned = owned;
        self.finish_commit(&files)
    }

    /// Whether a staged commit is past its commit point (its list of moves is written): the
    /// next command finishes it.
    pub fn committing(&self) -> bool {
        self.dir.join(META).join(STAGE).join(COMMIT).exists()
    }

    /// Drops the stage of a step that failed before its commit point; a stage past it is left
    /// for the next command to finish.
    pub fn discard_stage(&self) {
        let stage = self.dir.join(META).join(STAGE);
        if !stage.join(COMMIT).exists() {
            let _ = std::fs::remove_dir_all(&stage);
        }
    }

    fn finish_commit(&mut self, files: &[String]) -> Result<(), FolderError> {
        let stage = self.dir.join(META).join(STAGE);
        for f in files {
            let (from, to) = (stage.join(f), self.dir.join(f));
            if from.exists() {
                if let Some(parent) = to.parent() {
                    std::fs::create_dir_all(parent).map_err(|e| FolderError::io(parent, e))?;
                }
                crash_point(&format!("move {f}"));
                std::fs::rename(&from, &to).map_err(|e| FolderError::io(&to, e))?;
                if let Some(parent) = to.parent() {
                    sync_dir(parent)?;
                }
                crash_point(&format!("moved {f}"));
            }
        }
        std::fs::remove_dir_all(&stage).map_err(|e| FolderError::io(&stage, e))?;
        Ok(())
    }

    /// Finishes a commit past its commit point; drops a stage that never reached it and the
    /// temporaries of the run's files that a crash left (`.NAME.PID.tmp` beside a file the
    /// manifest names: ours by name and by claim).
    fn recover(&mut self) -> Result<(), FolderError> {
        let manifest = format!("{META}/{MANIFEST}");
        let mut parents: BTreeSet<PathBuf> = BTreeSet::new();
        for rel in self.owned.iter().chain([&manifest]) {
            parents.insert(self.dir.join(rel).parent().map(Path::to_owned).unwrap_or_default());
        }
        for parent in parents {
            let Ok(entries) = std::fs::read_dir(&parent) else {
                continue;
            };
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let Some(base) = name.strip_prefix('.').and_then(|n| n.strip_suffix(".tmp")) else {
                    continue;
                };
                let Some((file, pid)) = base.rsplit_once('.') else {
                    continue;
                };
                let rel = e.path().with_file_name(file);
                let rel = rel
                    .strip_prefix(&self.dir)
                    .map(|r| r.to_string_lossy().replace('\\', "/"));
                let ours = |r: &String| self.owned.contains(r) || *r == manifest;
                if pid.chars().all(|c| c.is_ascii_digit()) && rel.is_ok_and(|r| ours(&r)) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        // A `--replace` cut short while it moved the old run aside: the old run goes back.
        let marker = self.dir.join(META).join(SETTING_ASIDE);
        if marker.exists() {
            let aside = self.dir.join(META).join(REPLACED);
            if aside.exists() {
                self.move_back(&aside)?;
            }
            std::fs::remove_file(&marker).map_err(|e| FolderError::io(&marker, e))?;
        }
        let stage = self.dir.join(META).join(STAGE);
        let commit = stage.join(COMMIT);
        match read_list(&commit) {
            Ok(bytes) => {
                let files: Vec<String> =
                    serde_json::from_slice(&bytes).map_err(|e| FolderError::io(&commit, format!("corrupt: {e}")))?;
                // Every move stays inside the folder: source under the stage, target under
                // the folder, no `..`, no absolute path, no link on either way.
                check_entries(&self.dir, ".ilc/stage/COMMIT", &files)?;
                check_entries(&stage, ".ilc/stage/COMMIT", &files)?;
                self.finish_commit(&files)?;
                self.owned = read_manifest(&self.dir)?;
                Ok(())
            }
            Err(_) if stage.exists() => std::fs::remove_dir_all(&stage).map_err(|e| FolderError::io(&stage, e)),
            Err(_) => Ok(()),
        }
    }
}

/// `secs` after 1970-01-01 00:00 UTC as `YYYY-MM-DD hh:mm:ss UTC` (the proleptic Gregorian
/// calendar, by days since the epoch).
fn utc(secs: u64) -> String {
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (eras of 400 years, March-based years).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    let (h, m, s) = (rem / 3600, rem % 3600 / 60, rem % 60);
    format!("{year:04}-{month:02}-{day:02} {h:02}:{m:02}:{s:02} UTC")
}

/// The most bytes a manifest or commit list may have: 64 MiB holds a million entries of 60
/// characters, far past any run; a larger one is refused unread.
const MAX_LIST_BYTES: u64 = 64 << 20;

/// Reads a folder's own list of paths (manifest or commit list), refusing an oversized one.
fn read_list(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let f = File::open(path)?;
    let mut bytes = Vec::new();
    f.take(MAX_LIST_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_LIST_BYTES {
        return Err(std::io::Error::other(format!("larger than {MAX_LIST_BYTES} bytes")));
    }
    Ok(bytes)
}

/// Why `rel`, a path read from a folder, is not a normalised relative path inside it, if it
/// is not: empty, absolute, `.` or `..` components, a backslash or NUL, more than 4096 bytes.
pub fn unsafe_path(rel: &str) -> Option<String> {
    use std::path::Component;
    if rel.is_empty() {
        return Some("an empty path".into());
    }
    if rel.len() > 4096 {
        return Some("a path of more than 4096 bytes".into());
    }
    if rel.contains(['\\', '\0']) {
        return Some("a path with a backslash or NUL".into());
    }
    if rel.split('/').any(str::is_empty) {
        return Some("not a normalised path (an empty component)".into());
    }
    for c in Path::new(rel).components() {
        match c {
            Component::Normal(_) => {}
            Component::ParentDir => return Some("a path that climbs out with `..`".into()),
            Component::CurDir => return Some("not a normalised path (a `.` component)".into()),
            Component::RootDir | Component::Prefix(_) => return Some("an absolute path".into()),
        }
    }
    None
}

/// Why `dir/rel` could reach outside `dir` through a symbolic link, if it could: any
/// component below `dir` that exists and is a link (checked on the link itself, never
/// followed).
fn linked_component(dir: &Path, rel: &str) -> Option<String> {
    let mut p = dir.to_owned();
    for part in rel.split('/') {
        p.push(part);
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                return Some(format!("whose component {} is a symbolic link", p.display()));
            }
            Ok(_) => {}
            Err(_) => return None,
        }
    }
    None
}

/// Checks every entry of a list read from `dir`.
fn check_entries<'a>(
    dir: &Path,
    list: &'static str,
    entries: impl IntoIterator<Item = &'a String>,
) -> Result<(), FolderError> {
    for e in entries {
        if let Some(reason) = unsafe_path(e).or_else(|| linked_component(dir, e)) {
            return Err(FolderError::Unsafe {
                dir: dir.to_owned(),
                list,
                entry: e.clone(),
                reason,
            });
        }
    }
    Ok(())
}

/// The digests of the data files among `owned`, read from where `at` says each is now.
fn digests_json(owned: &BTreeSet<String>, at: impl Fn(&str) -> PathBuf) -> Result<Vec<u8>, FolderError> {
    let mut digests = std::collections::BTreeMap::new();
    for rel in owned.iter().filter(|r| is_data(r)) {
        let path = at(rel);
        match crate::config::read_limited(&path, MAX_DATA_BYTES) {
            Ok(bytes) => {
                digests.insert(rel.clone(), format!("{:016x}", crate::fnv1a(&bytes)));
            }
            Err(_) if std::fs::symlink_metadata(&path).is_err() => {}
            Err(e) => return Err(FolderError::io(&path, e)),
        }
    }
    serde_json::to_vec_pretty(&digests).map_err(|e| FolderError::io(Path::new(DIGESTS), e))
}

/// A file the report is drawn from (not a figure or page, which `ilc report` redraws).
fn is_data(rel: &str) -> bool {
    matches!(
        rel,
        "report.json" | "design.json" | "iterations.csv" | "checkpoint.json"
    ) || rel.starts_with("signals/")
        || rel.starts_with("logs/")
        || (rel.starts_with("command_") && rel.ends_with(".csv"))
}

/// Checks the data files of the run in `dir` against the digests recorded when it finished
/// ([`RunFolder::seal`]); reads only (a read-only folder is checked too). A folder without
/// digests (a run in progress, an older version's) passes: there is nothing to check against.
/// The digest is FNV-1a: it catches edits, cuts and replaced files, not a forger who rewrites
/// the digests too (see the README's trust model).
pub fn verify_digests(dir: &Path) -> Result<(), FolderError> {
    let path = dir.join(META).join(DIGESTS);
    let bytes = match read_list(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(FolderError::io(&path, e)),
    };
    let digests: std::collections::BTreeMap<String, String> =
        serde_json::from_slice(&bytes).map_err(|e| FolderError::io(&path, format!("corrupt: {e}")))?;
    check_entries(dir, ".ilc/digests.json", digests.keys())?;
    for (rel, want) in &digests {
        let file = dir.join(rel);
        if std::fs::symlink_metadata(&file).is_err() {
            return Err(FolderError::Edited {
                path: file,
                reason: "missing".into(),
            });
        }
        let got = crate::config::read_limited(&file, MAX_DATA_BYTES).map_err(|e| FolderError::Edited {
            path: file.clone(),
            reason: e,
        })?;
        let got = format!("{:016x}", crate::fnv1a(&got));
        if got != *want {
            return Err(FolderError::Edited {
                path: file,
                reason: format!("its digest is {got}, ilc wrote {want}"),
            });
        }
    }
    Ok(())
}

/// Removes the folders below `dir` that held `rels` and are now empty, deepest first; a
/// folder that holds anything else stays.
fn remove_empty_parents<'a>(dir: &Path, rels: impl Iterator<Item = &'a String>) {
    let mut dirs = BTreeSet::new();
    for rel in rels {
        let mut p = Path::new(rel).parent();
        while let Some(d) = p.filter(|d| !d.as_os_str().is_empty()) {
            dirs.insert(d.to_owned());
            p = d.parent();
        }
    }
    for d in dirs.iter().rev() {
        let _ = std::fs::remove_dir(dir.join(d));
    }
}

fn read_manifest(dir: &Path) -> Result<BTreeSet<String>, FolderError> {
    let path = dir.join(META).join(MANIFEST);
    let owned: BTreeSet<String> = match read_list(&path) {
        Ok(bytes) => serde_json::from_slice(&bytes).map_err(|e| FolderError::io(&path, format!("corrupt: {e}")))?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(BTreeSet::new()),
        Err(e) => return Err(FolderError::io(&path, e)),
    };
    check_entries(dir, ".ilc/manifest.json", &owned)?;
    Ok(owned)
}

/// Every file under `dir` (relative to the stage, `/`-separated) but the commit list.
fn collect(dir: &Path, rel: &Path, out: &mut Vec<String>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir.join(rel))? {
        let e = e?;
        let r = rel.join(e.file_name());
        if e.file_type()?.is_dir() {
            collect(dir, &r, out)?;
        } else if r != Path::new(COMMIT) {
            out.push(r.to_string_lossy().replace('\\', "/"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 29.1: a staged commit list from someone else moved a planted file two levels up.
    #[test]
    fn a_commit_list_that_leaves_the_folder_is_refused_and_nothing_moves() {
        let top = tempfile::tempdir().unwrap();
        let run = top.path().join("a").join("run");
        let stage = run.join(META).join(STAGE);
        std::fs::create_dir_all(&stage).unwrap();
        for evil in ["../../.bashrc", "/tmp/ilc-evil-target", "signals/../../x", "./a"] {
            std::fs::write(run.join(".bashrc"), "planted").unwrap();
            std::fs::write(stage.join(COMMIT), serde_json::to_vec(&[evil]).unwrap()).unwrap();
            let e = RunFolder::open(&run, "t").unwrap_err();
            let text = e.to_string();
            assert!(
                matches!(e, FolderError::Unsafe { .. }) && text.contains(".ilc/stage/COMMIT"),
                "{text}"
            );
            assert!(text.contains(evil), "{text}");
            assert!(!top.path().join(".bashrc").exists() && !Path::new("/tmp/ilc-evil-target").exists());
        }
    }

    /// Issue 29.2: `--replace` deleted whatever the manifest named.
    #[test]
    fn a_manifest_naming_paths_outside_is_refused_and_nothing_is_deleted() {
        let top = tempfile::tempdir().unwrap();
        let victim = top.path().join("victim");
        std::fs::create_dir_all(&victim).unwrap();
        std::fs::write(victim.join("thesis.txt"), "mine").unwrap();
        let run = top.path().join("run");
        std::fs::create_dir_all(run.join(META)).unwrap();
        let abs = victim.join("thesis.txt").display().to_string();
        for evil in ["../victim/thesis.txt".to_owned(), abs] {
            std::fs::write(run.join(META).join(MANIFEST), serde_json::to_vec(&[&evil]).unwrap()).unwrap();
            let e = RunFolder::open(&run, "t").unwrap_err();
            assert!(e.to_string().contains(".ilc/manifest.json"), "{e}");
            assert!(victim.join("thesis.txt").exists());
        }
        // A link inside the folder that points out: its files are not the run's to delete.
        std::fs::write(run.join(META).join(MANIFEST), br#"["signals/thesis.txt"]"#).unwrap();
        std::os::unix::fs::symlink(&victim, run.join("signals")).unwrap();
        let e = RunFolder::open(&run, "t").unwrap_err();
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert!(victim.join("thesis.txt").exists());
        // A `.ilc` that is a link is refused before anything is written through it.
        let other = top.path().join("other");
        std::fs::create_dir_all(&other).unwrap();
        let run2 = top.path().join("run2");
        std::fs::create_dir_all(&run2).unwrap();
        std::os::unix::fs::symlink(&other, run2.join(META)).unwrap();
        assert!(RunFolder::open(&run2, "t").is_err());
        assert!(
            std::fs::read_dir(&other).unwrap().next().is_none(),
            "nothing written through the link"
        );
    }

    #[test]
    fn paths_from_a_folder_must_be_normalised_and_relative() {
        for ok in ["checkpoint.json", "signals/iter_0.csv", ".ilc/manifest.json"] {
            assert_eq!(unsafe_path(ok), None, "{ok}");
        }
        for bad in [
            "",
            "..",
            "../x",
            "a/../b",
            "/etc/passwd",
            "./a",
            "a//b",
            "a\\b",
            "a/",
            "a\0b",
        ] {
            assert!(unsafe_path(bad).is_some(), "{bad:?}");
        }
    }

    /// Issue 29.7: a failed `--replace` (a read-only `signals/`) left the old run half deleted.
    /// Setting aside is all or nothing, a failed new run gets the old one back, and a crash in
    /// the middle of the moves is undone by the next open.
    #[test]
    fn a_replace_is_all_or_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let mut f = RunFolder::open(dir, "t").unwrap();
        for rel in ["a.csv", "signals/iter_0.csv", "signals/iter_1.csv", "z.json"] {
            f.write(rel, rel.as_bytes()).unwrap();
        }
        let before = snapshot(dir);
        // The third file cannot be moved (permission denied): the two moved go back.
        f.fail_move = Some("signals/iter_1.csv");
        let e = f.set_aside_owned().unwrap_err();
        assert!(e.to_string().contains("nothing was replaced"), "{e}");
        assert_eq!(snapshot(dir), before, "the old run is whole");
        assert!(!dir.join(".ilc/replaced").exists() && f.owns("a.csv"));
        f.fail_move = None;
        // Set aside, a new run starts, fails: the old run is back, the new files gone.
        assert_eq!(f.set_aside_owned().unwrap(), 4);
        assert!(!dir.join("a.csv").exists() && dir.join(".ilc/replaced/signals/iter_1.csv").exists());
        f.write("new.csv", b"new").unwrap();
        assert!(f.restore_replaced().unwrap());
        assert_eq!(snapshot(dir), before);
        assert!(f.owns("signals/iter_0.csv") && !f.owns("new.csv"));
        // Set aside, the new run finishes: the old run is deleted.
        f.set_aside_owned().unwrap();
        f.write("new.csv", b"new").unwrap();
        f.drop_replaced().unwrap();
        assert!(!dir.join(".ilc/replaced").exists() && !dir.join("a.csv").exists());
        drop(f);
        // A crash half-way through the moves: the next open moves them back.
        let mut f = RunFolder::open(dir, "t").unwrap();
        f.remove_owned().unwrap();
        for rel in ["a.csv", "signals/iter_0.csv"] {
            f.write(rel, rel.as_bytes()).unwrap();
        }
        let before = snapshot(dir);
        drop(f);
        std::fs::create_dir_all(dir.join(".ilc/replaced")).unwrap();
        std::fs::write(dir.join(".ilc/replaced.pending"), "").unwrap();
        std::fs::rename(dir.join("a.csv"), dir.join(".ilc/replaced/a.csv")).unwrap();
        let f = RunFolder::open(dir, "t").unwrap();
        assert_eq!(snapshot(dir), before);
        assert!(f.owns("a.csv") && f.owns("signals/iter_0.csv"));
    }

    /// The files outside `.ilc/`, with their contents.
    fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut files = Vec::new();
        collect(dir, Path::new(""), &mut files).unwrap();
        let mut v: Vec<_> = files
            .into_iter()
            .filter(|f| !f.starts_with(".ilc/"))
            .map(|f| {
                let b = std::fs::read(dir.join(&f)).unwrap();
                (f, b)
            })
            .collect();
        v.sort();
        v
    }

    /// Issue 29.5: edited data files were drawn and exported without a word.
    #[test]
    fn a_sealed_run_names_the_file_that_differs() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let mut f = RunFolder::open(dir, "t").unwrap();
        f.write("report.json", b"{}").unwrap();
        f.write("signals/iter_0.csv", b"t_s\n0\n").unwrap();
        f.write("report.html", b"<p>").unwrap();
        f.seal().unwrap();
        verify_digests(dir).unwrap();
        // A redrawn page is no data.
        std::fs::write(dir.join("report.html"), "<p>new").unwrap();
        verify_digests(dir).unwrap();
        std::fs::write(dir.join("signals/iter_0.csv"), "garbage").unwrap();
        let e = verify_digests(dir).unwrap_err().to_string();
        assert!(e.contains("iter_0.csv") && e.contains("not what ilc wrote"), "{e}");
        std::fs::remove_file(dir.join("signals/iter_0.csv")).unwrap();
        assert!(verify_digests(dir).unwrap_err().to_string().contains("iter_0.csv"));
        // Unsealed (a run in progress): nothing to check against.
        f.unseal().unwrap();
        verify_digests(dir).unwrap();
    }

    #[test]
    fn utc_dates_match_known_instants() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_797_433_337), "2026-12-16 15:02:17 UTC");
        assert_eq!(utc(4_102_444_799), "2099-12-31 23:59:59 UTC");
    }

    #[test]
    fn a_second_writer_is_refused_naming_the_first() {
        let tmp = tempfile::tempdir().unwrap();
        let first = RunFolder::open(tmp.path(), "ilc run a.toml").unwrap();
        let err = RunFolder::open(tmp.path(), "ilc run b.toml").unwrap_err().to_string();
        assert!(err.contains("in use") && err.contains("ilc run a.toml"), "{err}");
        assert!(err.contains(&format!("pid {}", std::process::id())), "{err}");
        drop(first);
        RunFolder::open(tmp.path(), "ilc run b.toml").unwrap();
    }

    #[test]
    fn only_the_runs_files_are_removed() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::write(tmp.path().join("thesis.txt"), "mine").unwrap();
        std::fs::create_dir_all(tmp.path().join("sub")).unwrap();
        let mut f = RunFolder::open(tmp.path(), "test").unwrap();
        f.write("report.json", b"{}").unwrap();
        f.write("signals/iter_0.csv", b"t_s\n0\n").unwrap();
        std::fs::write(tmp.path().join("signals/mine.csv"), "mine").unwrap();
        assert_eq!(f.remove_owned().unwrap(), 2);
        for kept in ["thesis.txt", "sub", "signals/mine.csv"] {
            assert!(tmp.path().join(kept).exists(), "{kept} must stay");
        }
        assert!(!tmp.path().join("report.json").exists());
        // A file of the user's with a run file's name is never overwritten.
        std::fs::write(tmp.path().join("report.json"), "mine").unwrap();
        let err = f.write("report.json", b"{}").unwrap_err();
        assert!(matches!(err, FolderError::Foreign { .. }), "{err}");
        assert_eq!(std::fs::read_to_string(tmp.path().join("report.json")).unwrap(), "mine");
    }

    #[test]
    fn a_commit_moves_the_stage_checkpoint_last_and_a_dropped_stage_changes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let mut f = RunFolder::open(tmp.path(), "test").unwrap();
        f.write("checkpoint.json", b"old").unwrap();
        let stage = f.stage().unwrap();
        std::fs::create_dir_all(stage.join("logs")).unwrap();
        std::fs::write(stage.join("logs/log_0.csv"), "log").unwrap();
        std::fs::write(stage.join("checkpoint.json"), "new").unwrap();
        drop(f);
        // Not committed: the next open drops the stage.
        let mut f = RunFolder::open(tmp.path(), "test").unwrap();
        assert!(!stage.exists());
        assert_eq!(
            std::fs::read_to_string(tmp.path().join("checkpoint.json")).unwrap(),
            "old"
        );
        assert!(!tmp.path().join("logs/log_0.csv").exists());
        let stage = f.stage().unwrap();
        std::fs::create_dir_all(stage.join("logs")).unwrap();
        std::fs::write(stage.join("logs/log_0.csv"), "log").unwrap();
        std::fs::write(stage.join("checkpoint.json"), "new").unwrap();
        f.commit().unwrap();
        assert_eq!(
            std::fs::read_to_string(tmp.path().join("checkpoint.json")).unwrap(),
            "new"
        );
        assert!(f.owns("logs/log_0.csv") && !stage.exists());
    }

    #[test]
    fn a_commit_cut_short_is_finished_by_the_next_open() {
        let tmp = tempfile::tempdir().unwrap();
        let mut f = RunFolder::open(tmp.path(), "test").unwrap();
        f.write("checkpoint.json", b"old").unwrap();
        let stage = f.stage().unwrap();
        std::fs::write(stage.join("command_1.csv"), "cmd").unwrap();
        std::fs::write(stage.join("checkpoint.json"), "new").unwrap();
        // As if the process died after the commit point and the first rename.
        f.claim(["command_1.csv"]).unwrap();
        std::fs::write(stage.join(COMMIT), br#"["command_1.csv","checkpoint.json"]"#).unwrap();
        std::fs::rename(stage.join("command_1.csv"), tmp.path().join("command_1.csv")).unwrap();
        drop(f);
        RunFolder::open(tmp.path(), "test").unwrap();
        assert_eq!(
            std::fs::read_to_string(tmp.path().join("checkpoint.json")).unwrap(),
            "new"
        );
        assert_eq!(
            std::fs::read_to_string(tmp.path().join("command_1.csv")).unwrap(),
            "cmd"
        );
        assert!(!stage.exists());
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("a.json");
        write_atomic(&path, b"old").unwrap();
        // A folder where the file should be: the rename fails.
        let blocked = tmp.path().join("b");
        std::fs::create_dir_all(blocked.join("x")).unwrap();
        assert!(write_atomic(&blocked, b"new").is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        let names: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }
}
