//! Every subcommand that writes a file refuses an `--out` that is one of its inputs, before any work:
//! exit status non-zero, the error names the file, and the input is left byte for byte as it was.

use std::path::{Path, PathBuf};
use std::process::Command;

use headgesture::gesture::angles::HeadAngles;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_headgesture"))
}

/// 1 s of a 150 Hz tone, 16 kHz mono 16-bit.
fn write_wav(path: &Path) {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: 16_000,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).unwrap();
    for i in 0..16_000 {
        let t = i as f64 / 16_000.0;
        let v = 0.3 * (2.0 * std::f64::consts::PI * 150.0 * t).sin();
        w.write_sample((v * i16::MAX as f64) as i16).unwrap();
    }
    w.finalize().unwrap();
}

/// 1 s of angles at 30 Hz.
fn write_angles(path: &Path) {
    HeadAngles::new(30.0, (0..30).map(|k| [k as f64 * 0.1, 0.0, -1.0]).collect())
        .write_csv(path)
        .unwrap();
}

/// Runs the binary with `args` and asserts the refusal: failure, the guard's message naming `input` (by
/// file name), and `input` unchanged.
fn assert_refused(args: &[&dyn AsRef<std::ffi::OsStr>], input: &Path) {
    let before = std::fs::read(input).unwrap();
    let out = bin().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "exit 0; stderr: {stderr}; stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let name = input.file_name().unwrap().to_string_lossy();
    assert!(
        stderr.contains(&*name),
        "stderr does not name {name}: {stderr}"
    );
    assert!(
        stderr.contains("choose another output file (nothing was written)"),
        "not the guard's error: {stderr}"
    );
    assert_eq!(
        std::fs::read(input).unwrap(),
        before,
        "{} was changed",
        input.display()
    );
}

fn p(path: &Path) -> PathBuf {
    path.to_path_buf()
}

#[test]
fn pitch_refuses_to_overwrite_its_wav() {
    let d = tempfile::tempdir().unwrap();
    let wav = d.path().join("s.wav");
    write_wav(&wav);
    assert_refused(&[&"pitch", &"--wav", &p(&wav), &"--out", &p(&wav)], &wav);
    // Spelt differently: ./s.wav from the folder, and a symlink.
    let out = bin()
        .current_dir(d.path())
        .args(["pitch", "--wav", "s.wav", "--out", "./s.wav"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--wav s.wav"));
    #[cfg(unix)]
    {
        let link = d.path().join("link.csv");
        std::os::unix::fs::symlink(&wav, &link).unwrap();
        assert_refused(&[&"pitch", &"--wav", &p(&wav), &"--out", &p(&link)], &wav);
    }
    // Another output still works.
    let csv = d.path().join("f0.csv");
    let out = bin()
        .args(["pitch", "--wav"])
        .arg(&wav)
        .arg("--out")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        std::fs::read_to_string(&csv)
            .unwrap()
            .starts_with("time_s,f0_hz")
    );
}

#[test]
fn prosody_refuses_to_overwrite_its_wav() {
    let d = tempfile::tempdir().unwrap();
    let wav = d.path().join("s.wav");
    write_wav(&wav);
    assert_refused(&[&"prosody", &"--wav", &p(&wav), &"--out", &p(&wav)], &wav);
}

#[test]
fn synthesize_refuses_to_overwrite_its_model_or_wav() {
    let d = tempfile::tempdir().unwrap();
    let wav = d.path().join("s.wav");
    write_wav(&wav);
    // The guard comes before the model is read, so any file serves as the model here.
    let model = d.path().join("model.json");
    std::fs::write(&model, b"{ \"not\": \"a model\" }\n").unwrap();
    let args = |out: &Path| -> Vec<PathBuf> {
        ["synthesize", "--model"]
            .iter()
            .map(PathBuf::from)
            .chain([p(&model), "--wav".into(), p(&wav), "--out".into(), p(out)])
            .collect()
    };
    let a = args(&wav);
    let refs: Vec<&dyn AsRef<std::ffi::OsStr>> = a.iter().map(|x| x as _).collect();
    assert_refused(&refs, &wav);
    let a = args(&model);
    let refs: Vec<&dyn AsRef<std::ffi::OsStr>> = a.iter().map(|x| x as _).collect();
    assert_refused(&refs, &model);
}

#[test]
fn export_refuses_to_overwrite_its_angles_model_or_mesh() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("a.csv");
    write_angles(&csv);
    assert_refused(
        &[&"export", &"bvh", &"--angles", &p(&csv), &"--out", &p(&csv)],
        &csv,
    );
    assert_refused(
        &[
            &"export",
            &"gltf",
            &"--angles",
            &p(&csv),
            &"--out",
            &p(&csv),
        ],
        &csv,
    );
    // The mesh is checked before it is loaded: any file serves.
    let mesh = d.path().join("m.glb");
    std::fs::write(&mesh, b"glTF mesh bytes").unwrap();
    assert_refused(
        &[
            &"export",
            &"gltf",
            &"--angles",
            &p(&csv),
            &"--mesh",
            &p(&mesh),
            &"--out",
            &p(&mesh),
        ],
        &mesh,
    );
    let model = d.path().join("model.json");
    std::fs::write(&model, b"{}\n").unwrap();
    assert_refused(
        &[
            &"export",
            &"textgrid",
            &"--model",
            &p(&model),
            &"--story",
            &"s1",
            &"--out",
            &p(&model),
        ],
        &model,
    );
}

