//! The evaluation of §5.3 on the small synthetic speaker: the 100-trial statistics are reproducible with
//! a seed, every method is scored on every measure, the still head has no spread over trials, and the
//! reference points order as they must (the labels of the original motion beat labels drawn at random).

mod analysis_common;

use analysis_common::fixture;
use headgesture::analysis::StoryData;
use headgesture::analysis::evaluate::{EvaluateParams, MethodScores, evaluate};
use headgesture::corpus::Split;
use headgesture::progress::Control;

fn test_stories() -> Vec<StoryData> {
    fixture().data.split(Split::Test).cloned().collect()
}

#[test]
fn an_iohmm_beyond_the_state_bound_is_refused_before_training() {
    let f = fixture();
    let stories = test_stories();
    for n in [0, 1001, usize::MAX] {
        let p = EvaluateParams {
            iohmm_states: Some(n),
            ..EvaluateParams::default()
        };
        let e = evaluate(&f.model, &stories, Split::Test, &p, &Control::none()).unwrap_err();
        assert!(e.to_string().contains("IOHMM states"), "{n}: {e}");
    }
}

#[test]
fn a_trial_count_beyond_its_bounds_is_refused_before_any_work() {
    // 10^9 trials tried to allocate 112 GB and aborted the process.
    let f = fixture();
    let stories = test_stories();
    for n in [0, 100_001, 1_000_000_000] {
        let p = EvaluateParams {
            trials: n,
            ..EvaluateParams::default()
        };
        let e = evaluate(&f.model, &stories, Split::Test, &p, &Control::none()).unwrap_err();
        assert!(
            e.to_string().contains("trials") && e.to_string().contains("100000"),
            "{n}: {e}"
        );
    }
}

/// More degraded-oracle rows than the bound are refused (their random streams would reach the expected
/// motions'), as is a keep that is no probability.
#[test]
fn degraded_oracle_rows_beyond_their_bounds_are_refused() {
    let f = fixture();
    let stories = test_stories();
    for (keep, says) in [(vec![0.5; 101], "at most 100"), (vec![1.5], "in [0, 1]")] {
        let p = EvaluateParams {
            trials: 1,
            oracle_keep: keep,
            ..EvaluateParams::default()
        };
        let e = evaluate(&f.model, &stories, Split::Test, &p, &Control::none()).unwrap_err();
        assert!(e.to_string().contains(says), "{e}");
    }
}

/// The error of an evaluation of the fixture's model on `stories`, as text.
fn evaluation_error(stories: &[StoryData]) -> String {
    let p = EvaluateParams::default();
    evaluate(&fixture().model, stories, Split::Test, &p, &Control::none())
        .unwrap_err()
        .to_string()
}

#[test]
fn an_error_in_a_test_story_names_that_story() {
    let mut stories = test_stories();
    stories[0].gesture[40][1] = f64::NAN;
    let id = stories[0].id.clone();
    let msg = evaluation_error(&stories);
    assert!(
        msg.contains(&format!("story `{id}` (head-gesture features)")) && msg.contains("frame 40"),
        "{msg}"
    );
}

#[test]
fn a_test_story_too_short_to_synthesize_is_named() {
    let mut stories = test_stories();
    let s = &mut stories[0];
    let keep = 3;
    s.gesture.truncate(keep);
    s.angles.deg.truncate(keep);
    let p = &mut s.prosody;
    for v in [
        &mut p.v,
        &mut p.dv,
        &mut p.i,
        &mut p.f0_hz,
        &mut p.intensity_db,
    ] {
        v.truncate(keep * 3);
    }
    p.active.truncate(keep * 3);
    p.utterances.clear();
    let id = s.id.clone();
    let msg = evaluation_error(&stories);
    assert!(
        msg.starts_with(&format!(
            "story `{id}`: the speech is too short: it gives 3 video frames"
        )),
        "{msg}"
    );
}

