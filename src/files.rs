//! Files written safely: one file replaced atomically ([`write_atomic`]), one writer per folder
//! ([`DirLock`]), and a set of outputs that appears whole or not at all ([`OutputSet`]).
//!
//! Must not: know what the files hold.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Whether `e` is the machine's fault, not the input's: a full disk (ENOSPC), the file-size
/// limit (EFBIG), a quota (EDQUOT) or a failing disk (EIO).
pub fn is_resource_error(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::StorageFull | io::ErrorKind::FileTooLarge | io::ErrorKind::QuotaExceeded
    ) || matches!(e.raw_os_error(), Some(5 | 27 | 28 | 122))
}

/// Marker file of a folder written as an [`OutputSet`]; it names the command that wrote it.
pub const OUTPUT_MARKER: &str = ".railfault-output";

/// Whether `dir` is an output set of `railfault KIND` (its marker names the command).
pub fn is_output_of(dir: &Path, kind: &str) -> bool {
    fs::read_to_string(dir.join(OUTPUT_MARKER)).is_ok_and(|m| m.trim() == kind)
}
/// Lock file of a folder that a railfault process is writing.
pub const LOCK_FILE: &str = ".railfault.lock";

/// Errors of safe writing, naming the path.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    /// The folder holds something railfault did not write, or an input of the command.
    #[error("{path}: {why}")]
    Refused { path: PathBuf, why: String },
    /// A signal asked the process to stop before the set was swapped in.
    #[error("{path}: stopped by signal {signal} before the outputs were swapped in; the folder is as it was")]
    Cancelled { path: PathBuf, signal: i32 },
    /// Another process holds the folder.
    #[error(
        "{path} is being written by railfault pid {pid} on host {host}; wait for it to finish, \
         or, if no railfault process is running there, remove {lock}"
    )]
    Locked {
        path: PathBuf,
        host: String,
        pid: u32,
        lock: PathBuf,
    },
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The folder holding `path` (`.` for a bare name) and `path`'s own name, if it has one.
fn parent_and_name(path: &Path) -> Option<(PathBuf, String)> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Some((parent, name))
}

/// This process's temporary sibling of `path` (`.NAME.tmp-PID`): written whole, then renamed
/// over `path`.
pub fn temporary_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes `bytes` to `path` through a temporary sibling and a rename, so `path` holds either
/// its old or its new content, never a part; the temporary is removed on failure.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    let _critical = crate::engine::cancel::critical();
    let tmp = temporary_sibling(path);
    let res = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = res {
        let _ = fs::remove_file(&tmp);
        return Err(io_err(&tmp)(e));
    }
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io_err(path)(e)
    })
}

/// This machine's host name.
fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .or_else(|_| fs::read_to_string("/etc/hostname"))
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown-host".into())
}

