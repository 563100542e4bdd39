//! Table 1 against the truth on speakers whose speech says more about the head: synthetic speakers
//! whose joint patterns are always spoken with their primary prosody pattern (`coupling = 1`; two of
//! the six joint patterns still share a primary, so the prosody does not name the gesture), analysed
//! at the planted counts. On such a speaker the whole chain of §3–§4 (Λp labels → Γp Viterbi →
//! eq. 19 → Λg generation → smoothing) must come closer to the original motion than every baseline of
//! the evaluation: the IOHMM, random segments and a still head. On the default speaker (coupling 0.7)
//! no labeller can: the planted process itself caps the agreement of any per-frame prosody → gesture
//! map at 38–53 % (`tools/planted_bayes.py`), below what it takes to beat a still head on ε_m and ε_e,
//! and this test fails there (mean ε_m: Γgp 1.637 against the IOHMM's 1.613).
//!
//! Three seeds (the first three, 4 × 60 s each, no video), 20 trials each. ε_n is checked per seed;
//! ε_m, ε_e and the label agreement as means over the seeds, since a single seed's EM optimum can land
//! close to a baseline. Measured with these settings over seeds 1–6 (release build, `corpus synth
//! --coupling 1 --story-seconds 60`, `analyze --gesture-range 5..5 --prosody-range 5..5 --joint-range
//! 6..6`, `evaluate --trials 20 --speech-stats model`, the pooled statistics this test's stories are read
//! with): Γgp's ε_n is below every baseline's on every seed by at least 0.12;
//! it beats the mean pose on ε_e on 5 of 6 seeds and the IOHMM on 5 of 6, and their means over the
//! six seeds by 7 % and 15 %.

use headgesture::analysis::evaluate::{EvaluateParams, Evaluation, evaluate};
use headgesture::analysis::{AnalysisParams, Choices, MRange, analyze_data, load_corpus_data};
use headgesture::corpus::synthetic::{self, SynthParams};
use headgesture::corpus::{Corpus, Split};
use headgesture::progress::Control;

fn coupled_table(seed: u64) -> Evaluation {
    let dir = tempfile::tempdir().expect("temp dir");
    let p = SynthParams {
        stories: 4,
        story_seconds: 60.0,
        seed,
        video: false,
        coupling: 1.0,
        ..SynthParams::default()
    };
    let report = synthetic::synthesize(dir.path(), &p, Control::none()).expect("synthesise");
    let corpus = Corpus::load(&report.manifest).expect("load the corpus");
    // The planted counts: 5 gesture, 5 prosody and 6 joint patterns.
    let params = AnalysisParams {
        gesture_range: MRange::new(5, 5),
        prosody_range: MRange::new(5, 5),
        joint_range: MRange::new(6, 6),
        ..AnalysisParams::default()
    };
    let data = load_corpus_data(&corpus, &params.prosody, &Control::none()).expect("load");
    let model =
        analyze_data(&data, &params, Choices::default(), &Control::none()).expect("analyse");
    assert_eq!(model.pattern_counts(), [5, 5, 6]);
    let test: Vec<_> = data.split(Split::Test).cloned().collect();
    let ev = EvaluateParams {
        trials: 20,
        oracle_keep: Vec::new(),
        ..EvaluateParams::default()
    };
    evaluate(&model, &test, Split::Test, &ev, &Control::none()).expect("evaluate")
}

#[test]
fn gamma_gp_beats_every_baseline_on_a_fully_coupled_speaker() {
    let tables: Vec<Evaluation> = (1..=3).map(coupled_table).collect();
    for (seed, t) in (1..).zip(&tables) {
        let g = t.gamma_gp.eps_n[0];
        for (name, other) in [
            ("IOHMM", &t.iohmm),
            ("random segments", &t.random_segments),
            ("mean pose", &t.mean_pose),
        ] {
            assert!(
                g < other.eps_n[0],
                "seed {seed}: Γgp ε_n {g:.3} against {name} {:.3}",
                other.eps_n[0]
            );
        }
    }
    let mean =
        |f: &dyn Fn(&Evaluation) -> f64| tables.iter().map(f).sum::<f64>() / tables.len() as f64;
    let gm = mean(&|t| t.gamma_gp.eps_m[0]);
    let ge = mean(&|t| t.gamma_gp.eps_e[0]);
    for (name, m, e) in [
        (
            "IOHMM",
            mean(&|t| t.iohmm.eps_m[0]),
            mean(&|t| t.iohmm.eps_e[0]),
        ),
        (
            "random segments",
            mean(&|t| t.random_segments.eps_m[0]),
            mean(&|t| t.random_segments.eps_e[0]),
        ),
        (
            "mean pose",
            mean(&|t| t.mean_pose.eps_m[0]),
            mean(&|t| t.mean_pose.eps_e[0]),
        ),
    ] {
        assert!(gm < m, "mean ε_m: Γgp {gm:.3} against {name} {m:.3}");
        assert!(ge < e, "mean ε_e: Γgp {ge:.2}° against {name} {e:.2}°");
    }
    // Γgp's predicted labels agree with the Λg labels of the test motion more often than the IOHMM's
    // and than always answering the most frequent pattern.
    let ga = mean(&|t| t.label_agreement.gamma_gp);
    let ia = mean(&|t| t.label_agreement.iohmm);
    let ma = mean(&|t| t.label_agreement.majority);
    assert!(
        ga > ia && ga > ma,
        "agreement Γgp {ga:.2}, IOHMM {ia:.2}, majority {ma:.2}"
    );
}
