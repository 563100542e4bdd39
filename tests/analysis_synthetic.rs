//! Stage I and II on a small synthetic speaker with planted structure (`analysis_common`): the labels
//! found against the planted labels (adjusted Rand index computed here from the truth files, not taken
//! from the model), Fig. 11's structure of Γgp, the saved model, TextGrid export read back, and the
//! errors for too little data.

mod analysis_common;

use analysis_common::{fixture, params};
use headgesture::analysis::recovery::adjusted_rand_index;
use headgesture::analysis::{
    AnalysisError, AnalysisModel, Choices, PatternChoice, Stream, analyze_data, stage1_choose,
    stage1_sweep,
};
use headgesture::corpus::synthetic::StoryTruth;
use headgesture::export::textgrid::TextGrid;
use headgesture::progress::Control;

#[test]
fn stage1_labels_match_the_planted_gestures() {
    let f = fixture();
    let train = f.data.train();
    let (mut truth, mut found) = (Vec::new(), Vec::new());
    for (story, labels) in train.iter().zip(&f.model.labels) {
        let t = StoryTruth::load(story.truth_dir.as_ref().unwrap()).unwrap();
        assert_eq!(
            labels.gesture.len(),
            t.gesture.len(),
            "one label per video frame"
        );
        for (k, &g) in t.gesture.iter().enumerate() {
            if g >= 0 {
                truth.push(g as i64);
                found.push(labels.gesture[k] as i64);
            }
        }
    }
    let ari = adjusted_rand_index(&truth, &found);
    let m = f.model.gesture.chosen.m;
    assert!(ari >= 0.8, "gesture ARI {ari:.3} at M = {m}");
    // The planted count ±1 (the sweep covers 4..=6).
    assert!((4..=6).contains(&m), "M = {m}");
    // The model's own recovery report agrees with this computation.
    let r = f.model.recovery.as_ref().expect("planted truth is found");
    assert!((r.gesture_ari - ari).abs() < 1e-12);
    assert_eq!(r.planted, [5, 5, 6]);
    assert_eq!(r.gesture_ari_by_m.len(), 3);
}

#[test]
fn prosody_labels_are_downsampled_to_the_video_rate() {
    let f = fixture();
    for l in &f.model.labels {
        assert_eq!(l.prosody.len(), l.gesture.len());
        // Frame k at 30 fps takes the 100 Hz label nearest to k/30 s.
        for (k, &p) in l.prosody.iter().enumerate().step_by(37) {
            let j = ((k as f64 / 30.0) * 100.0).round() as usize;
            assert_eq!(
                p,
                l.prosody_100hz[j.min(l.prosody_100hz.len() - 1)],
                "frame {k}"
            );
        }
    }
}

#[test]
fn stage2_finds_the_joint_patterns_and_ties_each_branch_to_a_gesture() {
    let f = fixture();
    let model = &f.model;
    assert!(model.joint.m >= model.gesture.chosen.m, "M_gp >= M_g");
    // Every swept M has a held-out eps_n (leave-one-story-out over three stories).
    assert!(model.joint.sweep.points.iter().all(|p| p.eps_n.is_some()));
    assert!(model.joint.eps_n_data.contains("leave-one-story-out"));
    // Joint labels against the planted joint events.
    let train = f.data.train();
    let (mut truth, mut found) = (Vec::new(), Vec::new());
    for (story, labels) in train.iter().zip(&model.labels) {
        let t = StoryTruth::load(story.truth_dir.as_ref().unwrap()).unwrap();
        for (k, &j) in t.joint.iter().enumerate() {
            if j >= 0 {
                truth.push(j as i64);
                found.push(labels.joint[k] as i64);
            }
        }
    }
    let ari = adjusted_rand_index(&truth, &found);
    assert!(ari >= 0.5, "joint ARI {ari:.3}");
    // Fig. 11: each state emits mostly one gesture pattern.
    let conc: Vec<f64> = model
        .joint
        .gesture_emissions
        .iter()
        .map(|row| row.iter().cloned().fold(0.0, f64::max))
        .collect();
    let mean = conc.iter().sum::<f64>() / conc.len() as f64;
    assert!(mean >= 0.7, "mean max P(g|s) = {mean:.3}");
    assert_eq!(
        model.joint.gesture_emissions.len(),
        model.joint.m * model.gamma_gp().n_states()
    );
}

