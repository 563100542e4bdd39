//! The recently used workspaces ("Workspace → Open recent"), most recent first, kept in
//! `recent.json` in the user's data folder ([`super::demo::data_dir`]):
//!
//! ```json
//! { "format_version": 1, "workspaces": ["/home/me/study/workspace.json", "/home/me/b/ws2.json"] }
//! ```
//!
//! A workspace joins the list when it is opened from its file or saved (also by "Save as…"); the demo
//! has its own menu item and is not listed. Paths are absolute (the folder made canonical, the file
//! name kept) and listed once; at most [`MAX_ENTRIES`]. Each change re-reads the file first and saves
//! it atomically, holding an advisory lock on `recent.json.lock` beside it (the lock file stays; a
//! change waits at most [`LOCK_WAIT`] for another window's, and goes ahead unlocked where the system
//! cannot lock), so windows changing the list at the same instant each add to one list instead of
//! dropping each other's entries; the menu re-reads it every few seconds while it is open. Fields
//! this build does not know are ignored. A list from a newer build (a higher `format_version`) is
//! read but not written. A list that cannot be read (damaged) is moved aside to
//! `recent.unreadable.json` before anything replaces it, and the next change writes a new one from
//! the list in memory. Each kind of problem is reported once per window, not at every open and save.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::fsutil;

/// Version of `recent.json`.
pub const FORMAT_VERSION: u32 = 1;

/// How many workspaces the list keeps.
pub const MAX_ENTRIES: usize = 10;

/// How long the open menu trusts its copy of the list (and of which entries exist).
const REFRESH: Duration = Duration::from_secs(2);

/// How long a change waits for another window's change to the list to end. Past it, the change goes
/// ahead unlocked (a window that hangs while holding the lock must not freeze the others).
pub const LOCK_WAIT: Duration = Duration::from_secs(2);

#[derive(Debug, Serialize, Deserialize)]
struct RecentFile {
    format_version: u32,
    workspaces: Vec<PathBuf>,
}

/// The list and where it is kept (`None`: kept in memory only, as in tests).
#[derive(Debug, Default)]
pub struct Recent {
    file: Option<PathBuf>,
    entries: Vec<PathBuf>,
    /// Which entries are files, as of `checked`.
    exists: Vec<bool>,
    checked: Option<Instant>,
    /// How long a change waits for the lock ([`LOCK_WAIT`]).
    lock_wait: Duration,
    /// The kinds of problem reported already ([`Problem`] bits; each is reported once).
    reported: u8,
}

/// The kinds of problem with the list file, each reported once per window.
#[derive(Debug, Clone, Copy)]
enum Problem {
    /// Damaged (moved aside, or not even that).
    Unreadable = 1,
    /// From a newer build (read, not written).
    Newer = 2,
    /// Could not be saved.
    Unsaved = 4,
}

impl Recent {
    /// The list kept in `file`. A file that does not exist is an empty list; the second value is a
    /// problem to report (a list moved aside as unreadable, or one from a newer build).
    pub fn load(file: Option<PathBuf>) -> (Self, Option<String>) {
        let mut r = Self {
            file,
            lock_wait: LOCK_WAIT,
            ..Self::default()
        };
        let problem = r.reread().1.and_then(|(k, e)| r.once(k, e));
        (r, problem)
    }

    /// The workspaces, most recent first.
    pub fn entries(&self) -> &[PathBuf] {
        &self.entries
    }

    /// The entries with whether each is a file, re-read from the list file (and checked on disk) when
    /// the last look is older than a few seconds: for the open menu, which is drawn every frame.
    pub fn refreshed(&mut self) -> (Vec<(PathBuf, bool)>, Option<String>) {
        let stale = self.checked.is_none_or(|t| t.elapsed() >= REFRESH);
        let mut problem = None;
        if stale {
            problem = self.reread().1.and_then(|(k, e)| self.once(k, e));
            self.exists = self.entries.iter().map(|p| p.is_file()).collect();
            self.checked = Some(Instant::now());
        }
        let listed = self
            .entries
            .iter()
            .cloned()
            .zip(self.exists.iter().copied().chain(std::iter::repeat(false)))
            .collect();
        (listed, problem)
    }

