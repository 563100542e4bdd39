//! The subcommands end to end on a tiny synthetic corpus: `analyze` → `synthesize` → `evaluate` →
//! `export textgrid`, each with `--json`, plus the errors a user meets first (an M the data cannot
//! support, a story the model does not know).

mod analysis_common;

use std::process::Command;

use headgesture::export::textgrid::TextGrid;

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args(args)
        .output()
        .expect("run headgesture");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn analyze_synthesize_evaluate_export() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = analysis_common::write_corpus(dir.path(), 3, 20.0);
    let m = manifest.to_str().unwrap();
    let model = dir.path().join("model.json");
    let model_s = model.to_str().unwrap();
    let (ok, out, err) = run(&[
        "analyze",
        "--corpus",
        m,
        "--out",
        model_s,
        "--gesture-range",
        "5..5",
        "--prosody-range",
        "4..4",
        "--joint-range",
        "5..6",
        "--restarts",
        "1",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["chosen"][0], 5);
    assert_eq!(v["chosen"][1], 4);
    assert!(v["joint"]["sweep"]["points"].as_array().unwrap().len() == 2);
    assert!(v["gesture"]["sweep"]["points"][0]["alpha"].is_number());
    assert!(v["recovery"]["gesture_ari"].is_number());

    let wav = dir.path().join("story3/audio.wav");
    let angles = dir.path().join("angles.csv");
    let (ok, out, err) = run(&[
        "synthesize",
        "--model",
        model_s,
        "--wav",
        wav.to_str().unwrap(),
        "--out",
        angles.to_str().unwrap(),
        "--seed",
        "3",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["frames"], 600);
    assert_eq!(v["speech_stats"], "own");
    let read = headgesture::gesture::angles::HeadAngles::read_csv(&angles).unwrap();
    assert_eq!(read.len(), 600);
    assert_eq!(read.rate_hz, 30.0);
    // The training speaker's normalisation is one option away (and a typo is named).
    let angles_m = dir.path().join("angles_model.csv");
    let (ok, out, err) = run(&[
        "synthesize",
        "--model",
        model_s,
        "--wav",
        wav.to_str().unwrap(),
        "--out",
        angles_m.to_str().unwrap(),
        "--speech-stats",
        "model",
        "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["speech_stats"], "model");
    let (ok, _, err) = run(&[
        "synthesize",
        "--model",
        model_s,
        "--wav",
        wav.to_str().unwrap(),
        "--out",
        angles_m.to_str().unwrap(),
        "--speech-stats",
        "mine",
    ]);
    assert!(!ok && err.contains("`mine`: use `own` or `model`"), "{err}");

    // A model whose synthesis settings differ (as a workbench with other filter settings trains it):
    // synthesize uses them unless told otherwise, as `evaluate` and the workbench do. The oracle is
    // the core's synthesis with those settings.
    let mut other = headgesture::analysis::AnalysisModel::load(&model).unwrap();
    other.params.synthesis.overlap_frames = 5;
    other.params.synthesis.median_width = 7;
    let other_path = dir.path().join("model_other.json");
    other.save(&other_path).unwrap();
    let angles_o = dir.path().join("angles_other.csv");
    let synth = |model: &std::path::Path, out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "synthesize",
            "--model",
            model.to_str().unwrap(),
            "--wav",
            wav.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--seed",
            "3",
            "--json",
        ];
        args.extend_from_slice(extra);
        let (ok, out_s, err) = run(&args);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out_s).unwrap();
        (
            v,
            headgesture::gesture::angles::HeadAngles::read_csv(out).unwrap(),
        )
    };
    let (v, got) = synth(&other_path, &angles_o, &[]);
    assert_eq!(v["overlap_frames"], 5);
    let audio = headgesture::audio::load_wav(&wav).unwrap();
    let params = headgesture::synthesis::SynthesisParams {
        seed: 3,
        ..other.params.synthesis.clone()
    };
    let want = headgesture::synthesis::synthesize(
        &other,
        &audio,
        &params,
        &headgesture::progress::Control::none(),
    )
    .unwrap()
    .angles;
    assert_eq!(got.len(), want.len());
    for (g, w) in got.deg.iter().zip(&want.deg) {
        for a in 0..3 {
            assert!((g[a] - w[a]).abs() < 1e-5, "{g:?} vs {w:?}");
        }
    }
    let first = headgesture::gesture::angles::HeadAngles::read_csv(&angles).unwrap();
    assert_ne!(got.deg, first.deg, "the settings made a difference");
    // --overlap still overrides the model's.
    let (v, _) = synth(&other_path, &angles_o, &["--overlap", "2"]);
    assert_eq!(v["overlap_frames"], 2);

    let (ok, out, err) = run(&[
        "evaluate", "--model", model_s, "--corpus", m, "--trials", "3", "--json",
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["warnings"].is_array(), "{v}");
    // The test speech normalised by the training speaker's statistics instead of its own.
    let (ok, out_model, err) = run(&[
        "evaluate",
        "--model",
        model_s,
        "--corpus",
        m,
        "--trials",
        "3",
        "--speech-stats",
        "model",
        "--json",
    ]);
    assert!(ok, "{err}");
    let by_model: serde_json::Value = serde_json::from_str(&out_model).unwrap();
    // The still head does not hear the speech; Γgp does.
    assert_eq!(v["speech_stats"], "own");
    assert_eq!(by_model["speech_stats"], "model");
    assert_eq!(by_model["mean_pose"], v["mean_pose"]);
    assert_ne!(by_model["gamma_gp"], v["gamma_gp"]);
    for method in ["gamma_gp", "iohmm", "random_segments", "mean_pose"] {
        for measure in ["eps_n", "eps_m", "eps_e"] {
            let pair = v[method][measure].as_array().unwrap();
            assert_eq!(pair.len(), 2, "{method}.{measure}");
            assert!(pair[0].as_f64().unwrap().is_finite());
        }
    }

    let grid = dir.path().join("labels.TextGrid");
    let (ok, _, err) = run(&[
        "export",
        "textgrid",
        "--model",
        model_s,
        "--story",
        "story1",
        "--out",
        grid.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let g = TextGrid::parse(&std::fs::read_to_string(&grid).unwrap()).unwrap();
    assert_eq!(g.tiers.len(), 3);
    assert!(g.tiers[0].intervals.iter().all(|i| i.text.starts_with('G')));

    let (ok, _, err) = run(&[
        "export",
        "textgrid",
        "--model",
        model_s,
        "--story",
        "story9",
        "--out",
        grid.to_str().unwrap(),
    ]);
    assert!(
        !ok && err.contains("story9") && err.contains("story1"),
        "{err}"
    );
    let (ok, _, err) = run(&[
        "analyze",
        "--corpus",
        m,
        "--out",
        model_s,
        "--gesture-patterns",
        "100",
        "--gesture-range",
        "5..5",
        "--prosody-range",
        "4..4",
        "--joint-range",
        "5..5",
        "--restarts",
        "1",
    ]);
    assert!(
        !ok && err.contains("M = 100") && err.contains("needs at least 5000"),
        "{err}"
    );
}

/// The model does not depend on the vector unit: `analyze` with the lattice and emission kernels capped
/// to the portable eight-lane code, to AVX2 (two four-lane vectors) and with the best the CPU has
/// (AVX-512 where present), and with one or three worker threads, writes the same bytes. Before the
/// AVX2 path worked in pairs, its four-lane sums differed in the last bits (this test failed).
#[test]
fn analyze_writes_the_same_model_on_every_simd_backend_and_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = analysis_common::write_corpus(dir.path(), 3, 20.0);
    let mut models = Vec::new();
    for (simd, threads) in [
        ("portable", ""),
        ("avx2", ""),
        ("", ""),
        ("", "1"),
        ("", "3"),
    ] {
        let model = dir.path().join(format!("model-{simd}-{threads}.json"));
        let out = Command::new(env!("CARGO_BIN_EXE_headgesture"))
            .env("HEADGESTURE_SIMD", simd)
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "analyze",
                "--corpus",
                manifest.to_str().unwrap(),
                "--out",
                model.to_str().unwrap(),
                "--gesture-range",
                "3..5",
                "--prosody-range",
                "3..4",
                "--joint-range",
                "5..6",
                "--restarts",
                "2",
            ])
            .output()
            .expect("run headgesture");
        assert!(
            out.status.success(),
            "{simd}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        models.push(((simd, threads), std::fs::read(&model).unwrap()));
    }
    for ((simd, threads), bytes) in &models[1..] {
        assert!(
            *bytes == models[0].1,
            "the model trained with HEADGESTURE_SIMD={simd:?} RAYON_NUM_THREADS={threads:?} \
             differs from the portable one"
        );
    }
}

/// An error is one line that says each cause once: the file errors carry their I/O cause, which
/// anyhow's report printed a second time under "Caused by", followed by a backtrace when
/// RUST_BACKTRACE was set.
#[test]
fn an_error_says_its_cause_once_without_a_backtrace() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_headgesture"))
        .args([
            "synthesize",
            "--model",
            "/nonexistent/model.json",
            "--wav",
            "x.wav",
            "--out",
        ])
        .arg(std::env::temp_dir().join("never-written.csv"))
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(
        err.starts_with("Error: ") && err.contains("/nonexistent/model.json"),
        "{err}"
    );
    assert!(
        !err.contains("backtrace") && err.trim_end().lines().count() == 1,
        "{err}"
    );
}

