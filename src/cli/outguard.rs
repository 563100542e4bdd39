//! The output guard: every subcommand that writes a file refuses, before any work, an output path that is
//! one of its own inputs (the same file, however it is spelt: `./a` and `a`, absolute and relative, a
//! symlink or a hard link to it), so that a slip such as `pitch --wav s.wav --out s.wav` cannot replace
//! the speech by a CSV.

use std::path::{Path, PathBuf};

use headgesture::corpus::Corpus;

pub use headgesture::fsutil::same_file;
use headgesture::fsutil::same_target;

/// Fails when `out` (given as the option `what`, e.g. `--out`) is the same file as one of `inputs`
/// (each a label such as `--wav` and its path), or cannot be a file at all ([`refuse_non_file`]); the
/// error names both and says that nothing was written.
pub fn refuse_overwriting(out: &Path, what: &str, inputs: &[(&str, &Path)]) -> anyhow::Result<()> {
    refuse_non_file(out, what)?;
    for (label, input) in inputs {
        if same_file(out, input) {
            anyhow::bail!(
                "{what} {} is the input {label} {}: choose another output file (nothing was written)",
                out.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Fails, before any work, when the output file `out` could never be written: it is a folder, or a
/// path through a file (`model.json/m.json`). Folders that do not exist yet are fine (saves create
/// them). A command used to find out only when it saved, after minutes of work.
pub fn refuse_non_file(out: &Path, what: &str) -> anyhow::Result<()> {
    if out.is_dir() {
        anyhow::bail!(
            "{what} {} is a folder: give the output a file name (nothing was written)",
            out.display()
        );
    }
    let mut dir = out.parent();
    while let Some(d) = dir.filter(|d| !d.as_os_str().is_empty()) {
        match std::fs::metadata(d) {
            Ok(m) if m.is_dir() => break,
            Ok(_) => anyhow::bail!(
                "{what} {}: {} is a file, not a folder (nothing was written)",
                out.display(),
                d.display()
            ),
            // Not there yet (a save creates it), or not readable (the save says why).
            Err(_) => dir = d.parent(),
        }
    }
    Ok(())
}

/// File extensions of the formats this program reads or writes, with the command that writes each.
const KNOWN_FORMATS: &[(&str, &str)] = &[
    ("csv", "`synthesize`, `track`, `pitch` or `prosody`"),
    ("bvh", "`export bvh`"),
    ("glb", "`export gltf`"),
    ("gltf", "`export gltf` (as .glb)"),
    ("textgrid", "`export textgrid`"),
    ("json", "`analyze` or `corpus`"),
    ("mp4", "`render`"),
    ("mkv", "`render`"),
    ("avi", "`render`"),
    ("mov", "`render`"),
    ("wav", "no command (speech is an input)"),
    ("png", "no command (use `render` for video)"),
    ("obj", "no command (meshes are inputs)"),
];

/// Fails, before any work, when `out` has the extension of another format this program knows than
/// those in `ok` (such as `synthesize --out a.bvh`, which would write CSV text into a .bvh file): the
/// error says what the command writes and which command writes that format. Other extensions, and
/// none, are left alone.
pub fn refuse_other_format(
    out: &Path,
    what: &str,
    writes: &str,
    ok: &[&str],
) -> anyhow::Result<()> {
    let Some(ext) = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
    else {
        return Ok(());
    };
    if ok.contains(&ext.as_str()) {
        return Ok(());
    }
    if let Some((_, by)) = KNOWN_FORMATS.iter().find(|(e, _)| *e == ext) {
        anyhow::bail!(
            "{what} {}: this command writes {writes}, not .{ext} (.{ext} is written by {by}); give \
             the output a .{} name (nothing was written)",
            out.display(),
            ok.first().copied().unwrap_or("other")
        );
    }
    Ok(())
}

/// Fails when two of a command's outputs (each a label such as `--overlay` and its path) are the same
/// file: the second save would replace the first. Outputs need not exist yet, so a path that does not
/// exist is compared by its folder (resolved, so `./a` and `sub/../a` are `a`) and its file name.
pub fn refuse_same_outputs(outputs: &[(&str, &Path)]) -> anyhow::Result<()> {
    for (i, (la, a)) in outputs.iter().enumerate() {
        for (lb, b) in &outputs[i + 1..] {
            if same_target(a, b) {
                anyhow::bail!(
                    "{la} {} and {lb} {} are the same file: give each output its own file (nothing \
                     was written)",
                    a.display(),
                    b.display()
                );
            }
        }
    }
    Ok(())
}

/// [`refuse_overwriting`] with owned labels and paths (as [`corpus_inputs`] gives them).
pub fn refuse_overwriting_any(
    out: &Path,
    what: &str,
    inputs: &[(String, PathBuf)],
) -> anyhow::Result<()> {
    let refs: Vec<(&str, &Path)> = inputs
        .iter()
        .map(|(l, p)| (l.as_str(), p.as_path()))
        .collect();
    refuse_overwriting(out, what, &refs)
}

/// Every file a loaded corpus reads, labelled for [`refuse_overwriting_any`]: the manifest (as
/// `option`, e.g. `--corpus`), and per story the speech, the motion source (angles file or videos), the
/// tracked angles and their details of a video story (with `tracked`) and the files of its truth folder.
pub fn corpus_inputs(corpus: &Corpus, option: &str, tracked: bool) -> Vec<(String, PathBuf)> {
    let manifest = corpus.path.display().to_string();
    corpus
        .input_files(tracked)
        .into_iter()
        .enumerate()
        .map(|(i, (what, p))| {
            if i == 0 {
                (option.to_owned(), p)
            } else {
                (format!("{option} {manifest} {what}"), p)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(dir: &Path, name: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, b"input").unwrap();
        p
    }

    #[test]
    fn outputs_that_do_not_exist_yet_are_compared_by_folder_and_name() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir(d.path().join("sub")).unwrap();
        let a = d.path().join("a.csv");
        let spelt = d.path().join("sub/../a.csv");
        let other = d.path().join("b.csv");
        assert!(same_target(&a, &spelt));
        assert!(!same_target(&a, &other));
        assert!(!same_target(&a, &d.path().join("sub/a.csv")));
        let e = refuse_same_outputs(&[
            ("--out", &a),
            ("--frames-csv", &other),
            ("--overlay", &spelt),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("--out") && e.contains("--overlay") && e.contains("nothing was written"),
            "{e}"
        );
        assert!(refuse_same_outputs(&[("--out", &a), ("--overlay", &other)]).is_ok());
        // An existing file reached through a symlink is the same file, and so is the file a dangling
        // link will create.
        #[cfg(unix)]
        {
            let existing = file(d.path(), "c.csv");
            let link = d.path().join("link.csv");
            std::os::unix::fs::symlink(&existing, &link).unwrap();
            assert!(same_target(&existing, &link));
            let dangling = d.path().join("dangling.csv");
            std::os::unix::fs::symlink("new.csv", &dangling).unwrap();
            assert!(same_target(&dangling, &d.path().join("new.csv")));
            assert!(!same_target(&dangling, &a));
        }
    }

    #[test]
    fn the_same_path_is_refused_and_names_both() {
        let d = tempfile::tempdir().unwrap();
        let wav = file(d.path(), "s.wav");
        let e = refuse_overwriting(&wav, "--out", &[("--wav", &wav)]).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("--out"), "{msg}");
        assert!(msg.contains("--wav"), "{msg}");
        assert_eq!(msg.matches("s.wav").count(), 2, "{msg}");
        assert!(msg.contains("nothing was written"), "{msg}");
    }

    #[test]
    fn a_dot_prefix_or_a_detour_is_the_same_file() {
        let d = tempfile::tempdir().unwrap();
        let wav = file(d.path(), "s.wav");
        std::fs::create_dir(d.path().join("sub")).unwrap();
        let dotted = d.path().join(".").join("s.wav");
        let detour = d.path().join("sub").join("..").join("s.wav");
        assert!(refuse_overwriting(&dotted, "--out", &[("--wav", &wav)]).is_err());
        assert!(refuse_overwriting(&detour, "--out", &[("--wav", &wav)]).is_err());
        assert!(refuse_overwriting(&wav, "--out", &[("--wav", &dotted)]).is_err());
    }

    #[test]
    fn a_relative_path_is_the_same_as_the_absolute_one() {
        // Relative to the working directory, which tests share: use a file made there and removed after.
        let name = format!("outguard-test-{}.tmp", std::process::id());
        let rel = PathBuf::from(&name);
        std::fs::write(&rel, b"input").unwrap();
        let abs = std::env::current_dir().unwrap().join(&name);
        let dot = Path::new(".").join(&name);
        let r1 = refuse_overwriting(&rel, "--out", &[("--wav", &abs)]);
        let r2 = refuse_overwriting(&dot, "--out", &[("--wav", &rel)]);
        std::fs::remove_file(&rel).unwrap();
        assert!(r1.is_err());
        assert!(r2.is_err());
    }

    #[cfg(unix)]
    #[test]
    fn a_symlink_to_the_input_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let wav = file(d.path(), "s.wav");
        let link = d.path().join("link.wav");
        std::os::unix::fs::symlink(&wav, &link).unwrap();
        assert!(refuse_overwriting(&link, "--out", &[("--wav", &wav)]).is_err());
        assert!(refuse_overwriting(&wav, "--out", &[("--wav", &link)]).is_err());
    }

    #[cfg(unix)]
    #[test]
    fn a_hard_link_to_the_input_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let wav = file(d.path(), "s.wav");
        let link = d.path().join("hard.wav");
        std::fs::hard_link(&wav, &link).unwrap();
        assert!(refuse_overwriting(&link, "--out", &[("--wav", &wav)]).is_err());
    }

    #[test]
    fn another_file_or_a_new_one_is_allowed() {
        let d = tempfile::tempdir().unwrap();
        let wav = file(d.path(), "s.wav");
        let other = file(d.path(), "other.csv");
        let model = file(d.path(), "model.json");
        let inputs: [(&str, &Path); 2] = [("--wav", &wav), ("--model", &model)];
        assert!(refuse_overwriting(&other, "--out", &inputs).is_ok());
        assert!(refuse_overwriting(&d.path().join("new.csv"), "--out", &inputs).is_ok());
        // The second input is checked too.
        let e = refuse_overwriting(&model, "--out", &inputs).unwrap_err();
        assert!(e.to_string().contains("--model"), "{e}");
    }

    #[test]
    fn a_missing_input_is_no_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("absent.wav");
        assert!(!same_file(&p, &p));
        assert!(refuse_overwriting(&p, "--out", &[("--wav", &p)]).is_ok());
    }
}