    /// Puts `workspace` first in the list and saves it. Returns the problems to report (the list
    /// could not be read or saved), each kind the first time it occurs; the list in memory has the
    /// workspace first either way.
    pub fn add(&mut self, workspace: &Path) -> Option<String> {
        let _lock = self.lock();
        let (writable, read) = self.reread();
        let p = fsutil::absolute_path(workspace);
        self.entries
            .retain(|e| e != &p && !fsutil::same_file(e, &p));
        self.entries.insert(0, p);
        self.entries.truncate(MAX_ENTRIES);
        self.checked = None;
        let saved = if writable { self.save().err() } else { None };
        let problems: Vec<String> = read
            .into_iter()
            .chain(saved)
            .filter_map(|(k, e)| self.once(k, e))
            .collect();
        (!problems.is_empty()).then(|| problems.join("; "))
    }

    /// Empties the list and saves it; `Err` says why it could not be saved.
    pub fn clear(&mut self) -> Result<(), String> {
        let _lock = self.lock();
        let (writable, problem) = self.reread();
        self.entries.clear();
        self.checked = None;
        if !writable {
            return Err(problem.map(|(_, e)| e).unwrap_or_default());
        }
        self.save().map_err(|(_, e)| e)
    }

    /// The advisory lock on the list's lock file (made, with its folder, when missing), held until
    /// the returned file is dropped; `None` (go ahead unlocked) when the list is in memory only, when
    /// the lock file cannot be made (the folder is not writable: the save then fails and says so),
    /// when the system cannot lock files, or after waiting [`Self::lock_wait`].
    fn lock(&self) -> Option<std::fs::File> {
        let file = self.file.as_ref()?;
        let mut name = file.file_name()?.to_os_string();
        name.push(".lock");
        if let Some(dir) = file.parent() {
            std::fs::create_dir_all(dir).ok()?;
        }
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(file.with_file_name(name))
            .ok()?;
        let start = Instant::now();
        loop {
            match lock.try_lock() {
                Ok(()) => return Some(lock),
                Err(std::fs::TryLockError::WouldBlock) if start.elapsed() < self.lock_wait => {
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(_) => return None,
            }
        }
    }

    fn once(&mut self, kind: Problem, problem: String) -> Option<String> {
        let bit = kind as u8;
        let first = self.reported & bit == 0;
        self.reported |= bit;
        first.then_some(problem)
    }

    /// Replaces the list in memory by the file's (nothing when there is no file or no list file yet).
    /// Returns whether the file may be written (not when it is a newer build's, nor a damaged one
    /// that could not be moved aside), and the problem found, if any.
    fn reread(&mut self) -> (bool, Option<(Problem, String)>) {
        let Some(file) = self.file.clone() else {
            return (true, None);
        };
        if file.symlink_metadata().is_err() {
            return (true, None);
        }
        let text = fsutil::read_to_string(&file).map_err(|e| e.to_string());
        // A newer build's list is read as far as this build understands it, and never moved aside
        // or written, whatever its shape.
        if let Some(version) = text.as_deref().ok().and_then(version_of)
            && version > FORMAT_VERSION
        {
            if let Some(Ok(entries)) = text.as_deref().ok().map(parse) {
                self.entries = entries;
            }
            let why = format!(
                "{} was written by a newer headgesture (format_version {version}): it is read, and \
                 this window does not change it (workspaces opened here are not listed)",
                file.display()
            );
            return (false, Some((Problem::Newer, why)));
        }
        let read = text.and_then(|t| parse(&t).map_err(|e| format!("{}: {e}", file.display())));
        let why = match read {
            Ok(entries) => {
                self.entries = entries;
                return (true, None);
            }
            Err(why) => why,
        };
        match fsutil::move_aside_unreadable(&file) {
            Ok(aside) => (
                true,
                Some((
                    Problem::Unreadable,
                    format!(
                        "The list of recent workspaces cannot be read ({why}); it is kept as {}, \
                         and the next change writes a new list",
                        aside.display()
                    ),
                )),
            ),
            Err(e) => (
                false,
                Some((
                    Problem::Unreadable,
                    format!(
                        "The list of recent workspaces cannot be read ({why}), nor moved aside \
                         ({e}); it is not written over"
                    ),
                )),
            ),
        }
    }

    /// Writes the list (callers first [`Self::reread`] it, which says whether the file may be
    /// written).
    fn save(&mut self) -> Result<(), (Problem, String)> {
        let Some(file) = self.file.clone() else {
            return Ok(());
        };
        let doc = RecentFile {
            format_version: FORMAT_VERSION,
            workspaces: self.entries.clone(),
        };
        let text = serde_json::to_string_pretty(&doc)
            .map(|t| t + "\n")
            .map_err(|e| (Problem::Unsaved, e.to_string()))?;
        fsutil::atomic_write(&file, text.as_bytes()).map_err(|e| (Problem::Unsaved, e.to_string()))
    }
}

/// The `format_version` of a list file, when it has one.
fn version_of(text: &str) -> Option<u32> {
    #[derive(Deserialize)]
    struct Version {
        format_version: u32,
    }
    serde_json::from_str::<Version>(text)
        .ok()
        .map(|v| v.format_version)
}

/// The workspaces of a list file of this build's version.
fn parse(text: &str) -> Result<Vec<PathBuf>, String> {
    let doc: RecentFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
    Ok(doc.workspaces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn most_recent_first_once_each_at_most_ten_and_kept_in_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        let (mut r, problem) = Recent::load(Some(file.clone()));
        assert!(problem.is_none() && r.entries().is_empty());
        let ws = |k: usize| dir.path().join(format!("w{k}.json"));
        for k in 0..12 {
            assert_eq!(r.add(&ws(k)), None);
        }
        // The same file reached through a linked folder, or with `..`, is not listed twice.
        std::fs::create_dir_all(dir.path().join("sub")).unwrap();
        std::os::unix::fs::symlink(dir.path(), dir.path().join("link")).unwrap();
        assert_eq!(r.add(&dir.path().join("link/w5.json")), None);
        assert_eq!(r.add(&dir.path().join("sub/../w6.json")), None);
        let expect: Vec<PathBuf> = [6, 5, 11, 10, 9, 8, 7, 4, 3, 2]
            .iter()
            .map(|&k| ws(k))
            .collect();
        let canonical: Vec<PathBuf> = expect
            .iter()
            .map(|p| {
                std::fs::canonicalize(dir.path())
                    .unwrap()
                    .join(p.file_name().unwrap())
            })
            .collect();
        assert_eq!(r.entries(), canonical);
        let (again, problem) = Recent::load(Some(file.clone()));
        assert!(problem.is_none());
        assert_eq!(again.entries(), r.entries());
    }

    #[test]
    fn a_relative_path_is_listed_absolute() {
        let (mut r, _) = Recent::load(None);
        r.add(Path::new("some/where/w.json"));
        let p = &r.entries()[0];
        assert!(
            p.is_absolute() && p.ends_with("some/where/w.json"),
            "{}",
            p.display()
        );
    }

    #[test]
    fn two_windows_add_to_one_list_and_the_menu_sees_the_other() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        let (mut a, _) = Recent::load(Some(file.clone()));
        let (mut b, _) = Recent::load(Some(file.clone()));
        let (wa, wb) = (dir.path().join("a.json"), dir.path().join("b.json"));
        std::fs::write(&wa, "{}").unwrap();
        a.add(&wa);
        b.add(&wb);
        let canon = |p: &Path| {
            std::fs::canonicalize(dir.path())
                .unwrap()
                .join(p.file_name().unwrap())
        };
        assert_eq!(b.entries(), [canon(&wb), canon(&wa)]);
        // Window a's menu shows b's entry (re-read), and which entry is a file.
        let (listed, problem) = a.refreshed();
        assert!(problem.is_none());
        assert_eq!(listed, [(canon(&wb), false), (canon(&wa), true)]);
        b.clear().unwrap();
        assert!(Recent::load(Some(file)).0.entries().is_empty());
    }