/// Stage I's suggestion by either rule: the knee of α by default, the §5.2 crossing on request; the
/// JSON names both, the knee is the L-method's on the printed α curve, and the rule is recorded in the
/// model file. A rule that does not exist is named.
#[test]
fn the_suggested_m_follows_the_chosen_rule_and_names_the_other() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = analysis_common::write_corpus(dir.path(), 3, 20.0);
    let m = manifest.to_str().unwrap();
    let analyze = |out: &str, rule: Option<&str>| {
        let model = dir.path().join(out);
        let mut args = vec![
            "analyze",
            "--corpus",
            m,
            "--out",
            model.to_str().unwrap(),
            "--gesture-range",
            "2..6",
            "--prosody-range",
            "2..6",
            "--joint-range",
            "6..6",
            "--restarts",
            "1",
            "--json",
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
        if let Some(r) = rule {
            args.extend(["--m-rule".to_owned(), r.to_owned()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, out, err) = run(&args);
        assert!(ok, "{err}");
        let v: serde_json::Value = serde_json::from_str(&out).unwrap();
        let saved: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
        (v, saved["params"]["m_rule"].clone())
    };
    let (knee, knee_rule) = analyze("knee.json", None);
    let (crossing, crossing_rule) = analyze("crossing.json", Some("crossing"));
    assert_eq!(knee_rule, "alpha_knee");
    assert_eq!(crossing_rule, "crossing");
    for (i, stream) in ["gesture", "prosody"].into_iter().enumerate() {
        let (sk, sc) = (
            &knee[stream]["sweep"]["suggestion"],
            &crossing[stream]["sweep"]["suggestion"],
        );
        // Same sweep (the rule only reads it), so the same two answers either way.
        assert_eq!(sk["knee_m"], sc["knee_m"], "{stream}");
        assert_eq!(sk["crossing_m"], sc["crossing_m"], "{stream}");
        assert_eq!(sk["m"], sk["knee_m"], "{stream}");
        assert_eq!(sc["m"], sc["crossing_m"], "{stream}");
        assert_eq!(knee["chosen"][i], sk["m"]);
        assert_eq!(crossing["chosen"][i], sc["m"]);
        let points: Vec<headgesture::analysis::CurvePoint> =
            serde_json::from_value(knee[stream]["sweep"]["points"].clone()).unwrap();
        assert_eq!(points.len(), 5);
        let by_library = headgesture::analysis::select::alpha_knee(&points).unwrap();
        assert_eq!(sk["knee_m"], by_library, "{stream}");
    }
    // The two rules disagree here on at least one stream, so the choice is seen to reach Stage I.
    assert!(
        ["gesture", "prosody"].iter().any(|s| {
            let g = &knee[*s]["sweep"]["suggestion"];
            g["knee_m"] != g["crossing_m"]
        }),
        "{} {}",
        knee["gesture"]["sweep"]["suggestion"],
        knee["prosody"]["sweep"]["suggestion"]
    );
    let (ok, _, err) = run(&[
        "analyze", "--corpus", m, "--out", "x.json", "--m-rule", "nearest",
    ]);
    assert!(
        !ok && err.contains("--m-rule") && err.contains("nearest"),
        "{err}"
    );
}