#[test]
fn curves_are_normalised_and_the_trajectories_cover_every_pattern() {
    let f = fixture();
    for sweep in [&f.model.gesture.sweep, &f.model.prosody.sweep] {
        let a: Vec<f64> = sweep.points.iter().map(|p| p.alpha_norm).collect();
        let b: Vec<f64> = sweep.points.iter().map(|p| p.beta_norm).collect();
        for v in [&a, &b] {
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert!(lo.abs() < 1e-12 && (hi - 1.0).abs() < 1e-12, "{v:?}");
        }
    }
    let g = &f.model.gesture.patterns;
    assert_eq!(g.len(), f.model.gesture.chosen.m);
    let total: usize = g.iter().map(|p| p.frames).sum();
    let frames: usize = f.model.labels.iter().map(|l| l.gesture.len()).sum();
    assert_eq!(total, frames, "every frame is in one pattern's segments");
    assert!(
        g.iter()
            .all(|p| p.channels.len() == 3 && p.mean[0].len() == 50)
    );
    let p = &f.model.prosody.patterns;
    assert_eq!(p.len(), f.model.prosody.chosen.m);
    assert_eq!(p[0].channels, vec!["pitch_hz", "intensity_db"]);
}

fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(1e-300),
                "{at}: {x} vs {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_json_close(p, q, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (k, p) in x {
                assert_json_close(p, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn the_model_round_trips_and_rejects_other_files() {
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.json");
    f.model.save(&path).unwrap();
    let back = AnalysisModel::load(&path).unwrap();
    // serde_json's default float parser may differ from the exact value in the last bit; integers
    // (labels, segments, M's) and strings must be identical, numbers within 1e-12 relative.
    let a: serde_json::Value = serde_json::from_str(&f.model.to_json().unwrap()).unwrap();
    let b: serde_json::Value = serde_json::from_str(&back.to_json().unwrap()).unwrap();
    assert_json_close(&a, &b, "model");
    assert_eq!(back.labels, f.model.labels);
    assert_eq!(back.pattern_counts(), f.model.pattern_counts());
    let text = std::fs::read_to_string(&path).unwrap();
    let bumped = text.replacen("\"format_version\": 1", "\"format_version\": 99", 1);
    let e = AnalysisModel::from_json(&bumped, "bumped.json").unwrap_err();
    assert!(
        matches!(e, AnalysisError::UnsupportedFormatVersion { found: 99, .. }),
        "{e}"
    );
    let e = AnalysisModel::from_json("{\"format_version\": 1}", "corpus.json").unwrap_err();
    assert!(
        e.to_string().contains("corpus.json") && e.to_string().contains("no `kind` field"),
        "{e}"
    );
    let e = AnalysisModel::from_json("{\"kind\": 3}", "k.json").unwrap_err();
    assert!(e.to_string().contains("kind is 3, not a string"), "{e}");
    // JSON that is not an object is "not a model", whatever it holds.
    for other in ["null", "3", "[\"headgesture_analysis_model\", 1]"] {
        let e = AnalysisModel::from_json(other, "other.json")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("other.json") && e.contains("no `kind` field"),
            "{other}: {e}"
        );
    }
    // A field of the wrong type is named with its place in the file (the model is parsed from the
    // text, not from a JSON tree, which knows no line numbers).
    let line = text
        .lines()
        .position(|l| l.contains("\"gesture_rate_hz\""))
        .unwrap()
        + 1;
    let typo = text.replacen(
        "\"gesture_rate_hz\": 30.0",
        "\"gesture_rate_hz\": \"30\"",
        1,
    );
    let e = AnalysisModel::from_json(&typo, "typo.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("typo.json") && e.contains(&format!("line {line}")),
        "{e}"
    );
}