#[test]
fn analyze_refuses_to_overwrite_the_manifest_or_a_story_file() {
    let d = tempfile::tempdir().unwrap();
    write_wav(&d.path().join("audio.wav"));
    write_angles(&d.path().join("angles.csv"));
    let manifest = d.path().join("corpus.json");
    std::fs::write(
        &manifest,
        r#"{ "format_version": 1, "speaker": "test", "stories": [
             { "id": "s1", "split": "train", "audio": "audio.wav",
               "motion": { "kind": "angles", "path": "angles.csv", "format": "headgesture" } } ] }"#,
    )
    .unwrap();
    let m = p(&manifest);
    assert_refused(&[&"analyze", &"--corpus", &m, &"--out", &m], &manifest);
    for f in ["audio.wav", "angles.csv"] {
        let input = d.path().join(f);
        assert_refused(&[&"analyze", &"--corpus", &m, &"--out", &p(&input)], &input);
    }
}

#[test]
fn from_talking_heads_refuses_to_overwrite_a_clip_file() {
    let d = tempfile::tempdir().unwrap();
    let clip = d.path().join("andrew_clip_1");
    std::fs::create_dir(&clip).unwrap();
    write_wav(&clip.join("audio.wav"));
    let pose = clip.join("head_pose.csv");
    std::fs::write(&pose, b"timestamp,pitch,yaw,roll\n0.0,1,2,3\n").unwrap();
    for f in ["head_pose.csv", "audio.wav"] {
        let input = clip.join(f);
        assert_refused(
            &[
                &"corpus",
                &"from-talking-heads",
                &p(d.path()),
                &"--out",
                &p(&input),
            ],
            &input,
        );
    }
}

/// An output that can never be a file (a folder, or a path through a file) is refused before any work:
/// the commands below have inputs that do not exist, so reaching them would be another error.
#[test]
fn an_output_that_cannot_be_a_file_is_refused_first() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("model.json");
    std::fs::write(&file, b"kept").unwrap();
    let missing = d.path().join("missing");
    for (out, says) in [
        (d.path().to_path_buf(), "is a folder"),
        (file.join("m.json"), "is a file, not a folder"),
    ] {
        let mut commands = vec![
            vec!["analyze", "--corpus"],
            vec!["synthesize", "--model"],
            vec!["prosody", "--wav"],
        ];
        // `render` is built with the workbench.
        if cfg!(feature = "gui") {
            commands.push(vec!["render", "--angles"]);
        }
        for args in commands {
            let mut c = bin();
            c.args(&args).arg(&missing).arg("--out").arg(&out);
            if args[0] == "synthesize" {
                c.arg("--wav").arg(&missing);
            }
            let r = c.output().unwrap();
            let stderr = String::from_utf8_lossy(&r.stderr);
            assert!(!r.status.success(), "{args:?}: exit 0");
            assert!(
                stderr.contains(says) && stderr.contains("nothing was written"),
                "{args:?} --out {}: {stderr}",
                out.display()
            );
        }
    }
    assert_eq!(std::fs::read(&file).unwrap(), b"kept");
}

