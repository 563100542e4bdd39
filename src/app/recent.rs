//! The recently used workspaces ("Workspace → Open recent"), most recent first, kept in
//! `recent.json` in the user's data folder ([`super::demo::data_dir`]):
//!
//! ```json
//! { "format_version": 1, "workspaces": ["/home/me/study/workspace.json", "/home/me/b/ws2.json"] }
//! ```
//!
//! A workspace joins the list when it is opened from its file or saved (also by "Save as…"); the demo
//! has its own menu item and is not listed. Paths are absolute (made so from the working folder, links
//! not followed) and listed once; at most [`MAX_ENTRIES`]. Each change re-reads the file first, so two
//! windows add to one list instead of dropping each other's entries, and saves it atomically. A list
//! file that cannot be read (damaged, or from a newer build) is moved aside to `recent.unreadable.json`
//! before anything replaces it, and the window says so; the list then starts empty.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fsutil::{self, FileError};

/// Version of `recent.json`.
pub const FORMAT_VERSION: u32 = 1;

/// How many workspaces the list keeps.
pub const MAX_ENTRIES: usize = 10;

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RecentFile {
    format_version: u32,
    workspaces: Vec<PathBuf>,
}

/// The list and where it is kept (`None`: kept in memory only, as in tests).
#[derive(Debug, Default)]
pub struct Recent {
    file: Option<PathBuf>,
    entries: Vec<PathBuf>,
}

impl Recent {
    /// The list kept in `file`. A file that does not exist is an empty list; one that cannot be read
    /// is moved aside, and the second value says where and why (for the error list).
    pub fn load(file: Option<PathBuf>) -> (Self, Option<String>) {
        let mut r = Self {
            file,
            entries: Vec::new(),
        };
        let problem = r.reread().err();
        (r, problem)
    }

    /// The workspaces, most recent first.
    pub fn entries(&self) -> &[PathBuf] {
        &self.entries
    }

    /// Puts `workspace` first in the list and saves it. `Err` (in words) when the list could not be
    /// read or saved; the list in memory has the workspace first either way.
    pub fn add(&mut self, workspace: &Path) -> Result<(), String> {
        let problem = self.reread().err();
        let p = std::path::absolute(workspace).unwrap_or_else(|_| workspace.to_path_buf());
        self.entries
            .retain(|e| e != &p && !fsutil::same_file(e, &p));
        self.entries.insert(0, p);
        self.entries.truncate(MAX_ENTRIES);
        let saved = self.save().err();
        match (problem, saved) {
            (None, None) => Ok(()),
            (a, b) => Err(a.into_iter().chain(b).collect::<Vec<_>>().join("; ")),
        }
    }

    /// Empties the list and saves it.
    pub fn clear(&mut self) -> Result<(), String> {
        self.entries.clear();
        self.save()
    }

    /// Replaces the list in memory by the file's (nothing when there is no file or no list file yet).
    fn reread(&mut self) -> Result<(), String> {
        let Some(file) = self.file.clone() else {
            return Ok(());
        };
        if file.symlink_metadata().is_err() {
            return Ok(());
        }
        let read = fsutil::read_to_string(&file)
            .map_err(|e| e.to_string())
            .and_then(|text| parse(&text).map_err(|e| format!("{}: {e}", file.display())));
        match read {
            Ok(entries) => {
                self.entries = entries;
                Ok(())
            }
            Err(why) => Err(match fsutil::move_aside_unreadable(&file) {
                Ok(aside) => format!(
                    "The list of recent workspaces cannot be read ({why}); it is kept as {} and a \
                     new list begins",
                    aside.display()
                ),
                Err(e) => format!(
                    "The list of recent workspaces cannot be read ({why}), nor moved aside ({e}); \
                     it is not written over"
                ),
            }),
        }
    }