/// A saved model is user data: a damaged one is refused on load with the field named, before
/// synthesis or evaluation could index or clamp with it.
#[test]
fn a_damaged_model_is_refused_with_the_field_named() {
    let f = fixture();
    let [mg, _, _] = f.model.pattern_counts();
    type Damage = Box<dyn Fn(&mut AnalysisModel)>;
    let cases: Vec<(Damage, &str)> = vec![
        (
            Box::new(|m| m.angle_range_deg[1] = [5.0, -5.0]),
            "angle_range_deg of phi",
        ),
        (
            Box::new(move |m| m.labels[0].gesture_segments[0].branch = mg),
            "gesture segment 0",
        ),
        (
            Box::new(|m| {
                let s = &mut m.labels[0].gesture_segments[1];
                s.end = s.start;
            }),
            "gesture segment 1",
        ),
        (
            Box::new(|m| m.labels[1].prosody_segments[0].end = usize::MAX),
            "prosody segment 0",
        ),
        (
            Box::new(move |m| m.labels[0].gesture[5] = mg),
            "gesture frame 5",
        ),
        (
            Box::new(|m| {
                m.labels[0].prosody.pop();
            }),
            "differ in length",
        ),
        (
            Box::new(|m| {
                m.joint.prosody_emissions[2].pop();
            }),
            "prosody_emissions row 2",
        ),
        (
            Box::new(move |m| m.joint.gesture_of_state[0] = mg),
            "gesture_of_state",
        ),
        // `evaluate` failed on these with "no training data", naming no file or field.
        (Box::new(|m| m.labels.clear()), "training_stories lists"),
        (
            Box::new(|m| {
                m.labels.pop();
            }),
            "training_stories lists",
        ),
        (
            Box::new(|m| m.labels[0].id = "someone else".into()),
            "someone else",
        ),
        (
            Box::new(|m| {
                m.training_stories.clear();
                m.labels.clear();
            }),
            "training_stories is empty",
        ),
        (Box::new(|m| m.prosody.chosen.m += 1), "prosody.chosen.m"),
        (Box::new(|m| m.joint.m += 1), "joint.m is"),
        (Box::new(|m| m.gesture_rate_hz = 1e12), "gesture rate"),
        (Box::new(|m| m.gesture_rate_hz = 1e-300), "gesture rate"),
        (Box::new(|m| m.labels[0].rate_hz = 0.0), "rate_hz"),
        // The speech of a synthesis is analysed with the model's prosody parameters.
        (
            Box::new(|m| m.prosody_params.pitch.max_candidates = 1 << 62),
            "max_candidates",
        ),
        (
            Box::new(|m| m.prosody_params.pitch.pitch_floor_hz = 0.0),
            "pitch floor",
        ),
        (
            Box::new(|m| m.prosody_params.pitch_lowpass_cutoff_hz = 60.0),
            "cut-off",
        ),
        (
            Box::new(|m| m.prosody_params.pitch_lowpass_order = 0),
            "order",
        ),
        (
            Box::new(|m| {
                if let Some(s) = m.prosody_params.fixed_stats.as_mut() {
                    s.pitch_std_hz = Some(-1.0);
                }
            }),
            "fixed_stats.pitch_std_hz",
        ),
        (
            Box::new(|m| m.prosody_params.utterance.min_pause_s = -1.0),
            "min_pause_s",
        ),
        (
            Box::new(|m| m.params.synthesis.median_width = 4),
            "params.synthesis: invalid median width",
        ),
        (
            Box::new(|m| m.params.synthesis.overlap_frames = usize::MAX),
            "params.synthesis: invalid overlap",
        ),
        (
            Box::new(|m| {
                let other = m.prosody.swept[0].1.clone();
                m.gesture.swept[0].1 = other;
            }),
            "gesture.swept",
        ),
        (
            Box::new(|m| {
                let k = m.joint.swept[0].0;
                m.joint.swept[0].0 = k + 1;
            }),
            "joint.swept",
        ),
    ];
    for (damage, words) in cases {
        let mut m = f.model.clone();
        damage(&mut m);
        let text = m.to_json().unwrap();
        let e = AnalysisModel::from_json(&text, "damaged.json").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("damaged.json") && msg.contains(words),
            "{words}: {msg}"
        );
    }
    // The undamaged model still loads.
    assert!(AnalysisModel::from_json(&f.model.to_json().unwrap(), "model.json").is_ok());
}

