//! File-system helpers: atomic saves.
//!
//! Every file the project writes for the user goes through [`atomic_write`] (or [`atomic_write_with`]):
//! the bytes go to a temporary file in the same directory, are flushed and synced, and the temporary file is
//! renamed over the target, so a crash or a full disk never leaves a half-written model or workspace and
//! never destroys what was saved before.
//!
//! What sits at the target is respected: a symbolic link is followed (the file it points to is replaced,
//! the link stays), an existing file keeps its permissions, and a target that is not a regular file (a
//! device such as `/dev/null` or `/dev/stdout`, a named pipe) is written into directly, since renaming
//! over it would replace the device node itself. A hard link to the old file keeps the old content (the
//! rename gives the target a new inode).

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// FNV-1a, 64 bits: a hash of `bytes` that stays the same across builds and platforms (for
/// fingerprints that are saved, not for security).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// An I/O error that names the file it concerns.
#[derive(Debug, thiserror::Error)]
#[error("{action} {}: {source}", path.display())]
pub struct FileError {
    pub action: &'static str,
    pub path: PathBuf,
    #[source]
    pub source: io::Error,
}

impl FileError {
    pub fn new(action: &'static str, path: impl Into<PathBuf>, source: io::Error) -> Self {
        Self {
            action,
            path: path.into(),
            source,
        }
    }
}

/// Writes `bytes` to `path` atomically (temp file in the same directory, fsync, rename, fsync of the
/// folder).
pub fn atomic_write(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    atomic_write_with(path, |w| w.write_all(bytes))
}

/// Copies the file `from` to `to` atomically ([`atomic_write`]: a reader of `to` sees the old file or
/// the whole copy, never a part), creating `to`'s folder.
pub fn atomic_copy(from: &Path, to: &Path) -> Result<(), FileError> {
    let bytes = read_file_capped(from, MAX_TEXT_BYTES)?;
    atomic_write(to, &bytes)
}

/// The bytes of the regular file `path` (not a device, a pipe or a folder), refused above `max` as
/// [`read_to_string`] refuses text.
pub fn read_file_capped(path: &Path, max: u64) -> Result<Vec<u8>, FileError> {
    let (file, size) = open_capped(path, max, true)?;
    let mut bytes = Vec::with_capacity(size as usize);
    io::Read::read_to_end(&mut io::Read::take(file, max + 1), &mut bytes)
        .map_err(|e| FileError::new("reading", path, e))?;
    if bytes.len() as u64 > max {
        return Err(too_large(path, max));
    }
    Ok(bytes)
}

