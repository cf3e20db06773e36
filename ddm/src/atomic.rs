//! Atomic file output: never a half-written file under the final name.
//!
//! A temporary file is named for its writer (process id and a counter), so that two writers
//! never share one. [`Staged`] keeps it in a separate folder that readers of the results
//! never scan (a dataset reader given `designs/` must not see a file a killed run left), and
//! [`clean_stale`] removes what writers that are no longer running left there. [`Staged`]
//! writes a set of files that must appear together: all are written and flushed before the
//! first is renamed into place, so a full disk or a failed write leaves none of them.
//!
//! Fault injection, for tests of kills and full disks: `TORPA_FAULT=abort:N` aborts the
//! process (as `kill -9` would) at the N-th write point of the process, `TORPA_FAULT=enospc:N`
//! fails it with "no space left on device". Write points, counted from 1: a temporary file
//! written and flushed, a rename into place. `TORPA_FAULT=count` prints each point on
//! standard error (`torpa-fault-point N`), to learn how many a run has.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A temporary file of another machine (a pod on shared storage, whose process ids this one
/// cannot see) counts as left behind once it is this old.
pub const FOREIGN_STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

/// This machine's name, as the kernel states it (a pod's own), else `HOSTNAME`, else "host".
/// Read once per process: every temporary file and lock names it.
fn host() -> &'static str {
    static HOST: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    HOST.get_or_init(|| {
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .map(|h| h.trim().replace(['~', '/'], "_"))
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "host".into())
    })
}

/// Whether the writer `(host, pid)` of a file last modified `modified` is gone: on this
/// machine, its process no longer runs (never judged without `/proc`); on another, the file
/// is older than [`FOREIGN_STALE_AFTER`] (its processes cannot be seen from here).
fn left_behind(writer_host: &str, pid: u32, modified: Option<std::time::SystemTime>) -> bool {
    if writer_host == host() {
        pid != std::process::id() && Path::new("/proc/self").exists() && !Path::new(&format!("/proc/{pid}")).exists()
    } else {
        modified.and_then(|t| t.elapsed().ok()).is_some_and(|age| age > FOREIGN_STALE_AFTER)
    }
}

/// A temporary name unique to this writer: `<host>~<pid>~<n>~<name>.tmp`.
fn temporary(dir: &Path, path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    dir.join(format!("{}~{}~{n}~{name}.tmp", host(), std::process::id()))
}

/// Write `bytes` to a hidden temporary file in the same folder, flush it, then rename it to
/// `path`.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = temporary(dir, path);
    let hidden = dir.join(format!(".{}", tmp.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()));
    commit(&hidden, path, bytes)
}

/// What `TORPA_FAULT` asks for: abort or fail at write point N, or count the points.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    Count,
    Abort(u64),
    NoSpace(u64),
}

fn fault() -> Fault {
    static FAULT: std::sync::OnceLock<Fault> = std::sync::OnceLock::new();
    *FAULT.get_or_init(|| {
        let Ok(v) = std::env::var("TORPA_FAULT") else { return Fault::None };
        match v.split_once(':') {
            _ if v == "count" => Fault::Count,
            Some(("abort", n)) => n.parse().map_or(Fault::None, Fault::Abort),
            Some(("enospc", n)) => n.parse().map_or(Fault::None, Fault::NoSpace),
            _ => Fault::None,
        }
    })
}

/// One write point passed: counted, and the injected fault applied when it is this one.
fn write_point() -> std::io::Result<()> {
    static POINTS: AtomicU64 = AtomicU64::new(0);
    let f = fault();
    if f == Fault::None {
        return Ok(());
    }
    let n = POINTS.fetch_add(1, Ordering::SeqCst) + 1;
    match f {
        Fault::Count => eprintln!("torpa-fault-point {n}"),
        Fault::Abort(k) if k == n => std::process::abort(),
        Fault::NoSpace(k) if k == n => return Err(std::io::Error::from_raw_os_error(28)),
        _ => {}
    }
    Ok(())
}