#[test]
fn textgrid_export_reads_back_with_the_pattern_names() {
    let f = fixture();
    let mut model = f.model.clone();
    model.rename(Stream::Gesture, 0, "big \"nod\"").unwrap();
    model.rename(Stream::Prosody, 1, "falling").unwrap();
    assert!(model.rename(Stream::Joint, 99, "x").is_err());
    let id = &model.labels[0].id;
    let grid = model.story_textgrid(id).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("labels.TextGrid");
    grid.write(&path).unwrap();
    let back = TextGrid::parse(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let names: Vec<&str> = back.tiers.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names, ["gesture", "prosody", "joint"]);
    let labels = &model.labels[0];
    // Gesture tier: one interval per run of equal labels, named by the model.
    let runs: Vec<(usize, usize)> = {
        let mut v = Vec::new();
        let mut start = 0;
        for k in 1..=labels.gesture.len() {
            if k == labels.gesture.len() || labels.gesture[k] != labels.gesture[start] {
                v.push((start, labels.gesture[start]));
                start = k;
            }
        }
        v
    };
    let tier = &back.tiers[0];
    assert_eq!(tier.intervals.len(), runs.len());
    for (iv, (start, label)) in tier.intervals.iter().zip(&runs) {
        assert!((iv.start_s - *start as f64 / 30.0).abs() < 1e-9);
        assert_eq!(iv.text, model.names.name(Stream::Gesture, *label));
    }
    assert!(tier.intervals.iter().any(|i| i.text == "big \"nod\""));
    assert!(back.tiers[1].intervals.iter().any(|i| i.text == "falling"));
    assert!(model.story_textgrid("no-such-story").is_err());
}

#[test]
fn settings_beyond_their_bounds_are_refused_before_any_fit() {
    let f = fixture();
    type Damage = fn(&mut headgesture::analysis::AnalysisParams);
    let damaged: [(&str, Damage); 5] = [
        ("Gaussian width", |p| p.synthesis.gaussian_width = 14),
        ("restarts", |p| p.restarts = 1001),
        // 1e308 failed with "raise the emission pseudocount", naming no κ.
        ("stream weights", |p| p.stream_weights = [1.0, 1e308]),
        ("stream weights", |p| p.stream_weights = [0.0, 1.0]),
        ("stream weights", |p| p.stream_weights = [f64::NAN, 1.0]),
    ];
    for (field, damage) in damaged {
        let mut p = params();
        damage(&mut p);
        let e = stage1_sweep(&f.data, &p, &Control::none()).unwrap_err();
        assert!(
            matches!(e, AnalysisError::InvalidParameter { name, .. } if name == field),
            "{field}: {e}"
        );
    }
}

#[test]
fn a_fit_error_names_the_story_not_the_sequence_index() {
    let f = fixture();
    let mut data = f.data.clone();
    let second = data
        .stories
        .iter()
        .filter(|s| s.split == headgesture::corpus::Split::Train)
        .nth(1)
        .unwrap()
        .id
        .clone();
    let story = data.stories.iter_mut().find(|s| s.id == second).unwrap();
    story.gesture[40][0] = f64::NAN;
    let mut p = params();
    p.gesture_range = headgesture::analysis::MRange::new(3, 3);
    p.prosody_range = headgesture::analysis::MRange::new(3, 3);
    let e = stage1_sweep(&data, &p, &Control::none()).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(&e, AnalysisError::HmmInStory { story, .. } if *story == second),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("story `{second}`")) && msg.contains("frame 40"),
        "{msg}"
    );
}

/// The fixture's parameters with one M per stream ([gesture, prosody, joint]), and Stage I at those M.
fn stage1_at(
    m: [usize; 3],
) -> (
    headgesture::analysis::AnalysisParams,
    headgesture::analysis::Stage1,
) {
    let f = fixture();
    let mut p = params();
    p.gesture_range = headgesture::analysis::MRange::new(m[0], m[0]);
    p.prosody_range = headgesture::analysis::MRange::new(m[1], m[1]);
    p.joint_range = headgesture::analysis::MRange::new(m[2], m[2]);
    let ctl = Control::none();
    let sweep = stage1_sweep(&f.data, &p, &ctl).unwrap();
    let s1 = stage1_choose(
        &f.data,
        &sweep,
        PatternChoice::Auto,
        PatternChoice::Auto,
        &p,
        &ctl,
    )
    .unwrap();
    (p, s1)
}