/// The start time of process `pid` (clock ticks since boot), which tells a live process from a
/// later one that reused its pid; `None` when no such process exists (or /proc is absent).
fn process_start(pid: u32) -> Option<u64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Field 22, counted after the parenthesised command name (which may hold spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// An advisory lock on a folder: `folder/.railfault.lock` holds the holder's host, pid and
/// process start time. It is created whole (written to a private file, then hard-linked to its
/// name, which fails if the name exists), so no reader sees it empty. A lock whose holder is
/// provably gone (same host, no live process with that pid and start time) is taken over by the
/// one process that creates a token named after that file's inode (an exclusive link: of
/// processes that read the same stale lock one wins, the others look again and find the new
/// lock); any other lock is refused with how to clear it. Released when dropped.
#[derive(Debug)]
pub struct DirLock {
    path: PathBuf,
    _on_stop: crate::engine::cancel::RemoveOnStop,
}

/// What a lock file says and which file it is.
struct Held {
    host: String,
    pid: u32,
    start: u64,
    /// (device, inode) of the file read.
    id: (u64, u64),
}

fn read_held(path: &Path) -> io::Result<Held> {
    use std::io::Read;
    use std::os::unix::fs::MetadataExt;
    let f = File::open(path)?;
    let m = f.metadata()?;
    let mut text = String::new();
    f.take(4096).read_to_string(&mut text).unwrap_or_default();
    let mut it = text.lines();
    let host = it.next().unwrap_or("").trim().to_string();
    let pid: u32 = it.next().and_then(|s| s.trim().parse().ok()).unwrap_or(0);
    let start: u64 = it.next().and_then(|s| s.trim().parse().ok()).unwrap_or(0);
    Ok(Held {
        host,
        pid,
        start,
        id: (m.dev(), m.ino()),
    })
}

/// Whether the holder of a lock is provably gone: on this host, no live process with its pid
/// and start time.
fn is_gone(held: &Held) -> bool {
    held.host == host_name()
        && match process_start(held.pid) {
            None => Path::new("/proc/self").exists(),
            Some(s) => held.start != 0 && s != held.start,
        }
}

impl DirLock {
    /// Locks `dir` (which must exist) with `dir/.railfault.lock`.
    pub fn acquire(dir: &Path) -> Result<Self, FileError> {
        Self::at(dir.join(LOCK_FILE), dir)
    }

    /// Locks `dir` with the lock file `path` (which may lie outside it).
    pub fn at(path: PathBuf, dir: &Path) -> Result<Self, FileError> {
        let me = std::process::id();
        let text = format!(
            "{}\n{}\n{}\n",
            host_name(),
            me,
            process_start(me).unwrap_or(0)
        );
        // The lock's content, written whole before it takes the lock's name.
        let tmp = path.with_file_name(format!(
            "{}.new-{me}-{}",
            path.file_name().unwrap_or_default().to_string_lossy(),
            LOCK_SEQ.fetch_add(1, std::sync::atomic::Ordering::SeqCst)
        ));
        let _ = fs::remove_file(&tmp);
        (|| {
            let mut f = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
            f.write_all(text.as_bytes())?;
            f.sync_all()
        })()
        .map_err(|e| {
            let _ = fs::remove_file(&tmp);
            io_err(&tmp)(e)
        })?;
        let res = Self::take(&path, &tmp, dir);
        let _ = fs::remove_file(&tmp);
        res?;
        Ok(Self {
            _on_stop: crate::engine::cancel::remove_on_stop(path.clone()),
            path,
        })
    }

    /// Links `tmp` (the lock's content) to `path`, taking over a lock whose holder is gone.
    fn take(path: &Path, tmp: &Path, dir: &Path) -> Result<(), FileError> {
        for _ in 0..200 {
            match fs::hard_link(tmp, path) {
                Ok(()) => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io_err(path)(e)),
            }
            let held = match read_held(path) {
                Ok(h) => h,
                // Released (or taken aside) between the link and the read: try again.
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(e) => return Err(io_err(path)(e)),
            };
            if held.host.is_empty() || held.pid == 0 {
                return Err(FileError::Refused {
                    path: dir.to_path_buf(),
                    why: format!(
                        "is locked by {}, which names no holder (empty or damaged); if no \
                         railfault process is writing there, remove it",
                        path.display()
                    ),
                });
            }
            if !is_gone(&held) {
                return Err(FileError::Locked {
                    path: dir.to_path_buf(),
                    host: held.host,
                    pid: held.pid,
                    lock: path.to_path_buf(),
                });
            }
            // One process takes this stale file over: the one that creates the token named
            // after its inode. Only a token's holder removes a stale lock, so the file at `path`
            // is still that one; the others wait and look again.
            let name = path.file_name().unwrap_or_default().to_string_lossy();
            let token = path.with_file_name(format!("{name}.takeover-{}-{}", held.id.0, held.id.1));
            match fs::hard_link(tmp, &token) {
                Ok(()) => {
                    if read_held(path).map(|h| h.id).ok() == Some(held.id) {
                        let _ = fs::remove_file(path);
                    }
                    let linked = fs::hard_link(tmp, path);
                    let _ = fs::remove_file(&token);
                    match linked {
                        Ok(()) => return Ok(()),
                        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
                        Err(e) => return Err(io_err(path)(e)),
                    }
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                    // A token whose holder died mid-takeover is cleared.
                    if read_held(&token).is_ok_and(|t| t.pid != 0 && is_gone(&t)) {
                        let _ = fs::remove_file(&token);
                    }
                    std::thread::sleep(std::time::Duration::from_millis(5));
                }
                Err(e) => return Err(io_err(&token)(e)),
            }
        }
        Err(FileError::Refused {
            path: dir.to_path_buf(),
            why: format!("could not take the lock {}", path.display()),
        })
    }
}