/// Write and flush `bytes` to `tmp` (removed again when that fails).
fn write_temporary(tmp: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let result = (|| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        write_point()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    result
}

fn rename(tmp: &Path, path: &Path) -> std::io::Result<()> {
    write_point()?;
    std::fs::rename(tmp, path)
}

/// Files written to temporaries in one folder and renamed into place together by
/// [`Staged::commit`], in the order they were added (put the one that marks the set complete
/// last). Until then no final name or folder is touched; temporaries not committed are
/// removed when the set is dropped.
#[derive(Debug)]
pub struct Staged {
    tmp_dir: PathBuf,
    files: Vec<(PathBuf, PathBuf)>,
}

impl Staged {
    pub fn new(tmp_dir: &Path) -> Staged {
        Staged { tmp_dir: tmp_dir.to_path_buf(), files: Vec::new() }
    }

    /// Write `bytes` for `path` to a temporary file, flushed.
    pub fn add(&mut self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        let slot = self.reserve(path)?;
        // A file that could not be written takes no place in the set.
        slot.write(bytes).inspect_err(|_| {
            self.files.pop();
        })
    }

    /// Take `path`'s place in the set now (its rename comes in this order) and give the
    /// [`Slot`] that writes its temporary, from any thread: writers of several files then
    /// encode and flush side by side. A slot never written fails the commit (nothing after
    /// it is placed).
    pub fn reserve(&mut self, path: &Path) -> std::io::Result<Slot> {
        std::fs::create_dir_all(&self.tmp_dir)?;
        let tmp = temporary(&self.tmp_dir, path);
        self.files.push((tmp.clone(), path.to_path_buf()));
        Ok(Slot { tmp, path: path.to_path_buf() })
    }

    /// Rename every file into place. A folder a file needs that is not there yet is never
    /// made empty: it is built around the file among the temporaries and renamed into place
    /// with it, so that a kill between the two leaves no empty partition folder that a
    /// dataset reader trips over. When a rename fails, the files not yet renamed are
    /// removed: the last file, the one that marks the set complete, is then never in place.
    pub fn commit(mut self) -> std::io::Result<()> {
        let files = std::mem::take(&mut self.files);
        for (k, (tmp, path)) in files.iter().enumerate() {
            if let Err(e) = place(tmp, path) {
                for (tmp, _) in &files[k..] {
                    let _ = std::fs::remove_file(tmp);
                }
                return Err(e);
            }
        }
        Ok(())
    }
}

/// Rename the temporary `tmp` to `path`. Where `path`'s folder is missing, the missing
/// folders are made beside `tmp` (in `<tmp>.d/`), `tmp` moved into them, and the topmost
/// renamed into place: the folders appear with their file.
fn place(tmp: &Path, path: &Path) -> std::io::Result<()> {
    let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) else { return rename(tmp, path) };
    let Some(top) = dir.ancestors().take_while(|a| !a.exists()).last() else {
        return match rename(tmp, path) {
            // Another writer removed the folder it had emptied (see [`remove_with_empty_parents`])
            // between the two steps: build it again.
            Err(e) if e.kind() == std::io::ErrorKind::NotFound && tmp.exists() => place(tmp, path),
            other => other,
        };
    };
    let (Some(base), Some(tmp_dir)) = (top.parent(), tmp.parent()) else { return rename(tmp, path) };
    let stage = tmp_dir.join(format!("{}.d", tmp.file_name().map(|n| n.to_string_lossy()).unwrap_or_default()));
    let relative = path.strip_prefix(base).map_err(std::io::Error::other)?;
    let staged = stage.join(relative);
    std::fs::create_dir_all(staged.parent().unwrap_or(&stage))?;
    std::fs::rename(tmp, &staged)?;
    let staged_top = stage.join(top.strip_prefix(base).map_err(std::io::Error::other)?);
    let result = (|| {
        std::fs::create_dir_all(base)?;
        rename(&staged_top, top)
    })();
    let result = match result {
        // Another writer put the folder in place meanwhile (shards of one run, or tracks of
        // one): into it. Any other failure (a full disk) is the commit's.
        Err(e)
            if matches!(e.kind(), std::io::ErrorKind::AlreadyExists | std::io::ErrorKind::DirectoryNotEmpty)
                && staged.exists()
                && top.is_dir() =>
        {
            std::fs::create_dir_all(dir).and_then(|()| std::fs::rename(&staged, path))
        }
        other => other,
    };
    if result.is_err() && staged.exists() {
        let _ = std::fs::rename(&staged, tmp);
    }
    let _ = std::fs::remove_dir_all(&stage);
    result
}