#[test]
fn a_joint_fit_error_names_the_story_not_the_sequence_index() {
    let f = fixture();
    let ctl = Control::none();
    let (p, mut s1) = stage1_at([3, 3, 3]);
    // A gesture label outside the alphabet in frame 40 of the second training story's joint stream.
    let second = s1.labels[1].id.clone();
    s1.labels[1].gesture[40] = 99;
    let e = headgesture::analysis::stage2_sweep(&f.data, &s1, &p, &ctl).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(&e, AnalysisError::HmmInStory { story, stream: "joint labels", .. } if *story == second),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("story `{second}`")) && msg.contains("frame 40"),
        "{msg}"
    );
}

#[test]
fn too_little_data_for_m_says_how_much_is_needed() {
    let f = fixture();
    let frames: usize = f.data.train().iter().map(|s| s.gesture.len()).sum();
    assert_eq!(frames, 3 * 900);
    // An explicit M beyond what 2700 frames support (5 frames per state, N = 10: M <= 54).
    let mut p = params();
    p.gesture_range = headgesture::analysis::MRange::new(5, 5);
    p.prosody_range = headgesture::analysis::MRange::new(4, 4);
    let sweep = stage1_sweep(&f.data, &p, &Control::none()).unwrap();
    let e = stage1_choose(
        &f.data,
        &sweep,
        PatternChoice::Fixed(60),
        PatternChoice::Auto,
        &p,
        &Control::none(),
    )
    .unwrap_err();
    match &e {
        AnalysisError::TooLittleData {
            stream,
            m,
            frames: got,
            needed,
            max_m,
            ..
        } => {
            assert_eq!(
                (*stream, *m, *got, *needed, *max_m),
                (Stream::Gesture, 60, 2700, 3000, 54)
            );
        }
        other => panic!("unexpected {other}"),
    }
    let msg = e.to_string();
    assert!(
        msg.contains("3000") && msg.contains("2700") && msg.contains("at most 54"),
        "{msg}"
    );
    // A sweep range wholly beyond the data.
    p.gesture_range = headgesture::analysis::MRange::new(55, 60);
    assert!(matches!(
        stage1_sweep(&f.data, &p, &Control::none()),
        Err(AnalysisError::TooLittleData {
            m: 55,
            needed: 2750,
            ..
        })
    ));
    // Joint patterns: N = 4 on 2700 frames supports M <= 135.
    let e = analyze_data(
        &f.data,
        &{
            let mut q = params();
            q.gesture_range = headgesture::analysis::MRange::new(5, 5);
            q.prosody_range = headgesture::analysis::MRange::new(4, 4);
            q.joint_range = headgesture::analysis::MRange::new(5, 5);
            q
        },
        Choices {
            joint: PatternChoice::Fixed(200),
            ..Choices::default()
        },
        &Control::none(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("needs at least 4000"), "{e}");
}

#[test]
fn a_user_choice_outside_the_sweep_is_refitted() {
    let f = fixture();
    let mut p = params();
    p.gesture_range = headgesture::analysis::MRange::new(5, 5);
    p.prosody_range = headgesture::analysis::MRange::new(4, 4);
    let sweep = stage1_sweep(&f.data, &p, &Control::none()).unwrap();
    let s1 = stage1_choose(
        &f.data,
        &sweep,
        PatternChoice::Fixed(3),
        PatternChoice::Auto,
        &p,
        &Control::none(),
    )
    .unwrap();
    assert_eq!(s1.gesture.m, 3);
    assert!(s1.gesture.chosen_by_user);
    assert_eq!(s1.gesture.model.n_branches(), 3);
    assert!(s1.labels.iter().all(|l| l.gesture.iter().all(|&g| g < 3)));
    assert_eq!(s1.prosody.m, 4);
}

#[test]
fn stream_weights_reach_the_joint_model_and_change_its_fit() {
    let f = fixture();
    let ctl = Control::none();
    let (p, s1) = stage1_at([5, 4, 6]);
    let fit = |weights: [f64; 2]| {
        let mut q = p.clone();
        q.stream_weights = weights;
        let sw = headgesture::analysis::stage2_sweep(&f.data, &s1, &q, &ctl).unwrap();
        headgesture::analysis::stage2_choose(&s1, &sw, PatternChoice::Auto, &q, &ctl)
            .unwrap()
            .model
    };
    let unit = fit([1.0, 1.0]);
    let heavy = fit([1.0, 4.0]);
    assert_eq!(
        (unit.emissions().weight(0), unit.emissions().weight(1)),
        (1.0, 1.0)
    );
    assert_eq!(
        (heavy.emissions().weight(0), heavy.emissions().weight(1)),
        (1.0, 4.0)
    );
    // κ_p = 4 makes the prosody stream dominate the state posteriors, so EM ends elsewhere: the gesture
    // emissions of the two fits differ.
    let emis = |h: &headgesture::hmm::MultistreamDiscreteHmm| -> Vec<f64> {
        (0..h.n_states())
            .flat_map(|s| (0..5).map(move |v| (s, v)))
            .map(|(s, v)| h.emissions().probability(0, s, v))
            .collect()
    };
    let diff = emis(&unit)
        .iter()
        .zip(emis(&heavy))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff > 1e-3, "largest emission difference {diff}");
}

