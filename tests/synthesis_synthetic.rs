//! §4 synthesis with the small synthetic speaker's model (`analysis_common`): the output has the audio's
//! length at the video rate and stays within the trained angle range, the same seed gives the same
//! angles, the chain is the one of §4 (ℓ^g from Γp's state path by eq. 19), prosody transplant with
//! another speaker's speech, and a clear error for speech too short to synthesize.

mod analysis_common;

use analysis_common::{fixture, shared};
use headgesture::analysis::AnalysisError;
use headgesture::audio::{Audio, load_wav};
use headgesture::corpus::Split;
use headgesture::progress::Control;
use headgesture::synthesis::{DurationRule, SynthesisParams, label_segments, synthesize};

/// The fixture's model on `audio` with the default synthesis parameters.
fn synthesize_default(audio: &Audio) -> headgesture::synthesis::Synthesis {
    synthesize(
        &fixture().model,
        audio,
        &SynthesisParams::default(),
        &Control::none(),
    )
    .unwrap()
}

fn test_audio() -> Audio {
    let f = fixture();
    let story = f.corpus.stories(Split::Test).next().unwrap();
    f.corpus.load_audio(story).unwrap()
}

#[test]
fn output_has_the_audio_length_and_stays_in_the_trained_range() {
    let f = fixture();
    let audio = test_audio();
    let s = synthesize_default(&audio);
    let expected = (audio.duration_s() * 30.0).round() as usize;
    assert_eq!(s.angles.len(), expected);
    assert_eq!(s.angles.rate_hz, 30.0);
    assert_eq!(s.gesture_labels.len(), expected);
    assert_eq!(s.prosody_labels.len(), expected);
    let range = f.model.angle_range_deg;
    for (k, e) in s.angles.deg.iter().enumerate() {
        for a in 0..3 {
            assert!(
                e[a] >= range[a][0] - 1e-9 && e[a] <= range[a][1] + 1e-9,
                "frame {k} axis {a}: {} outside {:?}",
                e[a],
                range[a]
            );
        }
    }
    // The output moves: it is not the mean pose.
    let std = headgesture::metrics::axis_std(&s.angles.deg);
    assert!(std.iter().sum::<f64>() > 1.0, "{std:?}");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

/// Silent speech synthesizes (the fill noise of §2.2 drives it), with a warning that says so, as
/// `analyze` and `evaluate` warn of a silent story.
#[test]
fn silent_speech_is_warned_about() {
    let audio = Audio {
        sample_rate_hz: 16000,
        samples: vec![0.0; 16000 * 6],
    };
    let s = synthesize_default(&audio);
    assert_eq!(s.angles.len(), 180);
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    assert!(
        s.warnings[0].starts_with("no speech found")
            && s.warnings[0].contains("no frame is voiced"),
        "{:?}",
        s.warnings
    );
}

#[test]
fn eq_19_labels_come_from_the_gamma_p_state_path() {
    let f = fixture();
    let s = synthesize(
        &f.model,
        &test_audio(),
        &SynthesisParams::default(),
        &Control::none(),
    )
    .unwrap();
    let gamma = f.model.gamma_gp();
    let top = gamma.topology();
    let b = &f.model.joint.gesture_emissions;
    for (k, (state, &g)) in s.joint_states.iter().zip(&s.gesture_labels).enumerate() {
        let row = &b[top.index(*state)];
        let best = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(row[g], best, "frame {k}");
    }
    // The generated segments are the runs of ℓ^g, each extended by Δ on both sides.
    assert_eq!(s.generated.segments, label_segments(&s.gesture_labels));
    for (seg, (first, path)) in s.generated.segments.iter().zip(&s.generated.paths) {
        assert_eq!(*first, seg.start as i64 - 3);
        assert_eq!(path.len(), seg.len() + 6);
    }
}

#[test]
fn the_same_seed_gives_the_same_angles() {
    let f = fixture();
    let audio = test_audio();
    let p = |seed| SynthesisParams {
        seed,
        durations: DurationRule::Sampled,
        ..SynthesisParams::default()
    };
    let a = synthesize(&f.model, &audio, &p(5), &Control::none()).unwrap();
    let b = synthesize(&f.model, &audio, &p(5), &Control::none()).unwrap();
    let c = synthesize(&f.model, &audio, &p(6), &Control::none()).unwrap();
    assert_eq!(a.angles, b.angles);
    assert_ne!(a.angles, c.angles);
    // The labels depend on the speech only.
    assert_eq!(a.gesture_labels, c.gesture_labels);
}

#[test]
fn sampled_label_paths_change_with_the_seed_and_repeat_with_it() {
    use headgesture::synthesis::LabelDecoding;
    let f = fixture();
    let audio = test_audio();
    let p = |seed, label_decoding| SynthesisParams {
        seed,
        label_decoding,
        ..SynthesisParams::default()
    };
    let run = |seed| {
        synthesize(
            &f.model,
            &audio,
            &p(seed, LabelDecoding::Sampled),
            &Control::none(),
        )
        .unwrap()
    };
    let (a, b) = (run(5), run(5));
    assert_eq!(a.angles, b.angles);
    assert_eq!(a.gesture_labels, b.gesture_labels);
    // Other seeds draw other paths: over a few seeds the labels differ somewhere.
    assert!((6..10).any(|s| run(s).gesture_labels != a.gesture_labels));
    // eq. 19 along the drawn path, and the drawn path is one the topology allows: it starts in a
    // branch's first state, moves only by a self-loop, to the next state, or from a last state to a first
    // one, and (SequenceEnd::Complete) ends in a last state.
    let gamma = f.model.gamma_gp();
    let top = gamma.topology();
    let chain = top.dense();
    let bg = &f.model.joint.gesture_emissions;
    let idx: Vec<usize> = a.joint_states.iter().map(|s| top.index(*s)).collect();
    for (k, (&i, &g)) in idx.iter().zip(&a.gesture_labels).enumerate() {
        let row = &bg[i];
        assert_eq!(
            row[g],
            row.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            "frame {k}"
        );
    }
    assert_eq!(a.joint_states[0].state, 0);
    assert!(chain.start[idx[0]] > 0.0);
    for (k, w) in idx.windows(2).enumerate() {
        let (from, to) = (a.joint_states[k], a.joint_states[k + 1]);
        let allowed = to == from
            || (to.branch == from.branch && to.state == from.state + 1)
            || (from.state + 1 == top.n_states() && to.state == 0);
        assert!(allowed, "frame {k}: {from:?} -> {to:?}");
        assert!(chain.transitions[w[0]][w[1]] > 0.0, "frame {k}");
    }
    let last = *a.joint_states.last().unwrap();
    if top.end() == headgesture::hmm::SequenceEnd::Complete {
        assert_eq!(
            last.state + 1,
            top.n_states(),
            "ends inside a branch: {last:?}"
        );
    }
}

#[test]
fn prosody_transplant_with_another_speakers_speech() {
    let Some(wav) = shared("praat_reference/espeak_60s.wav") else {
        return;
    };
    let audio = load_wav(&wav).unwrap();
    let s = synthesize_default(&audio);
    assert_eq!(s.angles.len(), (audio.duration_s() * 30.0).round() as usize);
    assert!(s.angles.deg.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn speech_too_short_is_a_clear_error() {
    let f = fixture();
    let audio = Audio {
        sample_rate_hz: 16000,
        samples: vec![0.0; 1600],
    };
    let e = synthesize(
        &f.model,
        &audio,
        &SynthesisParams::default(),
        &Control::none(),
    );
    match e {
        Err(AnalysisError::SpeechTooShort { needed, .. }) => assert!(needed >= 4),
        Err(AnalysisError::Prosody(e)) => assert!(e.to_string().contains("short"), "{e}"),
        other => panic!("expected a too-short error, got {other:?}"),
    }
    let bad = SynthesisParams {
        median_width: 10,
        ..SynthesisParams::default()
    };
    let e = synthesize(&f.model, &test_audio(), &bad, &Control::none()).unwrap_err();
    assert!(e.to_string().contains("odd"), "{e}");
}

/// The speech's own normalisation (§4: features "extracted from the input speech signal") makes the
/// synthesis blind to the recording level, as a transplant to another voice or microphone needs: the
/// same speech 40 dB quieter gives the same prosody labels and angles. With the training speaker's
/// statistics the quieter speech reads as one long quiet stretch.
#[test]
fn the_speech_own_normalisation_ignores_the_recording_level() {
    use headgesture::synthesis::SpeechStats;
    let f = fixture();
    let audio = test_audio();
    let quiet = Audio {
        sample_rate_hz: audio.sample_rate_hz,
        samples: audio.samples.iter().map(|s| s * 0.01).collect(),
    };
    let run = |a: &Audio, stats| {
        let p = SynthesisParams {
            speech_stats: stats,
            ..SynthesisParams::default()
        };
        synthesize(&f.model, a, &p, &Control::none()).unwrap()
    };
    let agreement = |a: &[usize], b: &[usize]| {
        a.iter().zip(b).filter(|(x, y)| x == y).count() as f64 / a.len() as f64
    };
    let loud = run(&audio, SpeechStats::Own);
    let soft = run(&quiet, SpeechStats::Own);
    let same = agreement(&loud.prosody_labels, &soft.prosody_labels);
    assert!(
        same > 0.99,
        "own statistics: {same:.3} of the prosody labels agree"
    );
    let worst = loud
        .angles
        .deg
        .iter()
        .zip(&soft.angles.deg)
        .flat_map(|(a, b)| (0..3).map(move |i| (a[i] - b[i]).abs()))
        .fold(0.0f64, f64::max);
    eprintln!(
        "own statistics: labels agree on {same:.4}, angles differ by at most {worst:.2e} deg"
    );
    let loud_m = run(&audio, SpeechStats::Model);
    let soft_m = run(&quiet, SpeechStats::Model);
    let same_m = agreement(&loud_m.prosody_labels, &soft_m.prosody_labels);
    eprintln!("model statistics: labels agree on {same_m:.4}");
    assert!(
        same_m < 0.8,
        "the training speaker's statistics should be fooled by the level: {same_m:.3}"
    );
    // On the speaker's own recording the two normalisations read nearly the same labels.
    let both = agreement(&loud.prosody_labels, &loud_m.prosody_labels);
    assert!(both > 0.7, "{both:.3}");
}