    fn save(&mut self) -> Result<(), String> {
        let Some(file) = &self.file else {
            return Ok(());
        };
        // Not over a list that could not be read nor moved aside.
        if file.symlink_metadata().is_ok()
            && fsutil::read_to_string(file).is_ok_and(|t| parse(&t).is_err())
        {
            return Err(format!(
                "{}: the list of recent workspaces cannot be read, so it is not written over",
                file.display()
            ));
        }
        let doc = RecentFile {
            format_version: FORMAT_VERSION,
            workspaces: self.entries.clone(),
        };
        let mut text = serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?;
        text.push('\n');
        fsutil::atomic_write(file, text.as_bytes()).map_err(|e: FileError| e.to_string())
    }
}

fn parse(text: &str) -> Result<Vec<PathBuf>, String> {
    let doc: RecentFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
    if doc.format_version != FORMAT_VERSION {
        return Err(format!(
            "format_version {} (this build reads {FORMAT_VERSION})",
            doc.format_version
        ));
    }
    let mut v = doc.workspaces;
    v.truncate(MAX_ENTRIES);
    Ok(v)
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
            r.add(&ws(k)).unwrap();
        }
        // The same file named another way is not listed twice.
        std::fs::write(ws(5), "{}").unwrap();
        r.add(&dir.path().join(".").join("w5.json")).unwrap();
        let expect: Vec<PathBuf> = [5, 11, 10, 9, 8, 7, 6, 4, 3, 2]
            .iter()
            .map(|&k| ws(k))
            .collect();
        assert_eq!(r.entries().len(), MAX_ENTRIES);
        assert_eq!(r.entries()[1..], expect[1..]);
        assert!(fsutil::same_file(&r.entries()[0], &ws(5)));
        let (again, problem) = Recent::load(Some(file.clone()));
        assert!(problem.is_none());
        assert_eq!(again.entries(), r.entries());
        // A relative path is stored absolute.
        assert!(again.entries().iter().all(|p| p.is_absolute()));
    }

    #[test]
    fn two_windows_add_to_one_list() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        let (mut a, _) = Recent::load(Some(file.clone()));
        let (mut b, _) = Recent::load(Some(file.clone()));
        a.add(&dir.path().join("a.json")).unwrap();
        b.add(&dir.path().join("b.json")).unwrap();
        assert_eq!(
            b.entries(),
            [dir.path().join("b.json"), dir.path().join("a.json")]
        );
        r_clear_and_reload(&mut b, &file);
    }

    fn r_clear_and_reload(r: &mut Recent, file: &Path) {
        r.clear().unwrap();
        assert!(
            Recent::load(Some(file.to_path_buf()))
                .0
                .entries()
                .is_empty()
        );
    }

    #[test]
    fn an_unreadable_list_is_moved_aside_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("recent.json");
        for bad in [
            "{ not json",
            r#"{ "format_version": 2, "workspaces": [] }"#,
            r#"{ "format_version": 1, "workspaces": [], "pinned": [] }"#,
        ] {
            std::fs::write(&file, bad).unwrap();
            let (mut r, problem) = Recent::load(Some(file.clone()));
            let problem = problem.expect("said");
            assert!(
                problem.contains("cannot be read") && problem.contains("unreadable"),
                "{problem}"
            );
            assert!(r.entries().is_empty());
            let aside = std::fs::read_dir(dir.path())
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.to_string_lossy().contains("unreadable"))
                .find(|p| std::fs::read_to_string(p).unwrap() == bad);
            assert!(aside.is_some(), "{bad} kept aside");
            r.add(&dir.path().join("w.json")).unwrap();
            assert_eq!(Recent::load(Some(file.clone())).0.entries().len(), 1);
            std::fs::remove_file(&file).unwrap();
        }
    }

    #[test]
    fn no_file_keeps_the_list_in_memory() {
        let (mut r, problem) = Recent::load(None);
        assert!(problem.is_none());
        r.add(Path::new("/x/w.json")).unwrap();
        assert_eq!(r.entries(), [PathBuf::from("/x/w.json")]);
    }
}