#[test]
fn silent_speech_and_a_still_head_are_warned_about_not_refused() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = analysis_common::write_corpus(dir.path(), 3, 20.0);
    let corpus = headgesture::corpus::Corpus::load(&manifest).unwrap();
    let (first, second) = (&corpus.manifest.stories[0], &corpus.manifest.stories[1]);
    // The first story's speech muted (same length and rate), the second story's head held still.
    let audio = corpus.load_audio(first).unwrap();
    let muted = headgesture::audio::Audio {
        sample_rate_hz: audio.sample_rate_hz,
        samples: vec![0.0; audio.samples.len()],
    };
    headgesture::audio::write_wav(&corpus.resolve(&first.audio), &muted).unwrap();
    let headgesture::corpus::Motion::Angles { path, .. } = &second.motion else {
        panic!("the synthetic speaker without video has angle files");
    };
    let mut angles = corpus.load_angles(second).unwrap().angles;
    for e in &mut angles.deg {
        *e = [1.0, -2.0, 0.5];
    }
    angles.write_csv(&corpus.resolve(path)).unwrap();

    let data = headgesture::analysis::load_corpus_data(
        &corpus,
        &headgesture::prosody::ProsodyParams::default(),
        &Control::none(),
    )
    .unwrap();
    let about = |id: &str| -> Vec<&String> {
        data.warnings
            .iter()
            .filter(|w| w.starts_with(&format!("story `{id}`")))
            .collect()
    };
    let muted_w = about(&first.id);
    assert_eq!(muted_w.len(), 1, "{:?}", data.warnings);
    assert!(
        muted_w[0].contains("no speech found") && muted_w[0].contains("no frame is voiced"),
        "{:?}",
        data.warnings
    );
    assert!(
        muted_w.iter().all(|w| !w.contains("head angles")),
        "{muted_w:?}"
    );
    let still_w = about(&second.id);
    assert_eq!(still_w.len(), 1, "{:?}", data.warnings);
    assert!(
        still_w[0].contains("head angles vary by less than"),
        "{still_w:?}"
    );
    assert!(
        about(&corpus.manifest.stories[2].id).is_empty(),
        "{:?}",
        data.warnings
    );
}