/// Distinguishes the lock files one process prepares (threads may lock several folders).
static LOCK_SEQ: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

impl Drop for DirLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

/// Whether `inner` is `outer` or lies inside it (after resolving what exists of both).
pub fn is_within(inner: &Path, outer: &Path) -> bool {
    let resolve = |p: &Path| -> PathBuf {
        let abs = if p.is_absolute() {
            p.to_path_buf()
        } else {
            std::env::current_dir().unwrap_or_default().join(p)
        };
        // Canonicalize the longest existing ancestor, keep the rest as written.
        let mut head = abs.clone();
        let mut tail = Vec::new();
        while !head.exists() {
            match (head.file_name().map(|n| n.to_owned()), head.parent()) {
                (Some(n), Some(parent)) => {
                    tail.push(n);
                    head = parent.to_path_buf();
                }
                _ => break,
            }
        }
        let mut out = fs::canonicalize(&head).unwrap_or(head);
        for n in tail.into_iter().rev() {
            out.push(n);
        }
        out
    };
    resolve(inner).starts_with(resolve(outer))
}

/// Clears what a killed writer of `parent/name` left (it held the folder's lock, so no live
/// writer is mid-swap): a retired folder is put back where the output is missing (the writer
/// died between its two renames) and removed otherwise; then the kept entries (e.g. a study's
/// `sweep/`) that a staging folder had already taken over go back into the output, and the
/// staging folder is removed.
fn recover_leftovers(
    parent: &Path,
    name: &str,
    out: &Path,
    keep: &[&str],
) -> Result<(), FileError> {
    let prefix = format!(".{name}.");
    let Ok(entries) = fs::read_dir(parent) else {
        return Ok(());
    };
    let mut staging = Vec::new();
    let mut retired = Vec::new();
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let (list, pid) = match (rest.rsplit_once("-tmp-"), rest.rsplit_once("-old-")) {
            (Some((_, pid)), _) => (&mut staging, pid),
            (_, Some((_, pid))) => (&mut retired, pid),
            _ => continue,
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if pid != std::process::id() && process_start(pid).is_none() {
            list.push(e.path());
        }
    }
    for p in retired {
        if !out.exists() {
            fs::rename(&p, out).map_err(io_err(out))?;
        } else {
            let _ = fs::remove_dir_all(&p);
        }
    }
    for p in staging {
        if out.is_dir() {
            for k in keep {
                let (from, to) = (p.join(k), out.join(k));
                if from.exists() && !to.exists() {
                    fs::rename(&from, &to).map_err(io_err(&to))?;
                }
            }
        }
        let _ = fs::remove_dir_all(&p);
    }
    Ok(())
}

/// Recovers what a killed writer of the output folder `out` left (see [`OutputSet`]); a
/// command that works inside `out` before it begins its set (the study's sweep) calls this
/// first, so the earlier sweep is back in place before it looks for it.
pub fn recover(out: &Path, keep: &[&str]) -> Result<(), FileError> {
    let Some((parent, name)) = parent_and_name(out) else {
        return Ok(());
    };
    if !parent.is_dir() {
        return Ok(());
    }
    let _lock = DirLock::at(parent.join(format!(".{name}.lock")), out)?;
    recover_leftovers(&parent, &name, out, keep)
}

/// A set of output files that replaces a folder whole: files are written into a private
/// staging sibling, and [`OutputSet::commit`] swaps it in with renames. A folder is replaced
/// only if it is absent, empty, or an earlier output of the same command (its
/// [`OUTPUT_MARKER`]); entries named in `keep` (e.g. a study's `sweep/`) are carried over.
/// Dropped without a commit, the staging folder is removed and the old folder is untouched.
#[derive(Debug)]
pub struct OutputSet {
    out: PathBuf,
    tmp: PathBuf,
    kind: String,
    keep: Vec<String>,
    _on_stop: crate::engine::cancel::RemoveOnStop,
    _lock: DirLock,
    committed: bool,
}

