//! Training of the HMM engine: recovery of a known parallel HMM from its samples, EM monotonicity,
//! determinism, the model-order sweep, cancellation, save/load.

mod hmm_common;

use std::sync::atomic::AtomicBool;

use headgesture::hmm::{
    DiscreteEmissions, HmmError, MultistreamDiscreteHmm, ParallelGaussianHmm, SequenceEnd,
    Topology, Trainer, reference,
};
use headgesture::progress::{Control, Progress};
use hmm_common::{adjusted_rand_index, best_match, known_gaussian_model};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Samples `stories` sequences of `segments` segments each; returns frames and true branch labels.
fn sample_stories(
    model: &ParallelGaussianHmm,
    stories: usize,
    segments: usize,
    seed: u64,
) -> (Vec<Vec<Vec<f64>>>, Vec<Vec<usize>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..stories)
        .map(|_| {
            let s = model.sample(segments, &mut rng).unwrap();
            (s.observations, s.states.iter().map(|x| x.branch).collect())
        })
        .unzip()
}

#[test]
fn recovers_known_gaussian_branches_and_means() {
    let truth = known_gaussian_model();
    let (data, labels) = sample_stories(&truth, 3, 60, 5);
    let model = ParallelGaussianHmm::params(3, 3)
        .restarts(4)
        .seed(1)
        .fit(&data, &Control::none())
        .unwrap();
    let mut all_true = Vec::new();
    let mut all_pred = Vec::new();
    for (seq, lab) in data.iter().zip(&labels) {
        let d = model.decode(seq).unwrap();
        all_pred.extend(d.labels);
        all_true.extend(lab.iter().copied());
    }
    let ari = adjusted_rand_index(&all_true, &all_pred);
    assert!(ari >= 0.95, "adjusted Rand index {ari}");
    let map = best_match(&all_true, &all_pred, 3);
    for (m, &fitted) in map.iter().enumerate() {
        for n in 0..3 {
            let want = truth.emissions().mean(m * 3 + n);
            let got = model.emissions().mean(fitted * 3 + n);
            for d in 0..2 {
                assert!(
                    (want[d] - got[d]).abs() < 0.3,
                    "branch {m} state {n}: {got:?} vs {want:?}"
                );
            }
        }
        let a_true = truth.topology().self_loop(m, 1);
        let a_fit = model.topology().self_loop(fitted, 1);
        assert!(
            (a_true - a_fit).abs() < 0.12,
            "self-loop {a_fit} vs {a_true}"
        );
    }
    let report = model.report().unwrap();
    let ll_truth = truth.log_likelihood(&data).unwrap();
    assert!(
        report.log_likelihood >= ll_truth,
        "{} < {ll_truth}",
        report.log_likelihood
    );
    assert_eq!(report.restart_log_likelihoods.len(), 4);
    assert!(
        report
            .restart_log_likelihoods
            .iter()
            .all(|&l| l <= report.log_likelihood)
    );
}

#[test]
fn em_never_decreases_the_likelihood() {
    let truth = known_gaussian_model();
    let (data, _) = sample_stories(&truth, 2, 40, 9);
    // Start from a poor model: the known means shifted and shuffled, wide variances.
    let means: Vec<Vec<f64>> = (0..9)
        .map(|s| {
            let m = truth.emissions().mean((s * 4) % 9);
            vec![m[0] * 0.5 + 1.0, m[1] * 0.5 - 1.0]
        })
        .collect();
    let start = ParallelGaussianHmm::new(
        Topology::uniform(3, 3, 0.5, SequenceEnd::Complete).unwrap(),
        headgesture::hmm::GaussianEmissions::new(means, vec![vec![9.0, 9.0]; 9]).unwrap(),
    )
    .unwrap();
    let mut trainer = Trainer::new(start, &data).unwrap();
    let mut prev = f64::NEG_INFINITY;
    for it in 0..40 {
        let ll = trainer.em_step().unwrap();
        // The f32 density kernel adds ~1e-7 relative noise to each evaluation.
        assert!(
            ll >= prev - 1e-7 * ll.abs(),
            "iteration {it}: {ll} < {prev}"
        );
        prev = ll;
    }
    let fitted = ParallelGaussianHmm::params(3, 3)
        .restarts(2)
        .seed(3)
        .fit(&data, &Control::none())
        .unwrap();
    let r = fitted.report().unwrap();
    for (k, w) in r.history.windows(2).enumerate() {
        let reseeded = r.reseeds.iter().any(|x| x.iteration == Some(k));
        assert!(
            reseeded || w[1] >= w[0] - 1e-7 * w[0].abs(),
            "fit history step {k}: {w:?}"
        );
    }
}