/// A value of the wrong type anywhere in a saved model (a hand edit, a bad merge) is named by its path
/// in the file, also inside the HMMs the model keeps, and a line number is given only where it is the
/// value's own.
#[test]
fn a_wrong_value_in_the_model_file_is_named_by_its_path() {
    let f = fixture();
    let good: serde_json::Value = serde_json::from_str(&f.model.to_json().unwrap()).unwrap();
    let cases: [(&[&str], &str); 5] = [
        // A field of the chosen stream, which the model keeps beside the stream's sweep.
        (
            &["prosody", "m"],
            "prosody.m: invalid type: string \"x\", expected usize at line ",
        ),
        (
            &["prosody", "model", "model", "emissions", "means", "3"],
            "prosody.model.model.emissions.means[3]: invalid type: string \"x\", expected f64",
        ),
        (
            &[
                "gesture",
                "swept",
                "1",
                "model",
                "model",
                "emissions",
                "variances",
                "0",
            ],
            "gesture.swept[1].model.model.emissions.variances[0]: invalid type: string \"x\", expected f64",
        ),
        (
            &["joint", "model", "format_version"],
            "joint.model.format_version: ",
        ),
        (
            &["labels", "0", "gesture", "5"],
            "labels[0].gesture[5]: invalid type: string \"x\", expected usize at line ",
        ),
    ];
    for (at, want) in cases {
        let mut v = good.clone();
        let mut slot = &mut v;
        for key in at {
            slot = match key.parse::<usize>() {
                Ok(i) => &mut slot[i],
                Err(_) => &mut slot[*key],
            };
        }
        assert!(!slot.is_null(), "{at:?} is in the model");
        *slot = if at.last() == Some(&"format_version") {
            serde_json::json!(99)
        } else {
            serde_json::json!("x")
        };
        let text = serde_json::to_string_pretty(&v).unwrap();
        let msg = AnalysisModel::from_json(&text, "edited.json")
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("edited.json: not an analysis model: ") && msg.contains(want),
            "{at:?}: {msg}"
        );
        if want.ends_with("at line ") {
            // The line given is the wrong value's own.
            let lines: Vec<usize> = text
                .lines()
                .enumerate()
                .filter(|(_, l)| l.contains("\"x\""))
                .map(|(k, _)| k)
                .collect();
            assert_eq!(lines.len(), 1, "one edited value");
            let line = lines[0] + 1;
            assert!(msg.contains(&format!("at line {line} column")), "{msg}");
        } else {
            assert!(!msg.contains(" at line "), "{msg}");
        }
    }
}

/// Models written before the swept HMMs were kept (no `swept` field) still load, with none kept.
#[test]
fn a_model_without_its_swept_hmms_still_loads() {
    let f = fixture();
    assert!(!f.model.gesture.swept.is_empty(), "the fixture keeps them");
    let mut v: serde_json::Value = serde_json::from_str(&f.model.to_json().unwrap()).unwrap();
    for stream in ["gesture", "prosody"] {
        v[stream].as_object_mut().unwrap().remove("swept").unwrap();
    }
    let m = AnalysisModel::from_json(&v.to_string(), "old.json").unwrap();
    assert!(m.gesture.swept.is_empty() && m.prosody.swept.is_empty());
    // (JSON text round trips floats to the last bit only with serde_json's float_roundtrip feature.)
    for (a, b) in [
        (&m.gesture.chosen, &f.model.gesture.chosen),
        (&m.prosody.chosen, &f.model.prosody.chosen),
    ] {
        assert_eq!(
            (a.stream, a.m, a.chosen_by_user),
            (b.stream, b.m, b.chosen_by_user)
        );
        assert_eq!(a.model.n_branches(), b.model.n_branches());
    }
    // A whole stream of the wrong type is named as what it should be.
    v["prosody"] = serde_json::json!(3);
    let e = AnalysisModel::from_json(&v.to_string(), "old.json")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("prosody: invalid type: integer `3`, expected a Stage I stream"),
        "{e}"
    );
}

/// Fig. 9's intensity trajectories stay in a range of levels although the synthetic voice's pauses
/// hold frames of exact digital silence (−300 dB): those count as the floor 60 dB below the speaker's
/// mean, not as a level (a pause pattern was drawn at −360 dB).
#[test]
fn prosody_trajectories_floor_digital_silence() {
    use headgesture::analysis::model::TRAJECTORY_INTENSITY_FLOOR_DB;
    let f = fixture();
    // The precondition that makes this test able to fail: silent frames inside the patterns' segments.
    let silent_in_segments: usize = f
        .model
        .labels
        .iter()
        .map(|l| {
            let story = f.data.stories.iter().find(|s| s.id == l.id).unwrap();
            l.prosody_segments
                .iter()
                .flat_map(|s| s.start..s.start + s.len())
                .filter(|&k| story.prosody.intensity_db[k] <= -299.0)
                .count()
        })
        .sum();
    assert!(silent_in_segments > 0, "no digital silence in the fixture");
    let i = f.model.prosody.patterns[0]
        .channels
        .iter()
        .position(|c| c == "intensity_db")
        .unwrap();
    for p in &f.model.prosody.patterns {
        for (m, s) in p.mean[i].iter().zip(&p.std[i]) {
            let (m, s) = (m.unwrap(), s.unwrap());
            assert!(
                (-TRAJECTORY_INTENSITY_FLOOR_DB..=40.0).contains(&m) && s <= 50.0,
                "pattern {}: {m} ± {s} dB",
                p.pattern
            );
        }
    }
}