impl OutputSet {
    /// Starts a set for folder `out`, written by command `kind`; `inputs` are the files and
    /// folders the command reads, which the set must not replace.
    pub fn begin(
        out: &Path,
        kind: &str,
        inputs: &[&Path],
        keep: &[&str],
    ) -> Result<Self, FileError> {
        Self::check(out, kind, inputs, keep)?;
        let refuse = |why: String| FileError::Refused {
            path: out.to_path_buf(),
            why,
        };
        let (parent, name) =
            parent_and_name(out).ok_or_else(|| refuse("names no folder".into()))?;
        fs::create_dir_all(&parent).map_err(io_err(&parent))?;
        let lock = DirLock::at(parent.join(format!(".{name}.lock")), out)?;
        recover_leftovers(&parent, &name, out, keep)?;
        let tmp = parent.join(format!(".{name}.{kind}-tmp-{}", std::process::id()));
        let _ = fs::remove_dir_all(&tmp);
        let on_stop = crate::engine::cancel::remove_on_stop(tmp.clone());
        fs::create_dir(&tmp).map_err(io_err(&tmp))?;
        Ok(Self {
            out: out.to_path_buf(),
            tmp,
            kind: kind.to_string(),
            keep: keep.iter().map(|s| s.to_string()).collect(),
            _on_stop: on_stop,
            _lock: lock,
            committed: false,
        })
    }

