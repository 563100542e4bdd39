//! The `pitch` and `prosody` subcommands end to end on a generated WAV: CSV layouts, JSON summaries, and
//! errors that name the file.

use std::process::Command;

use headgesture::audio::{Audio, write_wav};

fn tone_wav(dir: &std::path::Path) -> std::path::PathBuf {
    let fs = 16_000;
    let mut samples = vec![0.0f32; fs as usize / 2];
    samples.extend((0..fs as usize).map(|i| {
        let ph = 2.0 * std::f64::consts::PI * 180.0 * i as f64 / fs as f64;
        (0.3 * (ph.sin() + 0.5 * (2.0 * ph).sin())) as f32
    }));
    samples.extend(vec![0.0f32; fs as usize / 2]);
    let p = dir.join("tone.wav");
    write_wav(
        &p,
        &Audio {
            sample_rate_hz: fs,
            samples,
        },
    )
    .unwrap();
    p
}

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(args)
        .env("RUST_BACKTRACE", "0")
        .output()
        .unwrap()
}

#[test]
fn pitch_and_prosody_write_csv_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let wav = tone_wav(dir.path());
    let f0 = dir.path().join("f0.csv");
    let out = run(&[
        "pitch",
        "--wav",
        wav.to_str().unwrap(),
        "--out",
        f0.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        (summary["f0_max_hz"].as_f64().unwrap() - 180.0).abs() < 1.0,
        "{summary}"
    );
    let text = std::fs::read_to_string(&f0).unwrap();
    assert!(text.starts_with("time_s,f0_hz\n"));
    assert_eq!(
        text.lines().count() - 1,
        summary["frames"].as_u64().unwrap() as usize
    );

    let pros = dir.path().join("p.csv");
    let out = run(&[
        "prosody",
        "--wav",
        wav.to_str().unwrap(),
        "--out",
        pros.to_str().unwrap(),
        "--json",
        "--seed",
        "3",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "duration_s",
        "voiced_fraction",
        "f0_min_hz",
        "f0_max_hz",
        "elapsed_s",
    ] {
        assert!(s[key].is_number(), "{key} missing: {s}");
    }
    assert_eq!(s["frames"], 200);
    assert_eq!(s["utterances"].as_array().unwrap().len(), 1);
    let text = std::fs::read_to_string(&pros).unwrap();
    assert_eq!(
        text.lines().nth(1).unwrap(),
        "time_s,V,dV,I,f0_hz,intensity_db,voiced,active"
    );
    assert_eq!(text.lines().count(), 202);
}

#[test]
fn errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("not_audio.wav");
    std::fs::write(&bad, b"hello").unwrap();
    for cmd in ["pitch", "prosody"] {
        let out = run(&[
            cmd,
            "--wav",
            bad.to_str().unwrap(),
            "--out",
            dir.path().join("x.csv").to_str().unwrap(),
        ]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("not_audio.wav"), "{cmd}: {err}");
    }
    // Too short for the analysis window: the error names the file and says why.
    let short = dir.path().join("short.wav");
    write_wav(
        &short,
        &Audio {
            sample_rate_hz: 16_000,
            samples: vec![0.1; 200],
        },
    )
    .unwrap();
    let out = run(&[
        "prosody",
        "--wav",
        short.to_str().unwrap(),
        "--out",
        dir.path().join("y.csv").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("short.wav") && err.contains("shorter than"),
        "{err}"
    );
}

/// Every spelling of a negative number reaches the range check, not clap's "unexpected argument"
/// (`-1e-3` and `-.5` did before `cli::negatives`); an option followed by another option still says
/// that its value is missing.
#[test]
fn a_negative_value_reaches_the_range_check_not_the_argument_parser() {
    let dir = tempfile::tempdir().unwrap();
    let wav = tone_wav(dir.path());
    let out = dir.path().join("f0.csv");
    for (args, want) in [
        (
            &["--floor", "-5"][..],
            "pitch floor must be at least 1 Hz, got -5",
        ),
        (
            &["--floor", "-.5"],
            "pitch floor must be at least 1 Hz, got -0.5",
        ),
        (
            &["--time-step", "-1e-3"],
            "time step must be 0 (automatic) or at least 0.0001 s, got -0.001 s",
        ),
        (
            &["--floor", "--ceiling", "600"],
            "a value is required for '--floor <FLOOR>'",
        ),
    ] {
        let mut all = vec![
            "pitch",
            "--wav",
            wav.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend_from_slice(args);
        let o = run(&all);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert!(!out.exists());
    }
}