/// Atomically writes whatever `fill` writes into the buffered writer it is given.
pub fn atomic_write_with(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), FileError> {
    // What is there, as the kernel resolves it (it alone understands /proc/self/fd links).
    let typed = path;
    let existing = fs::metadata(typed).ok();
    if existing.as_ref().is_some_and(|m| m.is_dir()) {
        return Err(FileError::new(
            "writing",
            typed,
            io::Error::other("it is a folder, not a file"),
        ));
    }
    // Follow symbolic links to the file they name (a dangling link names a file still to be made).
    let (target, via_fd) =
        resolve_links(typed).map_err(|e| FileError::new("resolving", typed, e))?;
    if existing.as_ref().is_some_and(|m| !m.is_file()) || via_fd {
        // A device, a pipe, or an open descriptor (`/dev/stdout` redirected to a file): write into it
        // through the path as typed, appending (a `>>` redirection keeps what it held), with no temp
        // file and no rename, which would replace the device node or the redirected file.
        let result = (|| -> io::Result<()> {
            let file = fs::OpenOptions::new().append(true).open(typed)?;
            let mut w = BufWriter::new(file);
            fill(&mut w)?;
            w.flush()
        })();
        return result.map_err(|e| FileError::new("writing", typed, e));
    }
    let path = target.as_path();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.exists() {
        fs::create_dir_all(&dir).map_err(|e| FileError::new("creating folder", &dir, e))?;
    }
    let file_name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".to_owned());
    // Unique per save, also between threads of one process (two saves of one file at once).
    static SAVES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = SAVES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = dir.join(format!(".{file_name}.tmp-{}-{n}", std::process::id()));
    let result = (|| -> io::Result<()> {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        if let Some(m) = &existing {
            file.set_permissions(m.permissions())?;
        }
        file.sync_all()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(FileError::new("writing", path, e));
    }
    fs::rename(&tmp, path).map_err(|e| {
        let _ = fs::remove_file(&tmp);
        FileError::new("replacing", path, e)
    })?;
    // The rename is in the folder's entries: synced too, so a crash after a save cannot bring the
    // old file back. Best effort: some file systems cannot sync a folder, and the file is written.
    #[cfg(unix)]
    if let Ok(d) = File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Moves a file that could not be read out of the way of a new one: `name.json` to
/// `name.unreadable.json`, or `name.unreadable.2.json`, `.3`, … when an older such copy is there (it
/// is kept: each may hold work). Returns where it went.
pub fn move_aside_unreadable(path: &Path) -> Result<PathBuf, FileError> {
    move_aside(path, "unreadable")
}

/// Moves a file out of the way of a new one, as [`move_aside_unreadable`] does, under
/// `name.<tag>.json` (`name.<tag>.2.json`, … beside older ones).
pub fn move_aside(path: &Path, tag: &str) -> Result<PathBuf, FileError> {
    let taken = |p: &Path| p.symlink_metadata().is_ok();
    let mut aside = path.with_extension(format!("{tag}.json"));
    let mut k = 2u32;
    while taken(&aside) {
        aside = path.with_extension(format!("{tag}.{k}.json"));
        k += 1;
    }
    fs::rename(path, &aside).map_err(|e| FileError::new("moving aside", path, e))?;
    Ok(aside)
}

/// The file a save to `path` writes: `path` with its chain of symlinks followed (a dangling link names
/// the file it will create), or `path` itself when the chain cannot be followed.
pub fn save_target(path: &Path) -> PathBuf {
    resolve_links(path).map_or_else(|_| path.to_path_buf(), |(p, _)| p)
}

/// `path` with symbolic links at its end followed (at most 40, as the kernel does); a link's relative
/// target is relative to the link's folder. The flag says whether the chain went through an open file
/// descriptor (`/dev/stdout` → `/proc/self/fd/1`, `/dev/fd/N`), whose "target" is not a path to
/// replace.
fn resolve_links(path: &Path) -> io::Result<(PathBuf, bool)> {
    let is_fd = |p: &Path| {
        let s = p.to_string_lossy();
        s.starts_with("/proc/") && s.contains("/fd/") || s.starts_with("/dev/fd/")
    };
    let mut p = path.to_path_buf();
    let mut via_fd = is_fd(&p);
    for _ in 0..40 {
        match fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
                via_fd |= is_fd(&p);
            }
            _ => return Ok((p, via_fd)),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// True when writing `a` would write the file `b` names: the same file now ([`same_file`]), or, for
/// paths that do not exist yet, the same place once links in their folders are resolved (what
/// [`save_target`] writes).
pub fn same_target(a: &Path, b: &Path) -> bool {
    if same_file(a, b) {
        return true;
    }
    resolved_file(&save_target(a)) == resolved_file(&save_target(b))
}

/// `p` made absolute: its folder made canonical (links and `..` resolved) when it exists, the file
/// name kept as it is; else made absolute from the working folder by text. For paths shown to the
/// user or kept in a list, not for opening (that goes through `p` itself).
pub fn absolute_path(p: &Path) -> PathBuf {
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    match (abs.parent().map(fs::canonicalize), abs.file_name()) {
        (Some(Ok(dir)), Some(name)) => dir.join(name),
        _ => abs,
    }
}

/// Whether `a` and `b` name the same existing file. A path that does not exist is no file, so it is never
/// the same as anything (an output that does not exist yet cannot be an input).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ma), Ok(mb)) = (fs::metadata(a), fs::metadata(b)) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        ma.dev() == mb.dev() && ma.ino() == mb.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (ma, mb);
        match (fs::canonicalize(a), fs::canonicalize(b)) {
            (Ok(ca), Ok(cb)) => ca == cb,
            _ => false,
        }
    }
}

/// `p` made absolute and resolved as the kernel would: the longest part of it that exists is
/// canonicalised (symlinks followed, and a `..` after a symlink taken from the link's target), and the
/// rest, which does not exist yet, is normalised by text.
pub fn resolved_path(p: &Path) -> PathBuf {
    let p = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let mut head = p.clone();
    let mut tail: Vec<std::ffi::OsString> = Vec::new();
    let real = loop {
        if let Ok(real) = fs::canonicalize(&head) {
            break Some(real);
        }
        match (head.file_name().map(|n| n.to_os_string()), head.parent()) {
            (Some(name), Some(parent)) => {
                tail.push(name);
                head = parent.to_path_buf();
            }
            // `..` or the root: give up canonicalising, normalise the whole path by text.
            _ => break None,
        }
    };
    let (start, rest): (PathBuf, Vec<&std::ffi::OsStr>) = match &real {
        Some(r) => (
            r.clone(),
            tail.iter().rev().map(|s| s.as_os_str()).collect(),
        ),
        None => (PathBuf::new(), p.iter().collect()),
    };
    let mut out = start;
    for c in rest {
        match Path::new(c).components().next() {
            Some(std::path::Component::ParentDir) => {
                out.pop();
            }
            Some(std::path::Component::CurDir) => {}
            _ => out.push(c),
        }
    }
    out
}

/// The file `p` names: its folder [`resolved_path`], its own name kept as it is (so a file that is a
/// symlink is named by its link, not by what it points to).
pub fn resolved_file(p: &Path) -> PathBuf {
    match (p.parent(), p.file_name()) {
        (Some(dir), Some(name)) => {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            resolved_path(dir).join(name)
        }
        _ => resolved_path(p),
    }
}

/// The largest text file read whole (manifests, models, workspaces, angle and truth CSVs,
/// calibrations): 1 GiB. A model of the paper's 21-minute corpus is tens of MB; the bound turns
/// `--model /dev/zero` or a mistyped multi-GB path into an error instead of the machine running out
/// of memory.
pub const MAX_TEXT_BYTES: u64 = 1 << 30;

/// Reads a whole text file to a string, naming the file in the error; refuses files larger than
/// [`MAX_TEXT_BYTES`] (by their size when they have one, else after reading that much).
pub fn read_to_string(path: &Path) -> Result<String, FileError> {
    read_text_capped(path, MAX_TEXT_BYTES)
}

fn read_text_capped(path: &Path, max: u64) -> Result<String, FileError> {
    let (file, size) = open_capped(path, max, false)?;
    let mut text = String::with_capacity(size as usize);
    io::Read::read_to_string(&mut io::Read::take(file, max + 1), &mut text)
        .map_err(|e| FileError::new("reading", path, e))?;
    if text.len() as u64 > max {
        return Err(too_large(path, max));
    }
    Ok(text)
}

/// `path` opened for reading, with its size, refused when that is above `max` (or, with
/// `regular_only`, when it is not a regular file: a pipe would block, a device never end).
fn open_capped(path: &Path, max: u64, regular_only: bool) -> Result<(File, u64), FileError> {
    let err = |e| FileError::new("reading", path, e);
    // Looked at before opening: opening a pipe waits for a writer.
    if regular_only && !fs::metadata(path).map_err(err)?.is_file() {
        return Err(err(io::Error::other("it is not a regular file")));
    }
    let file = File::open(path).map_err(err)?;
    let meta = file.metadata().map_err(err)?;
    if meta.len() > max {
        return Err(too_large(path, max));
    }
    Ok((file, meta.len()))
}

fn too_large(path: &Path, max: u64) -> FileError {
    FileError::new(
        "reading",
        path,
        io::Error::other(format!(
            "the file is larger than {}, more than any text file headgesture reads",
            human_bytes(max)
        )),
    )
}

/// "1 GiB", "64 KiB", "12 bytes".
fn human_bytes(n: u64) -> String {
    match n {
        n if n >= 1 << 30 && n % (1 << 30) == 0 => format!("{} GiB", n >> 30),
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{} MiB", n >> 20),
        n if n >= 1 << 10 && n % (1 << 10) == 0 => format!("{} KiB", n >> 10),
        n => format!("{n} bytes"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(unix)]
    #[test]
    fn an_absolute_path_has_its_folder_resolved_and_its_name_kept() {
        let dir = tempfile::tempdir().unwrap();
        let root = fs::canonicalize(dir.path()).unwrap();
        fs::create_dir_all(root.join("orig/models")).unwrap();
        fs::create_dir_all(root.join("copy")).unwrap();
        std::os::unix::fs::symlink(root.join("orig"), root.join("link")).unwrap();
        // `..` and a linked folder are resolved; a linked file keeps its own name.
        fs::write(root.join("orig/models/a.json"), "").unwrap();
        std::os::unix::fs::symlink("a.json", root.join("orig/models/b.json")).unwrap();
        let want = root.join("orig/models/a.json");
        assert_eq!(
            absolute_path(&root.join("copy/../orig/models/a.json")),
            want
        );
        assert_eq!(absolute_path(&root.join("link/models/a.json")), want);
        assert_eq!(
            absolute_path(&root.join("copy/../link/models/b.json")),
            root.join("orig/models/b.json")
        );
        // A file still to be made, in an existing folder, and one in a folder that is not there
        // (kept as typed, made absolute).
        assert_eq!(
            absolute_path(&root.join("copy/../orig/new.json")),
            root.join("orig/new.json")
        );
        let missing = root.join("gone/../x.json");
        assert_eq!(absolute_path(&missing), missing);
        let relative = absolute_path(Path::new("some/where.json"));
        assert!(relative.is_absolute() && relative.ends_with("some/where.json"));
    }

    #[test]
    fn text_files_larger_than_the_bound_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("model.json");
        fs::write(&p, "x".repeat(4096)).unwrap();
        assert_eq!(read_text_capped(&p, 4096).unwrap().len(), 4096);
        // By its size, before reading.
        let e = read_text_capped(&p, 4095).unwrap_err().to_string();
        assert!(
            e.contains("model.json") && e.contains("larger than 4095 bytes"),
            "{e}"
        );
        // A sparse file of the size the real bound refuses is not read at all.
        let big = File::create(dir.path().join("big.json")).unwrap();
        big.set_len(MAX_TEXT_BYTES + 1).unwrap();
        let e = read_to_string(&dir.path().join("big.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("larger than 1 GiB"), "{e}");
        // A device without a size, after reading one byte past the bound.
        #[cfg(unix)]
        {
            let e = read_text_capped(Path::new("/dev/zero"), 1 << 16)
                .unwrap_err()
                .to_string();
            assert!(e.contains("/dev/zero") && e.contains("64 KiB"), "{e}");
        }
    }

    #[test]
    fn the_byte_reader_takes_regular_files_within_the_bound_only() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("model.json");
        fs::write(&p, "x".repeat(4096)).unwrap();
        assert_eq!(read_file_capped(&p, 4096).unwrap().len(), 4096);
        let e = read_file_capped(&p, 4095).unwrap_err().to_string();
        assert!(
            e.contains("model.json") && e.contains("larger than 4095 bytes"),
            "{e}"
        );
        // A device or a pipe is refused before it is opened (a pipe would wait for a writer).
        #[cfg(unix)]
        {
            let e = read_file_capped(Path::new("/dev/zero"), 1 << 16)
                .unwrap_err()
                .to_string();
            assert!(e.contains("not a regular file"), "{e}");
            let fifo = dir.path().join("fifo");
            let made = std::process::Command::new("mkfifo").arg(&fifo).status();
            if made.is_ok_and(|s| s.success()) {
                let e = read_file_capped(&fifo, 1 << 16).unwrap_err().to_string();
                assert!(e.contains("not a regular file"), "{e}");
            }
        }
    }

    /// The published FNV-1a 64 test vectors (Fowler, Noll and Vo's reference table).
    #[test]
    fn fnv1a64_gives_the_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn atomic_write_replaces_and_keeps_old_on_failure() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        atomic_write(&p, b"one").unwrap();
        atomic_write(&p, b"two").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "two");
        let err = atomic_write_with(&p, |_| Err(io::Error::other("disk full"))).unwrap_err();
        assert!(err.to_string().contains("a.json"), "{err}");
        assert_eq!(fs::read_to_string(&p).unwrap(), "two", "old content kept");
        let leftovers: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "no temp file left behind");
    }

    #[cfg(unix)]
    #[test]
    fn links_are_followed_and_permissions_kept() {
        use std::os::unix::fs::{PermissionsExt, symlink};
        let dir = tempfile::tempdir().unwrap();
        fs::create_dir(dir.path().join("real")).unwrap();
        let real = dir.path().join("real/t.csv");
        atomic_write(&real, b"old").unwrap();
        fs::set_permissions(&real, fs::Permissions::from_mode(0o600)).unwrap();
        let link = dir.path().join("link.csv");
        symlink("real/t.csv", &link).unwrap();
        atomic_write(&link, b"new").unwrap();
        assert!(
            fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink(),
            "the link stays"
        );
        assert_eq!(
            fs::read_to_string(&real).unwrap(),
            "new",
            "its file is replaced"
        );
        let mode = fs::metadata(&real).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "a private file stays private");
        // A dangling link makes the file it names.
        let dangling = dir.path().join("d.csv");
        symlink("real/made.csv", &dangling).unwrap();
        atomic_write(&dangling, b"made").unwrap();
        assert_eq!(
            fs::read_to_string(dir.path().join("real/made.csv")).unwrap(),
            "made"
        );
    }

    /// `--out /dev/stdout` with stdout redirected to a file (`>> all.csv`): the descriptor's file gets
    /// the bytes appended and is not replaced.
    #[cfg(target_os = "linux")]
    #[test]
    fn open_descriptors_are_appended_to_not_replaced() {
        use std::os::unix::fs::MetadataExt;
        use std::os::unix::io::AsRawFd;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("all.csv");
        fs::write(&p, "old\n").unwrap();
        let inode = fs::metadata(&p).unwrap().ino();
        let f = fs::OpenOptions::new().append(true).open(&p).unwrap();
        let fd = PathBuf::from(format!("/proc/self/fd/{}", f.as_raw_fd()));
        atomic_write(&fd, b"new\n").unwrap();
        assert_eq!(fs::read_to_string(&p).unwrap(), "old\nnew\n");
        assert_eq!(
            fs::metadata(&p).unwrap().ino(),
            inode,
            "the same file, not a replacement"
        );
        let leftovers: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "no temp file");
        drop(f);
    }

    #[cfg(unix)]
    #[test]
    fn devices_are_written_into_not_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let null = Path::new("/dev/null");
        if !fs::metadata(null).is_ok_and(|m| m.file_type().is_char_device()) {
            eprintln!("skipping: no /dev/null character device");
            return;
        }
        atomic_write(null, b"discarded").unwrap();
        assert!(
            fs::metadata(null).unwrap().file_type().is_char_device(),
            "still a device"
        );
        let full = Path::new("/dev/full");
        if fs::metadata(full).is_ok_and(|m| m.file_type().is_char_device()) {
            let e = atomic_write(full, &[0u8; 1 << 16]).unwrap_err();
            assert!(
                e.to_string().contains("/dev/full"),
                "a full device is an error: {e}"
            );
            assert!(fs::metadata(full).unwrap().file_type().is_char_device());
        }
        let dir = tempfile::tempdir().unwrap();
        let e = atomic_write(dir.path(), b"x").unwrap_err();
        assert!(e.to_string().contains("folder"), "{e}");
    }
}