#[test]
fn discrete_em_is_monotone_and_recovers_joint_patterns() {
    // A known Γ: 2 streams (3 and 4 labels), 2 branches of 2 states with distinct label pairs.
    let probs = vec![
        vec![
            vec![0.9, 0.05, 0.05],
            vec![0.05, 0.9, 0.05],
            vec![0.05, 0.05, 0.9],
            vec![0.9, 0.05, 0.05],
        ],
        vec![
            vec![0.85, 0.05, 0.05, 0.05],
            vec![0.05, 0.85, 0.05, 0.05],
            vec![0.05, 0.05, 0.85, 0.05],
            vec![0.05, 0.05, 0.05, 0.85],
        ],
    ];
    let truth = MultistreamDiscreteHmm::new(
        Topology::new(
            2,
            2,
            vec![0.8, 0.7, 0.75, 0.8],
            vec![0.5, 0.5],
            SequenceEnd::Complete,
        )
        .unwrap(),
        DiscreteEmissions::new(probs, vec![1.0, 1.0]).unwrap(),
    )
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let sample = truth.sample(120, &mut rng).unwrap();
    let labels: Vec<usize> = sample.states.iter().map(|s| s.branch).collect();
    let model = MultistreamDiscreteHmm::params(2, 2, vec![3, 4])
        .pseudocount(0.0)
        .restarts(3)
        .seed(2)
        .fit(&[&sample.observations], &Control::none())
        .unwrap();
    let r = model.report().unwrap();
    for (k, w) in r.history.windows(2).enumerate() {
        let reseeded = r.reseeds.iter().any(|x| x.iteration == Some(k));
        assert!(
            reseeded || w[1] >= w[0] - 1e-9 * w[0].abs(),
            "step {k}: {w:?}"
        );
    }
    let d = model.decode(&sample.observations).unwrap();
    let ari = adjusted_rand_index(&labels, &d.labels);
    let ari_truth =
        adjusted_rand_index(&labels, &truth.decode(&sample.observations).unwrap().labels);
    let ll_truth = truth.log_likelihood(&[&sample.observations]).unwrap();
    // The fit explains the data at least as well as the model that generated it, and segments as well.
    assert!(
        r.log_likelihood >= ll_truth,
        "{} < {ll_truth}",
        r.log_likelihood
    );
    assert!(
        ari >= 0.9 && ari >= ari_truth - 0.02,
        "adjusted Rand index {ari} (truth {ari_truth})"
    );
    // Per-state emission matrices are available and are distributions (Fig. 11).
    let b = model.emissions().emission_matrix(1).unwrap();
    assert_eq!((b.len(), b[0].len()), (4, 4));
    for row in &b {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
}

#[test]
fn same_seed_same_model() {
    let truth = known_gaussian_model();
    let (data, _) = sample_stories(&truth, 1, 30, 2);
    let p = ParallelGaussianHmm::params(3, 3).restarts(3).seed(77);
    let a = p.fit(&data, &Control::none()).unwrap();
    let b = p.fit(&data, &Control::none()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn sweep_reports_alpha_and_beta_per_m_and_can_be_cancelled() {
    let truth = known_gaussian_model();
    let (data, _) = sample_stories(&truth, 2, 40, 3);
    let seen = std::sync::Mutex::new(Vec::new());
    let sink = |p: Progress| seen.lock().unwrap().push(p);
    let flag = AtomicBool::new(false);
    let ctl = Control::new(&sink, &flag);
    let params = ParallelGaussianHmm::params(1, 3).restarts(2).seed(4);
    let points = params.sweep(1..=4, &data, &ctl).unwrap();
    assert_eq!(
        points.iter().map(|p| p.n_branches).collect::<Vec<_>>(),
        vec![1, 2, 3, 4]
    );
    for p in &points {
        assert_eq!(p.model.n_branches(), p.n_branches);
        assert_eq!(p.fitness, p.model.fitness(&data).unwrap());
    }
    // One branch: no rival for any segment, so β = 0 and every segment is unrivalled.
    assert_eq!(points[0].beta, 0.0);
    assert_eq!(
        points[0].fitness.unrivalled_segments,
        points[0].fitness.segments
    );
    // α grows until the true M = 3.
    assert!(points[1].alpha > points[0].alpha && points[2].alpha > points[1].alpha);
    assert!(points[2].beta > 0.0);
    let last = seen.lock().unwrap().last().map(|p| (p.done, p.total));
    assert_eq!(last, Some((12, 12)));

    flag.store(true, std::sync::atomic::Ordering::Relaxed);
    let err = params.sweep(1..=2, &data, &ctl).unwrap_err();
    assert!(matches!(err, HmmError::Cancelled(_)), "{err}");
    assert!(matches!(
        params.sweep(0..=2, &data, &Control::none()),
        Err(HmmError::InvalidBranchRange { .. })
    ));
}

#[test]
fn save_load_round_trip_and_version_check() {
    let truth = known_gaussian_model();
    let (data, _) = sample_stories(&truth, 1, 20, 8);
    let model = ParallelGaussianHmm::params(3, 3)
        .restarts(1)
        .fit(&data, &Control::none())
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lambda_g.json");
    model.save(&path).unwrap();
    let back = ParallelGaussianHmm::load(&path).unwrap();
    // JSON keeps every f64 to within an ulp of parsing; the decoding is the same.
    assert_eq!(back.topology().end(), model.topology().end());
    for (a, b) in back
        .topology()
        .self_loops()
        .iter()
        .zip(model.topology().self_loops())
    {
        assert!((a - b).abs() <= 1e-15 * b.abs());
    }
    for s in 0..9 {
        for (a, b) in back
            .emissions()
            .mean(s)
            .iter()
            .zip(model.emissions().mean(s))
        {
            assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0));
        }
    }
    let (r0, r1) = (back.report().unwrap(), model.report().unwrap());
    assert_eq!(
        (r0.iterations, r0.converged, r0.history.len()),
        (r1.iterations, r1.converged, r1.history.len())
    );
    for (a, b) in r0.history.iter().zip(&r1.history) {
        assert!((a - b).abs() <= 1e-14 * b.abs());
    }
    let (d0, d1) = (
        back.decode(&data[0]).unwrap(),
        model.decode(&data[0]).unwrap(),
    );
    assert_eq!(d0.states, d1.states);
    assert!((d0.log_score - d1.log_score).abs() < 1e-9 * d1.log_score.abs());

    let text = std::fs::read_to_string(&path).unwrap();
    let bumped = text.replacen("\"format_version\": 1", "\"format_version\": 2", 1);
    let err = ParallelGaussianHmm::from_json(&bumped, "x.json").unwrap_err();
    assert!(
        matches!(
            err,
            HmmError::UnsupportedFormatVersion {
                found: 2,
                supported: 1,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("x.json"));
    let err = MultistreamDiscreteHmm::from_json(&text, "x.json").unwrap_err();
    assert!(matches!(err, HmmError::WrongModelKind { .. }), "{err}");
    let err = ParallelGaussianHmm::from_json("{\"kind\": 3}", "x.json").unwrap_err();
    assert!(matches!(err, HmmError::ModelFormat { .. }), "{err}");
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    value["model"]["emissions"]["variances"][0] = serde_json::json!(-1.0);
    let broken = value.to_string();
    let err = ParallelGaussianHmm::from_json(&broken, "x.json").unwrap_err();
    assert!(matches!(err, HmmError::ModelFormat { .. }), "{err}");
    let err = ParallelGaussianHmm::load(&dir.path().join("missing.json")).unwrap_err();
    assert!(matches!(err, HmmError::File(_)), "{err}");
}

#[test]
fn a_million_frames_do_not_underflow() {
    let topo = Topology::new(
        2,
        2,
        vec![0.9, 0.8, 0.85, 0.9],
        vec![0.5, 0.5],
        SequenceEnd::Complete,
    )
    .unwrap();
    let em = headgesture::hmm::GaussianEmissions::new(
        vec![vec![0.0], vec![3.0], vec![-2.0], vec![1.0]],
        vec![vec![1.0], vec![0.5], vec![2.0], vec![1.0]],
    )
    .unwrap();
    let model = ParallelGaussianHmm::new(topo, em).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let frames = model.sample(65_000, &mut rng).unwrap().observations;
    assert!(frames.len() > 1_000_000, "{}", frames.len());
    let ll = model.log_likelihood(&[&frames]).unwrap();
    let want = reference::forward_log_likelihood(model.topology(), frames.len(), |t, s| {
        model.emissions().log_density(s, &frames[t])
    });
    assert!(
        ll.is_finite() && (ll - want).abs() < 1e-7 * want.abs(),
        "{ll} vs {want}"
    );
    let d = model.decode(&frames).unwrap();
    assert!(d.log_score.is_finite() && d.log_score <= ll);
    assert_eq!(d.labels.len(), frames.len());
}

#[test]
fn unreachable_best_state_falls_back_without_losing_the_frame() {
    // The first frame sits on the *middle* state, 1000 standard deviations from the first states that
    // are the only ones reachable at t = 0: a naive max-shift would underflow every reachable term.
    let topo = Topology::new(1, 3, vec![0.5, 0.5, 0.5], vec![1.0], SequenceEnd::Free).unwrap();
    let em = headgesture::hmm::GaussianEmissions::new(
        vec![vec![0.0], vec![100.0], vec![200.0]],
        vec![vec![0.01], vec![0.01], vec![0.01]],
    )
    .unwrap();
    let model = ParallelGaussianHmm::new(topo, em).unwrap();
    let frames = vec![[100.0], [100.0], [150.0], [200.0]];
    let ll = model.log_likelihood(&[&frames]).unwrap();
    let want = reference::forward_log_likelihood(model.topology(), frames.len(), |t, s| {
        model.emissions().log_density(s, &frames[t])
    });
    // Single-precision densities: ~1e-7 relative on terms of 10^5 nats.
    assert!((ll - want).abs() < 1e-7 * want.abs(), "{ll} vs {want}");
    let mut trainer = Trainer::new(model, &[&frames]).unwrap();
    assert!(trainer.em_step().is_ok());
}

#[test]
fn a_recording_that_stops_mid_pattern_is_handled_in_log_space() {
    // Completing a branch after the last frames costs thousands of nats: far below what the scaled
    // recursions can represent; the log-space fallback must give the exact answer.
    let topo = Topology::new(2, 3, vec![0.5; 6], vec![0.5, 0.5], SequenceEnd::Complete).unwrap();
    let em = headgesture::hmm::GaussianEmissions::new(
        vec![
            vec![0.0],
            vec![50.0],
            vec![100.0],
            vec![0.0],
            vec![-50.0],
            vec![-100.0],
        ],
        vec![vec![1.0]; 6],
    )
    .unwrap();
    let model = ParallelGaussianHmm::new(topo, em).unwrap();
    // A long ordinary stretch first, so that only a tail window is redone in log space.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut frames: Vec<[f64; 1]> = model
        .sample(150, &mut rng)
        .unwrap()
        .observations
        .iter()
        .map(|f| [f[0]])
        .collect();
    assert!(frames.len() > 600);
    frames.extend([[0.1], [49.0], [51.0], [99.0], [0.2], [-50.0], [-101.0]]);
    frames.extend([[0.3], [-0.2], [0.1], [0.0]]);
    let want = reference::forward_log_likelihood(model.topology(), frames.len(), |t, s| {
        model.emissions().log_density(s, &frames[t])
    });
    // Single-precision densities: ~1e-8 relative on terms of thousands of nats.
    let ll = model.log_likelihood(&[&frames]).unwrap();
    assert!((ll - want).abs() < 1e-7 * want.abs(), "{ll} vs {want}");
    let gamma = model.posteriors(&frames).unwrap();
    for row in &gamma {
        assert!((row.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }
    // The last frame must be in a last state; on the tail alone the posteriors sit on the Viterbi path.
    let last = gamma.last().unwrap();
    assert!((last[2] + last[5] - 1.0).abs() < 1e-9);
    let short = &frames[frames.len() - 11..];
    let g_short = model.posteriors(short).unwrap();
    let d_short = model.decode(short).unwrap();
    for (k, row) in g_short.iter().enumerate() {
        let s = model.topology().index(d_short.states[k]);
        assert!(row[s] > 0.99, "frame {k}");
    }
    let d = model.decode(&frames).unwrap();
    assert_eq!(d.states.last().unwrap().state, 2);
    let mut trainer = Trainer::new(model, &[&frames]).unwrap();
    let before = trainer.em_step().unwrap();
    assert!((before - want).abs() < 1e-7 * want.abs());
    assert!(trainer.log_likelihood().unwrap() >= before);
}