#[test]
fn a_test_story_without_speech_is_warned_about_in_the_table() {
    let mut stories = test_stories();
    let id = stories[0].id.clone();
    // What the features of a muted file record: no voiced frame, no utterance.
    let p = &mut stories[0].prosody;
    p.f0_hz.iter_mut().for_each(|f| *f = 0.0);
    p.utterances.clear();
    let p = EvaluateParams {
        trials: 2,
        ..EvaluateParams::default()
    };
    let clean = evaluate(
        &fixture().model,
        &test_stories(),
        Split::Test,
        &p,
        &Control::none(),
    )
    .unwrap();
    assert!(clean.warnings.is_empty(), "{:?}", clean.warnings);
    let e = evaluate(
        &fixture().model,
        &stories,
        Split::Test,
        &p,
        &Control::none(),
    )
    .unwrap();
    assert_eq!(e.warnings.len(), 1, "{:?}", e.warnings);
    assert!(
        e.warnings[0].starts_with(&format!("story `{id}`: no speech found")),
        "{:?}",
        e.warnings
    );
}

#[test]
fn hundred_trials_are_reproducible_with_a_seed() {
    let f = fixture();
    let stories = test_stories();
    let p = |seed| EvaluateParams {
        trials: 100,
        seed,
        ..EvaluateParams::default()
    };
    let a = evaluate(&f.model, &stories, Split::Test, &p(7), &Control::none()).unwrap();
    let b = evaluate(&f.model, &stories, Split::Test, &p(7), &Control::none()).unwrap();
    assert_eq!(a, b);
    let c = evaluate(&f.model, &stories, Split::Test, &p(8), &Control::none()).unwrap();
    assert_ne!(a.gamma_gp.eps_n, c.gamma_gp.eps_n);
    assert_eq!(a.trials, 100);
    assert_eq!(a.frames, 900);
    assert_eq!(a.iohmm_states, f.model.joint.m * 4);

    for m in [&a.gamma_gp, &a.iohmm, &a.random_segments, &a.oracle_labels] {
        for v in [m.eps_n, m.eps_m, m.eps_e, m.velocity_ratio] {
            assert!(v[0].is_finite() && v[1].is_finite() && v[1] >= 0.0, "{v:?}");
        }
        assert!(m.lag_s.is_some());
    }
    // A still head: one value, no spread, no lag.
    assert_eq!(a.mean_pose.eps_n[1], 0.0);
    assert!(a.mean_pose.lag_s.is_none());
    assert!(a.mean_pose.diversity.iter().all(|d| d[0].abs() < 1e-9));
    // The ceiling beats random patterns on every distance.
    let (o, r) = (&a.oracle_labels, &a.random_segments);
    assert!(o.eps_n[0] < r.eps_n[0] && o.eps_m[0] < r.eps_m[0] && o.eps_e[0] < r.eps_e[0]);
    // The degraded oracle: the agreement it reaches tracks its keep probability (whole segments are
    // kept or relabelled to another pattern), and losing labels costs distance.
    assert_eq!(a.oracle_degraded.len(), 3);
    for d in &a.oracle_degraded {
        assert!(
            (d.agreement[0] - d.keep).abs() < 0.12,
            "keep {} agreement {:?}",
            d.keep,
            d.agreement
        );
    }
    let worst = a.oracle_degraded.last().unwrap();
    assert!(worst.keep < 0.5);
    assert!(worst.scores.eps_e[0] > o.eps_e[0] && worst.scores.eps_n[0] > o.eps_n[0]);
    // Label shares: one per Λg pattern, each summing to 1; the test motion's are Λg's own decoding of
    // the test angles, counted here independently.
    let mg = f.model.pattern_counts()[0];
    let l = &a.label_shares;
    for v in [&l.gamma_gp, &l.iohmm, &l.oracle, &l.training] {
        assert_eq!(v.len(), mg);
        assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-9, "{v:?}");
    }
    let mut counts = vec![0usize; mg];
    for s in &stories {
        for g in f.model.lambda_g().decode(&s.gesture).unwrap().labels {
            counts[g] += 1;
        }
    }
    for (k, &c) in counts.iter().enumerate() {
        assert!(
            (l.oracle[k] - c as f64 / 900.0).abs() < 1e-12,
            "pattern {k}"
        );
    }
    // JSON layout of the CLI: [mean, std] pairs under the method names.
    let v = serde_json::to_value(&a).unwrap();
    assert_eq!(v["gamma_gp"]["eps_n"].as_array().unwrap().len(), 2);
    assert!(v["iohmm"]["eps_e"].is_array() && v["mean_pose"]["eps_m"].is_array());
}