/// Remove `path` and then each of its folders that it leaves empty, up to (not including)
/// `root`. A writer committing into one of them meanwhile makes it again.
pub fn remove_with_empty_parents(path: &Path, root: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e),
    }
    remove_empty_parents(path, root);
    Ok(())
}

fn remove_empty_parents(path: &Path, root: &Path) {
    for dir in path.ancestors().skip(1) {
        if dir == root || !dir.starts_with(root) || std::fs::remove_dir(dir).is_err() {
            break;
        }
    }
}

/// One file's place in a [`Staged`] set, reserved in order and written from any thread.
#[derive(Debug)]
pub struct Slot {
    tmp: PathBuf,
    path: PathBuf,
}

impl Slot {
    /// The file's final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Write `bytes` to the temporary, flushed (as [`Staged::add`]).
    pub fn write(&self, bytes: &[u8]) -> std::io::Result<()> {
        write_temporary(&self.tmp, bytes)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for (tmp, _) in &self.files {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

fn commit(tmp: &Path, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_temporary(tmp, bytes)?;
    let result = rename(tmp, path);
    if result.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    result
}

/// Remove the temporary files in `tmp_dir` that killed writers left (`Staged`'s, and
/// `write`'s hidden ones beside their files): this machine's whose
/// process is no longer running, and other machines' older than [`FOREIGN_STALE_AFTER`].
/// Returns how many. Where running processes cannot be told (no `/proc`), only other
/// machines' old files are removed.
pub fn clean_stale(tmp_dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(tmp_dir) else { return 0 };
    let mut removed = 0;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        // `write`'s temporaries are hidden (a leading dot) beside their file.
        let parts: Vec<&str> = name.strip_prefix('.').unwrap_or(&name).splitn(4, '~').collect();
        let [writer_host, pid, _, rest] = parts[..] else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        let folder = rest.ends_with(".tmp.d");
        if !rest.ends_with(".tmp") && !folder {
            continue;
        }
        let modified = e.metadata().and_then(|m| m.modified()).ok();
        if left_behind(writer_host, pid, modified) {
            // A `.tmp.d` folder holds a file with the folders it was to be renamed in with.
            let gone = if folder { std::fs::remove_dir_all(e.path()) } else { std::fs::remove_file(e.path()) };
            removed += usize::from(gone.is_ok());
        }
    }
    removed
}

/// Who holds a lock: the writer's machine and process, the process's start (the kernel's boot
/// id and the process's start time since boot: a process id that is in use again — torpa is
/// PID 1 in its container, a retried pod has the same host name and PID — belongs to another
/// process), and since when.
#[derive(Debug, Clone, PartialEq)]
pub struct Holder {
    pub host: String,
    pub pid: u32,
    /// `<boot id>-<start time in clock ticks>`; `None` in a lock of an older torpa.
    pub start: Option<String>,
    pub since: Option<std::time::SystemTime>,
}

/// The start of process `pid` on this machine: the boot id and field 22 of
/// `/proc/<pid>/stat` (its start time since boot); `None` when it is not running or `/proc`
/// cannot tell.
fn process_start(pid: u32) -> Option<String> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces or ')': the fields
    // after the last ')' are 3, 4, …; the start time is field 22.
    let start = stat.rsplit_once(')')?.1.split_whitespace().nth(19)?;
    let boot = std::fs::read_to_string("/proc/sys/kernel/random/boot_id").unwrap_or_default();
    Some(format!("{}-{start}", boot.trim()))
}

impl Holder {
    /// Whether the holder still runs. A lock that names no holder (empty or cut short, as a
    /// full disk leaves it) holds nothing. On this machine: its process runs and is the one
    /// that wrote the lock (same start; a lock without one, of an older torpa, counts only if
    /// that process is a torpa); where `/proc` cannot tell, it is taken to run. On another
    /// machine: its lock is younger than [`FOREIGN_STALE_AFTER`].
    fn alive(&self) -> bool {
        if self.host.is_empty() || self.pid == 0 {
            return false;
        }
        if self.host != host() {
            return !left_behind(&self.host, self.pid, self.since);
        }
        if !Path::new("/proc/self").exists() {
            return true;
        }
        let Some(now) = process_start(self.pid) else { return false };
        match &self.start {
            Some(start) => *start == now,
            None => std::fs::read_to_string(format!("/proc/{}/comm", self.pid)).is_ok_and(|c| c.trim() == "torpa"),
        }
    }