/// A manifest already at `--out` (perhaps edited by hand) is kept unless `--force`: it used to be
/// replaced, even by a run that then failed its check.
#[test]
fn from_talking_heads_keeps_an_existing_manifest_unless_forced() {
    let d = tempfile::tempdir().unwrap();
    let clips = d.path().join("clips");
    let clip = clips.join("andrew_clip_1");
    std::fs::create_dir_all(&clip).unwrap();
    write_wav(&clip.join("audio.wav"));
    std::fs::write(
        clip.join("head_pose.csv"),
        b"timestamp,pitch,yaw,roll\n0.0,1,2,3\n",
    )
    .unwrap();
    let out = d.path().join("corpus.json");
    let mine = b"{ \"format_version\": 1, \"speaker\": \"edited by hand\", \"stories\": [] }";
    std::fs::write(&out, mine).unwrap();
    let run = |extra: &[&str], out: &Path| {
        bin()
            .args(["corpus", "from-talking-heads"])
            .arg(&clips)
            .arg("--out")
            .arg(out)
            .args(extra)
            .output()
            .unwrap()
    };
    let refused = run(&[], &out);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "exit 0: {stderr}");
    assert!(
        stderr.contains("corpus.json already exists") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        mine,
        "the manifest was changed"
    );
    // A folder is named as one.
    let folder = run(&[], d.path());
    let stderr = String::from_utf8_lossy(&folder.stderr);
    assert!(
        !folder.status.success() && stderr.contains("is a folder"),
        "{stderr}"
    );
    // Asked to: replaced by the clips' manifest.
    let forced = run(&["--force"], &out);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(
        text.contains("andrew_clip_1"),
        "not replaced ({:?}): {text}",
        forced.status
    );
}

#[cfg(feature = "vision")]
#[test]
fn track_refuses_two_outputs_in_one_file() {
    let d = tempfile::tempdir().unwrap();
    let video = d.path().join("v.mp4");
    std::fs::write(&video, b"not opened: the guard runs first").unwrap();
    let keep = d.path().join("keep.csv");
    std::fs::write(&keep, b"a file already there").unwrap();
    let spelt = d.path().join("./keep.csv");
    for (flag, path) in [("--overlay", &spelt), ("--frames-csv", &keep)] {
        let out = bin()
            .args(["track", "--mono"])
            .arg(&video)
            .arg("--out")
            .arg(&keep)
            .arg(flag)
            .arg(path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flag}: exit 0; {stderr}");
        assert!(
            stderr.contains("are the same file") && stderr.contains(flag),
            "{flag}: {stderr}"
        );
        assert_eq!(std::fs::read(&keep).unwrap(), b"a file already there");
    }
}

#[test]
fn from_talking_heads_guards_clips_the_manifest_leaves_out() {
    let d = tempfile::tempdir().unwrap();
    for clip in ["andrew_clip_1", "andrew_clip_2", "feifeili_clip_1"] {
        let c = d.path().join(clip);
        std::fs::create_dir(&c).unwrap();
        write_wav(&c.join("audio.wav"));
        std::fs::write(
            c.join("head_pose.csv"),
            b"timestamp,pitch,yaw,roll\n0.0,1,2,3\n",
        )
        .unwrap();
    }
    // Another speaker's clip, outside the manifest of `--speaker andrew`.
    let input = d.path().join("feifeili_clip_1/audio.wav");
    assert_refused(
        &[
            &"corpus",
            &"from-talking-heads",
            &p(d.path()),
            &"--speaker",
            &"andrew",
            &"--out",
            &p(&input),
        ],
        &input,
    );
}