/// The expected-motion row is the mean of the trials' motion along sampled label paths: with the
/// sampled rule and one trial it is the Γgp row itself; over many trials it is closer to the original
/// than the trials are on average (the triangle inequality, frame by frame: ε_e and ε_m of a mean motion
/// are at most the mean of theirs) and damped (smaller diversity on every axis); it is the same on one
/// thread as on many (summed in trial order). The IOHMM's expected motion over many trials is closer
/// than one draw and damped.
#[test]
fn the_expected_motion_is_the_mean_of_the_sampled_trials() {
    use headgesture::synthesis::LabelDecoding;
    let f = fixture();
    let stories = test_stories();
    let p = |trials, decoding| {
        let mut p = EvaluateParams {
            trials,
            seed: 3,
            oracle_keep: vec![],
            ..EvaluateParams::default()
        };
        p.synthesis.label_decoding = decoding;
        p
    };
    let run = |p: &EvaluateParams| evaluate(&f.model, &stories, Split::Test, p, &Control::none());
    let one = run(&p(1, LabelDecoding::Sampled)).unwrap();
    let x = one.gamma_gp_expected.as_ref().unwrap();
    assert_eq!(
        [x.eps_n[0], x.eps_m[0], x.eps_e[0]],
        [
            one.gamma_gp.eps_n[0],
            one.gamma_gp.eps_m[0],
            one.gamma_gp.eps_e[0]
        ]
    );
    let many = run(&p(40, LabelDecoding::Sampled)).unwrap();
    // `mean` is closer to the original than `draws` on ε_e and ε_m, and damped on every axis.
    let closer_and_damped = |mean: &MethodScores, draws: &MethodScores| {
        assert!(mean.eps_e[0] < draws.eps_e[0], "{mean:?} {draws:?}");
        assert!(mean.eps_m[0] < draws.eps_m[0], "{mean:?} {draws:?}");
        for axis in 0..3 {
            assert!(
                mean.diversity[axis][0] < draws.diversity[axis][0],
                "axis {axis}: {:?} {:?}",
                mean.diversity,
                draws.diversity
            );
        }
    };
    let (x, g) = (many.gamma_gp_expected.as_ref().unwrap(), &many.gamma_gp);
    closer_and_damped(x, g);
    assert_eq!(x.eps_e[1], 0.0);
    // The IOHMM's expected motion: the mean of 40 drawn label paths is closer than one draw and damped
    // on every axis (that the draws are not the IOHMM row's labels is `hmm::iohmm`'s unit test).
    let (i1, i40) = (
        one.iohmm_expected.as_ref().unwrap(),
        many.iohmm_expected.as_ref().unwrap(),
    );
    closer_and_damped(i40, i1);
    // Under the paper's Viterbi rule the row still draws its label paths.
    let viterbi = run(&p(40, LabelDecoding::Viterbi)).unwrap();
    let xv = viterbi.gamma_gp_expected.as_ref().unwrap();
    assert!(
        (xv.eps_e[0] - x.eps_e[0]).abs() < 0.15 * x.eps_e[0],
        "{xv:?} {x:?}"
    );
    let single = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| run(&p(40, LabelDecoding::Viterbi)).unwrap());
    assert_eq!(single, viterbi);
}