    #[test]
    fn an_unreadable_list_is_moved_aside_and_reported_once() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        std::fs::write(&file, "{ not json").unwrap();
        let (mut r, problem) = Recent::load(Some(file.clone()));
        let problem = problem.expect("said");
        assert!(
            problem.contains("cannot be read") && problem.contains("recent.unreadable.json"),
            "{problem}"
        );
        assert_eq!(
            std::fs::read_to_string(dir.path().join("recent.unreadable.json")).unwrap(),
            "{ not json"
        );
        assert!(r.entries().is_empty());
        assert_eq!(r.add(&dir.path().join("w.json")), None);
        assert_eq!(Recent::load(Some(file.clone())).0.entries().len(), 1);
        // Damaged again in this window's life: moved aside again, but not reported a second time.
        std::fs::write(&file, "[]").unwrap();
        assert_eq!(r.add(&dir.path().join("v.json")), None);
        assert_eq!(
            std::fs::read_to_string(dir.path().join("recent.unreadable.2.json")).unwrap(),
            "[]"
        );
        assert_eq!(Recent::load(Some(file)).0.entries().len(), 2);
    }

    #[test]
    fn a_newer_list_is_read_not_written_and_unknown_fields_are_ignored() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        let newer =
            r#"{ "format_version": 2, "workspaces": ["/x/a.json"], "pinned": ["/x/b.json"] }"#;
        std::fs::write(&file, newer).unwrap();
        let (mut r, problem) = Recent::load(Some(file.clone()));
        assert!(problem.expect("said").contains("newer headgesture"));
        assert_eq!(r.entries(), [PathBuf::from("/x/a.json")]);
        assert_eq!(r.add(&dir.path().join("w.json")), None, "reported once");
        assert_eq!(
            std::fs::read_to_string(&file).unwrap(),
            newer,
            "not written"
        );
        // Same version with a field this build does not know: read, and written without it.
        std::fs::write(
            &file,
            r#"{ "format_version": 1, "workspaces": [], "pinned": [] }"#,
        )
        .unwrap();
        let (mut r, problem) = Recent::load(Some(file.clone()));
        assert!(problem.is_none());
        assert_eq!(r.add(&dir.path().join("w.json")), None);
        assert_eq!(Recent::load(Some(file)).0.entries().len(), 1);
    }

    #[test]
    fn a_newer_list_of_another_shape_is_left_alone_and_another_problem_is_still_reported() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        let newer = r#"{ "format_version": 3, "workspaces": { "pinned": [] } }"#;
        std::fs::write(&file, newer).unwrap();
        let (mut r, problem) = Recent::load(Some(file.clone()));
        assert!(problem.expect("said").contains("newer headgesture"));
        assert!(r.entries().is_empty());
        assert!(r.clear().is_err());
        assert_eq!(
            std::fs::read_to_string(&file).unwrap(),
            newer,
            "not moved nor written"
        );
        // Gone, then damaged: writing starts again, and the damage is reported though the newer
        // list was reported before.
        std::fs::remove_file(&file).unwrap();
        assert_eq!(r.add(&dir.path().join("a.json")), None);
        assert_eq!(Recent::load(Some(file.clone())).0.entries().len(), 1);
        std::fs::write(&file, "{ damaged").unwrap();
        let said = r.add(&dir.path().join("b.json")).expect("said");
        assert!(said.contains("cannot be read"), "{said}");
    }

    #[test]
    fn an_unwritable_list_is_reported_once() {
        let dir = tempfile::tempdir().unwrap();
        // The list's folder is a file: it cannot be saved.
        std::fs::write(dir.path().join("data"), "").unwrap();
        let (mut r, problem) = Recent::load(Some(dir.path().join("data/recent.json")));
        assert!(problem.is_none());
        let first = r.add(&dir.path().join("a.json")).expect("said");
        let list = dir.path().join("data/recent.json").display().to_string();
        assert!(first.contains(&list), "{first}");
        assert_eq!(r.add(&dir.path().join("b.json")), None, "not again");
        assert_eq!(r.entries().len(), 2, "kept in memory");
    }

    #[test]
    fn windows_changing_the_list_at_the_same_instant_lose_no_entry() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("data/recent.json");
        let windows = 8;
        let start = std::sync::Barrier::new(windows);
        std::thread::scope(|s| {
            for k in 0..windows {
                let (file, start) = (file.clone(), &start);
                let ws = dir.path().join(format!("w{k}.json"));
                s.spawn(move || {
                    let (mut r, _) = Recent::load(Some(file));
                    // Long enough that no change goes ahead unlocked on a slow disk.
                    r.lock_wait = Duration::from_secs(120);
                    start.wait();
                    assert_eq!(r.add(&ws), None);
                });
            }
        });
        let mut listed: Vec<String> = Recent::load(Some(file))
            .0
            .entries()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        listed.sort();
        let all: Vec<String> = (0..windows).map(|k| format!("w{k}.json")).collect();
        assert_eq!(listed, all);
    }

    #[test]
    fn a_lock_held_too_long_delays_a_change_but_does_not_stop_it() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        let held = std::fs::File::create(dir.path().join("recent.json.lock")).unwrap();
        held.lock().unwrap();
        let (mut r, _) = Recent::load(Some(file.clone()));
        r.lock_wait = Duration::from_millis(300);
        let t0 = Instant::now();
        assert_eq!(r.add(&dir.path().join("w.json")), None);
        assert!(t0.elapsed() >= r.lock_wait, "it waited for the lock");
        assert_eq!(Recent::load(Some(file)).0.entries().len(), 1);
        drop(held);
    }
}