    /// Whether [`OutputSet::begin`] would accept `out` (a command that works for a long time
    /// before it begins its set checks this first); touches nothing.
    pub fn check(out: &Path, kind: &str, inputs: &[&Path], keep: &[&str]) -> Result<(), FileError> {
        let refuse = |why: String| FileError::Refused {
            path: out.to_path_buf(),
            why,
        };
        for input in inputs {
            let inside_kept = keep.iter().any(|k| is_within(input, &out.join(k)));
            if is_within(input, out) && !inside_kept {
                return Err(refuse(format!(
                    "holds the input {}; replacing the folder would destroy it: choose another \
                     output folder",
                    input.display()
                )));
            }
        }
        match fs::symlink_metadata(out) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(io_err(out)(e)),
            Ok(m) if !m.is_dir() => {
                return Err(refuse(
                    "exists and is not a folder; name a new folder, an empty one or an earlier \
                     output of this command"
                        .into(),
                ))
            }
            Ok(_) => {
                let marker = fs::read_to_string(out.join(OUTPUT_MARKER)).ok();
                let mut entries = Vec::new();
                for e in fs::read_dir(out).map_err(io_err(out))? {
                    let e = e.map_err(io_err(out))?;
                    entries.push(e.file_name().to_string_lossy().into_owned());
                }
                let ours = marker.as_deref().map(str::trim) == Some(kind);
                let only_kept = entries.iter().all(|n| keep.contains(&n.as_str()));
                if !ours && !only_kept {
                    let what = match marker {
                        Some(k) => format!("an output of `railfault {}`", k.trim()),
                        None => "files railfault did not write".into(),
                    };
                    return Err(refuse(format!(
                        "holds {what}; name a new or empty folder, or an earlier output of \
                         `railfault {kind}`"
                    )));
                }
            }
        }
        if parent_and_name(out).is_none() {
            return Err(refuse("names no folder".into()));
        }
        Ok(())
    }

    /// The staging folder files are written into.
    pub fn dir(&self) -> &Path {
        &self.tmp
    }

    /// Writes one file of the set.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<(), FileError> {
        let p = self.tmp.join(name);
        fs::write(&p, bytes).map_err(io_err(&p))
    }

    /// Swaps the set in: the old folder's kept entries move into the set, the old folder is
    /// retired, the set takes its name. On failure the old folder is restored.
    pub fn commit(mut self) -> Result<(), FileError> {
        // A stop request (SIGINT/SIGTERM/SIGHUP) drops the set: the old outputs stay whole.
        if let Some(signal) = crate::engine::cancel::requested() {
            return Err(FileError::Cancelled {
                path: self.out.clone(),
                signal,
            });
        }
        // The renames are not cut by a signal's watcher: the set is swapped in whole or not at all.
        let _critical = crate::engine::cancel::critical();
        fs::write(self.tmp.join(OUTPUT_MARKER), format!("{}\n", self.kind))
            .map_err(io_err(&self.tmp))?;
        let mut moved = Vec::new();
        let undo = |moved: &[String], tmp: &Path, out: &Path| {
            for k in moved {
                let _ = fs::rename(tmp.join(k), out.join(k));
            }
        };
        let exists = self.out.exists();
        if exists {
            for k in &self.keep {
                let from = self.out.join(k);
                if from.exists() {
                    if let Err(e) = fs::rename(&from, self.tmp.join(k)) {
                        undo(&moved, &self.tmp, &self.out);
                        return Err(io_err(&from)(e));
                    }
                    moved.push(k.clone());
                }
            }
        }
        let old = self.tmp.with_file_name(
            self.tmp
                .file_name()
                .unwrap()
                .to_string_lossy()
                .replace("-tmp-", "-old-"),
        );
        if exists {
            if let Err(e) = fs::rename(&self.out, &old) {
                undo(&moved, &self.tmp, &self.out);
                return Err(io_err(&self.out)(e));
            }
        }
        if let Err(e) = fs::rename(&self.tmp, &self.out) {
            if exists {
                let _ = fs::rename(&old, &self.out);
                undo(&moved, &self.tmp, &self.out);
            }
            return Err(io_err(&self.out)(e));
        }
        self.committed = true;
        let _ = fs::remove_dir_all(&old);
        Ok(())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// Largest scenario file read (bytes): a scenario is a small TOML file.
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// Default largest table (runs.csv) read (bytes): 1 GiB holds ~5 million rows of 8 points,
/// ten times a GPU-scale sweep; `RAILFAULT_MAX_TABLE_MIB` overrides it.
pub const DEFAULT_MAX_TABLE_BYTES: u64 = 1 << 30;

/// The largest table a command reads (bytes) (`RAILFAULT_MAX_TABLE_MIB`, else the default).
pub fn max_table_bytes() -> u64 {
    std::env::var("RAILFAULT_MAX_TABLE_MIB")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map_or(DEFAULT_MAX_TABLE_BYTES, |mib| mib.saturating_mul(1 << 20))
}

/// Reads at most `cap` bytes of `path` (a special file such as a pipe or /dev/zero included),
/// refusing a larger one with a message naming `what` and the limit, so no input can grow
/// memory without bound.
pub fn read_capped(path: &Path, cap: u64, what: &str) -> Result<Vec<u8>, FileError> {
    use std::io::Read;
    let f = File::open(path).map_err(io_err(path))?;
    check_size(path, &f, cap, what)?;
    let mut bytes = Vec::new();
    f.take(cap + 1)
        .read_to_end(&mut bytes)
        .map_err(io_err(path))?;
    if bytes.len() as u64 > cap {
        return Err(too_large(path, cap, what));
    }
    Ok(bytes)
}

fn too_large(path: &Path, cap: u64, what: &str) -> FileError {
    FileError::Refused {
        path: path.to_path_buf(),
        why: format!(
            "larger than the {} MiB allowed for {what}",
            cap as f64 / (1u64 << 20) as f64
        ),
    }
}

/// Refuses a regular file larger than `cap` before anything is read, and a character or block
/// device (/dev/zero, a disk), which is never a table or a manifest; pipes are read up to `cap`.
pub fn check_size(path: &Path, f: &File, cap: u64, what: &str) -> Result<(), FileError> {
    use std::os::unix::fs::FileTypeExt;
    let m = f.metadata().map_err(io_err(path))?;
    let t = m.file_type();
    if t.is_char_device() || t.is_block_device() {
        return Err(FileError::Refused {
            path: path.to_path_buf(),
            why: format!(
                "is a device, not a file: read without end, it would be larger than the {} MiB \
                 allowed for {what}",
                cap as f64 / (1u64 << 20) as f64
            ),
        });
    }
    if t.is_file() && m.len() > cap {
        return Err(too_large(path, cap, what));
    }
    Ok(())
}

/// `path` opened for streaming: refused like [`read_capped`] refuses it, and then read through
/// a limit, so a growing file or a pipe is cut (and refused) at `cap` bytes.
pub fn open_capped(path: &Path, cap: u64, what: &'static str) -> Result<CappedReader, FileError> {
    let f = File::open(path).map_err(io_err(path))?;
    check_size(path, &f, cap, what)?;
    Ok(CappedReader {
        inner: io::BufReader::with_capacity(1 << 16, f),
        left: cap,
        cap,
        what,
    })
}

/// A reader that fails once more than its cap has been read (see [`open_capped`]).
pub struct CappedReader {
    inner: io::BufReader<File>,
    left: u64,
    cap: u64,
    what: &'static str,
}

impl io::Read for CappedReader {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let want = buf
            .len()
            .min(self.left.saturating_add(1).min(usize::MAX as u64) as usize);
        let n = self.inner.read(&mut buf[..want])?;
        if n as u64 > self.left {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!(
                    "larger than the {} MiB allowed for {}",
                    self.cap as f64 / (1u64 << 20) as f64,
                    self.what
                ),
            ));
        }
        self.left -= n as u64;
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder for one test.
    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("railfault-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_stale_lock_is_taken_over_by_exactly_one_of_many_racers() {
        // Threads of one process share its pid, so a lock one of them holds is live to the
        // others: of racers that all read the same stale lock, exactly one may win each round.
        let dir = scratch("lock-race");
        let dead = {
            let mut c = std::process::Command::new("true").spawn().unwrap();
            let pid = c.id();
            c.wait().unwrap();
            pid
        };
        let racers = 8;
        for round in 0..100 {
            fs::write(dir.join(LOCK_FILE), format!("{}\n{dead}\n1\n", host_name())).unwrap();
            let barrier = std::sync::Arc::new(std::sync::Barrier::new(racers));
            let handles: Vec<_> = (0..racers)
                .map(|_| {
                    let (dir, barrier) = (dir.clone(), barrier.clone());
                    std::thread::spawn(move || {
                        barrier.wait();
                        DirLock::acquire(&dir).ok()
                    })
                })
                .collect();
            let held: Vec<DirLock> = handles
                .into_iter()
                .filter_map(|h| h.join().unwrap())
                .collect();
            assert_eq!(
                held.len(),
                1,
                "round {round}: {} racers hold the lock",
                held.len()
            );
            let text = fs::read_to_string(dir.join(LOCK_FILE)).unwrap();
            assert!(
                text.contains(&format!("\n{}\n", std::process::id())),
                "{text}"
            );
            drop(held);
            assert!(
                !dir.join(LOCK_FILE).exists(),
                "round {round}: the lock outlived its holder"
            );
            let strays: Vec<_> = fs::read_dir(&dir).unwrap().flatten().collect();
            assert!(
                strays.is_empty(),
                "round {round}: {strays:?} left beside the lock"
            );
        }
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_empty_lock_is_refused_saying_it_names_no_holder() {
        let dir = scratch("lock-empty");
        fs::write(dir.join(LOCK_FILE), "").unwrap();
        let e = DirLock::acquire(&dir).unwrap_err().to_string();
        assert!(
            e.contains("names no holder") && e.contains(LOCK_FILE),
            "{e}"
        );
        assert!(!e.contains("pid 0"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }

    #[test]
    fn devices_and_oversized_files_are_refused_before_they_are_read() {
        let e = read_capped(Path::new("/dev/zero"), 1 << 20, "a table").unwrap_err();
        assert!(e.to_string().contains("is a device"), "{e}");
        let dir = scratch("caps");
        let big = dir.join("big.csv");
        // Sparse: 4 GiB long, nothing written; refused by its length alone.
        File::create(&big).unwrap().set_len(4 << 30).unwrap();
        let e = read_capped(&big, 1 << 20, "a table").unwrap_err();
        assert!(e.to_string().contains("1 MiB allowed for a table"), "{e}");
        let _ = fs::remove_dir_all(&dir);
    }
}