    /// The holder a lock file's text names: `<host>~<pid>~<start>`.
    fn parse(text: &str, since: Option<std::time::SystemTime>) -> Holder {
        let mut parts = text.trim().splitn(3, '~');
        let host = parts.next().unwrap_or_default().to_string();
        let pid = parts.next().and_then(|p| p.parse().ok()).unwrap_or(0);
        let start = parts.next().map(str::to_string).filter(|s| !s.is_empty());
        Holder { host, pid, start, since }
    }
}

/// A lock file, removed when dropped.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Take the lock file `path` (created exclusively, holding `<host>~<pid>~<start>`), or say who
/// holds it. A lock its holder left behind ([`Holder::alive`] says no: this machine's whose
/// process is gone or is another process now, another machine's older than
/// [`FOREIGN_STALE_AFTER`], an empty or cut one) is taken over.
pub fn lock(path: &Path) -> std::io::Result<Result<Lock, Holder>> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let me = format!("{}~{}~{}", host(), std::process::id(), process_start(std::process::id()).unwrap_or_default());
    for _ in 0..3 {
        match std::fs::OpenOptions::new().write(true).create_new(true).open(path) {
            Ok(mut f) => {
                f.write_all(me.as_bytes())?;
                return Ok(Ok(Lock { path: path.to_path_buf() }));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let text = std::fs::read_to_string(path).unwrap_or_default();
                let holder = Holder::parse(&text, std::fs::metadata(path).and_then(|m| m.modified()).ok());
                if holder.alive() {
                    return Ok(Err(holder));
                }
                let _ = std::fs::remove_file(path);
            }
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other(format!("{}: could not take the lock", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lock names its holder beyond host and PID (issue 22, item 3): a PID in use again by
    /// another process (init, a retried pod's torpa) does not hold it, nor does an empty or cut
    /// lock; the process that wrote it does.
    #[test]
    fn a_lock_is_held_by_the_process_that_wrote_it_not_by_its_pid() {
        let dir = std::env::temp_dir().join(format!("torpa-lock-start-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.lock");
        let me = host();
        let mut child = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        let (pid, start) = (child.id(), process_start(child.id()).unwrap());
        for (text, held) in [
            (format!("{me}~{pid}~{start}"), true),
            // The same PID, another process: it started at another time.
            (format!("{me}~{pid}~{}-1", start.split('-').next().unwrap()), false),
            // An older torpa's lock on a PID that is no torpa (the repro: init, PID 1).
            (format!("{me}~1"), false),
            (format!("{me}~{pid}"), false),
            // Empty or cut short (a full disk): no holder.
            (String::new(), false),
            (format!("{me}~"), false),
            (me.to_string(), false),
        ] {
            std::fs::write(&path, &text).unwrap();
            let taken = lock(&path).unwrap();
            assert_eq!(taken.is_err(), held, "lock {text:?}");
            drop(taken);
            let _ = std::fs::remove_file(&path);
        }
        // A lock this process takes names its start, and holds against the next taker.
        let mine = lock(&path).unwrap().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, format!("{me}~{}~{}", std::process::id(), process_start(std::process::id()).unwrap()));
        assert!(lock(&path).unwrap().is_err());
        drop(mine);
        child.kill().unwrap();
        child.wait().unwrap();
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_dead_writers_leftover_is_removed_a_live_ones_kept() {
        let dir = std::env::temp_dir().join(format!("torpa-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let me = host();
        // No process has pid 4194305 (above Linux's pid_max of 2^22).
        let dead = dir.join(format!("{me}~4194305~0~part-0.parquet.tmp"));
        let live = dir.join(format!("{me}~{}~99~part-0.parquet.tmp", std::process::id()));
        // Another pod's file, fresh: its writer may be running.
        let foreign = dir.join("another-pod~12~0~part-0.parquet.tmp");
        for f in [&dead, &live, &foreign] {
            std::fs::write(f, b"half").unwrap();
        }
        assert_eq!(clean_stale(&dir), 1);
        assert!(!dead.exists() && live.exists() && foreign.exists());
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn reserved_slots_written_from_threads_are_placed_in_reserve_order() {
        let dir = std::env::temp_dir().join(format!("torpa-slots-{}", std::process::id()));
        let tmp = dir.join("tmp");
        let (a, b, c) = (dir.join("a.parquet"), dir.join("b.csv"), dir.join("summary.json"));
        let mut s = Staged::new(&tmp);
        let (sa, sb) = (s.reserve(&a).unwrap(), s.reserve(&b).unwrap());
        std::thread::scope(|scope| {
            scope.spawn(|| sb.write(b"b").unwrap());
            scope.spawn(|| sa.write(b"a").unwrap());
        });
        s.add(&c, b"c").unwrap();
        assert!(!a.exists() && !b.exists());
        s.commit().unwrap();
        assert_eq!(
            [a.as_path(), &b, &c].map(|p| std::fs::read(p).unwrap()),
            [b"a".to_vec(), b"b".to_vec(), b"c".to_vec()]
        );
        // A slot never written fails the commit: what comes after it (the summary) is not
        // placed, and no temporary stays.
        std::fs::remove_file(&c).unwrap();
        let mut s = Staged::new(&tmp);
        let _unwritten = s.reserve(&a).unwrap();
        s.add(&c, b"c").unwrap();
        assert!(s.commit().is_err());
        assert!(!c.exists(), "the completing file is never in place after a missing one");
        assert_eq!(std::fs::read_dir(&tmp).unwrap().count(), 0);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_staged_set_appears_whole_or_not_at_all() {
        let dir = std::env::temp_dir().join(format!("torpa-staged-{}", std::process::id()));
        let tmp = dir.join("tmp");
        let (a, b) = (dir.join("designs/track=x/part-0.parquet"), dir.join("runs/track=x/part-0.parquet"));
        let mut s = Staged::new(&tmp);
        s.add(&a, b"designs").unwrap();
        s.add(&b, b"runs").unwrap();
        assert!(!a.exists() && !dir.join("designs").exists(), "nothing in place before the commit");
        s.commit().unwrap();
        assert_eq!((std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap()), (b"designs".to_vec(), b"runs".to_vec()));
        assert_eq!(std::fs::read_dir(&tmp).unwrap().count(), 0, "nothing left behind");
        // A set dropped before its commit leaves nothing.
        let mut s = Staged::new(&tmp);
        s.add(&dir.join("pareto/track=x/part-0.parquet"), b"pareto").unwrap();
        drop(s);
        assert_eq!(std::fs::read_dir(&tmp).unwrap().count(), 0);
        assert!(!dir.join("pareto").exists());
        // A rename that fails (the folder's place is taken by a file): the files after it are
        // not put in place, its temporaries go, and so do the folders the commit made.
        std::fs::write(dir.join("blocked"), b"a file").unwrap();
        let mut s = Staged::new(&tmp);
        let first = dir.join("best/track=x/part-0.parquet");
        s.add(&first, b"best").unwrap();
        s.add(&dir.join("blocked/track=x/part-0.parquet"), b"never").unwrap();
        s.add(&dir.join("plots/x.svg"), b"svg").unwrap();
        assert!(s.commit().is_err());
        assert!(first.exists(), "renamed before the failure");
        assert!(!dir.join("plots").exists());
        assert_eq!(std::fs::read_dir(&tmp).unwrap().count(), 0);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_lock_is_held_once_and_a_dead_holders_is_taken_over() {
        let dir = std::env::temp_dir().join(format!("torpa-lock-{}", std::process::id()));
        let path = dir.join("t.lock");
        let held = lock(&path).unwrap().expect("free");
        let holder = lock(&path).unwrap().expect_err("held by this process");
        assert_eq!((holder.host, holder.pid), (host().to_string(), std::process::id()));
        drop(held);
        assert!(!path.exists(), "released when dropped");
        std::fs::write(&path, format!("{}~4194305", host())).unwrap();
        let taken = lock(&path).unwrap().expect("a dead holder's lock is taken over");
        drop(taken);
        std::fs::write(&path, "another-pod~12").unwrap();
        assert!(lock(&path).unwrap().is_err(), "another machine's fresh lock holds");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