/// `corpus synth` into a folder that already holds a speaker (or anything) refuses unless `--force`:
/// it used to overwrite the manifest and speech silently and leave the old model beside them.
#[test]
fn corpus_synth_refuses_a_folder_with_files_unless_forced() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("speaker");
    let synth = |extra: &[&str]| {
        let mut c = bin();
        c.args([
            "corpus",
            "synth",
            "--no-video",
            "--stories",
            "2",
            "--story-seconds",
            "5",
        ])
        .arg("--out")
        .arg(&out)
        .args(extra)
        .env("RUST_BACKTRACE", "0");
        c.output().unwrap()
    };
    assert!(synth(&[]).status.success(), "a new folder is fine");
    let model = out.join("model.json");
    std::fs::write(&model, b"the model of the first speaker").unwrap();
    let manifest = std::fs::read(out.join("corpus.json")).unwrap();
    let again = synth(&["--seed", "9"]);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(!again.status.success(), "{stderr}");
    assert!(
        stderr.contains("already holds")
            && stderr.contains("--force")
            && stderr.contains("corpus.json"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(out.join("corpus.json")).unwrap(), manifest);
    assert_eq!(
        std::fs::read(&model).unwrap(),
        b"the model of the first speaker"
    );
    // With --force it writes (the new seed gives another speech).
    let audio = std::fs::read(out.join("story1/audio.wav")).unwrap();
    assert!(synth(&["--seed", "9", "--force"]).status.success());
    assert_ne!(std::fs::read(out.join("story1/audio.wav")).unwrap(), audio);
    // A file where the folder belongs.
    let file = d.path().join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let o = bin()
        .args(["corpus", "synth", "--no-video", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a file"));
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
    // An empty folder is fine.
    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let o = bin()
        .args([
            "corpus",
            "synth",
            "--no-video",
            "--stories",
            "1",
            "--story-seconds",
            "5",
            "--out",
        ])
        .arg(&empty)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// An output named as another format than the command writes is refused before any work (it was
/// written anyway: CSV text in `a.bvh`, an MP4 in `a.png`), with the command that writes that
/// format; an extension the program does not know, or none, is left alone.
#[test]
fn an_output_named_as_another_format_is_refused() {
    let d = tempfile::tempdir().unwrap();
    let missing = d.path().join("missing");
    let mut cases = vec![
        (vec!["synthesize", "--model"], "a.bvh", "`export bvh`"),
        (vec!["synthesize", "--model"], "a.mp4", "`render`"),
        (vec!["export", "bvh", "--angles"], "a.csv", "`synthesize`"),
        (
            vec!["export", "textgrid", "--model"],
            "a.csv",
            "`synthesize`",
        ),
        (vec!["prosody", "--wav"], "a.json", "`analyze`"),
    ];
    // `render` is built with the workbench.
    if cfg!(feature = "gui") {
        cases.push((vec!["render", "--angles"], "a.png", "no command"));
    }
    for (args, out, names) in cases {
        let mut c = bin();
        c.args(&args)
            .arg(&missing)
            .arg("--out")
            .arg(d.path().join(out));
        if args[0] == "synthesize" {
            c.arg("--wav").arg(&missing);
        }
        if args[1] == "textgrid" {
            c.args(["--story", "s"]);
        }
        let r = c.output().unwrap();
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?} {out}: exit 0");
        assert!(
            stderr.contains("this command writes") && stderr.contains(names),
            "{args:?} --out {out}: {stderr}"
        );
    }
    // Not a format it knows: the command goes on (and fails on its missing input instead).
    let r = bin()
        .args(["synthesize", "--model"])
        .arg(&missing)
        .arg("--wav")
        .arg(&missing)
        .arg("--out")
        .arg(d.path().join("a.txt"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!stderr.contains("this command writes"), "{stderr}");
    assert!(stderr.contains("missing"), "{stderr}");
}

/// A `corpus synth` that fails after writing part of a speaker into a new folder (here its videos:
/// no ffmpeg on the PATH) removes what it wrote, so the next run needs no `--force`; in a folder that
/// already held files (`--force`) it removes nothing.
#[test]
fn a_failed_corpus_synth_leaves_no_half_speaker() {
    let d = tempfile::tempdir().unwrap();
    let no_tools = d.path().join("empty-path");
    std::fs::create_dir(&no_tools).unwrap();
    let synth = |out: &Path, extra: &[&str]| {
        bin()
            .env("PATH", &no_tools)
            .args(["corpus", "synth", "--stories", "1", "--story-seconds", "5"])
            .args(["--size", "160x120", "--out"])
            .arg(out)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = d.path().join("speaker");
    let r = synth(&out, &[]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "exit 0 without ffmpeg: {stderr}");
    assert!(
        stderr.contains("ffmpeg") && stderr.contains("nothing was kept"),
        "{stderr}"
    );
    assert!(!out.exists(), "the half-written speaker is still there");
    assert_eq!(entries(d.path()), ["empty-path"], "left beside it");
    // An empty folder stays empty.
    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert!(!synth(&empty, &[]).status.success());
    assert!(entries(&empty).is_empty());
    let kept = d.path().join("kept");
    std::fs::create_dir(&kept).unwrap();
    std::fs::write(kept.join("notes.txt"), b"mine").unwrap();
    let r = synth(&kept, &["--force"]);
    assert!(!r.status.success());
    assert_eq!(std::fs::read(kept.join("notes.txt")).unwrap(), b"mine");
    assert!(
        kept.join("story1/audio.wav").exists(),
        "nothing is removed there"
    );
}

/// The names in a folder, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A `corpus synth` killed outright (no chance to clean up) leaves no half speaker at `--out`: only the
/// hidden folder it was generating into, which does not stop the next run. The next run's report names
/// the files where they end up.
#[test]
fn a_killed_corpus_synth_leaves_no_half_speaker() {
    if Command::new("ffmpeg").arg("-version").output().is_err() {
        println!(
            "skipped: no ffmpeg on the PATH, and the run must still be writing videos when killed"
        );
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("speaker");
    let mut child = bin()
        .args(["corpus", "synth", "--stories", "2", "--story-seconds", "40"])
        .args(["--size", "320x240", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the speech of a story is written, then kill it while its videos are rendered.
    let started = std::time::Instant::now();
    let staged = loop {
        let hidden = entries(d.path())
            .into_iter()
            .find(|n| n.starts_with(".speaker.synth-"));
        if let Some(h) = hidden
            && d.path().join(&h).join("story1/audio.wav").exists()
        {
            break h;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before the speech of the first story was seen"
        );
        assert!(started.elapsed().as_secs() < 120, "no speech after 120 s");
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let finished = child.try_wait().unwrap().is_some();
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!finished, "the run finished before it could be killed");
    assert!(!out.exists(), "a half speaker is at --out");
    assert_eq!(entries(d.path()), std::slice::from_ref(&staged));
    // The next run needs no --force, and its report names the files under --out.
    let r = bin()
        .args(["corpus", "synth", "--stories", "1", "--story-seconds", "5"])
        .args(["--no-video", "--json", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    for path in [
        &report["out_dir"],
        &report["manifest"],
        &report["planted"],
        &report["stories"][0]["audio"],
        &report["stories"][0]["truth"],
    ] {
        let path = Path::new(path.as_str().unwrap());
        assert!(
            path.starts_with(&out),
            "{} is not under --out",
            path.display()
        );
        assert!(path.exists(), "{}", path.display());
    }
    // It names the killed run's folder.
    assert_eq!(
        report["leftovers"],
        serde_json::json!([d.path().join(&staged)]),
        "{report}"
    );
    assert_eq!(entries(d.path()), [staged, "speaker".to_string()]);
}

/// A hidden folder that a killed `corpus synth` left beside `--out` is named on stderr by the next run
/// into that name (it is what the killed run wrote, and nothing reads it), and not by a run into another.
#[test]
fn corpus_synth_names_what_a_killed_run_left() {
    let d = tempfile::tempdir().unwrap();
    let left = d.path().join(".speaker.synth-1-0");
    std::fs::create_dir_all(left.join("story1")).unwrap();
    // Not a leftover of a run into `speaker`: one into `speaker.synth-x`, and a name of no run.
    std::fs::create_dir(d.path().join(".speaker.synth-x.synth-1-0")).unwrap();
    std::fs::create_dir(d.path().join(".speaker.synth-old")).unwrap();
    let run = |name: &str| {
        let r = bin()
            .args(["corpus", "synth", "--stories", "1", "--story-seconds", "5"])
            .args(["--no-video", "--out"])
            .arg(d.path().join(name))
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        String::from_utf8_lossy(&r.stderr).into_owned()
    };
    let other = run("another");
    assert!(!other.contains("was left by"), "{other}");
    let same = run("speaker");
    assert!(
        same.contains(&format!("note: {} was left by a run", left.display())),
        "{same}"
    );
    assert_eq!(same.matches("was left by").count(), 1, "{same}");
    assert!(
        left.join("story1").is_dir(),
        "the leftover is the user's to remove"
    );
}
