//! Shared fixture of the analysis, synthesis and evaluation tests: a small synthetic speaker (4 stories
//! of 30 s, seed 1, planted 5 gesture / 5 prosody / 6 joint patterns, no video; the last story is the
//! test split), generated once per test binary into a temporary folder, and its analysis with narrow
//! sweeps (few M values, 2 restarts) so that the tests stay quick.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use headgesture::analysis::{
    AnalysisModel, AnalysisParams, Choices, CorpusData, MRange, analyze_data, load_corpus_data,
};
use headgesture::corpus::Corpus;
use headgesture::corpus::synthetic::{self, SynthParams};
use headgesture::progress::Control;

pub struct Fixture {
    _dir: tempfile::TempDir,
    pub manifest: PathBuf,
    pub corpus: Corpus,
    pub data: CorpusData,
    pub model: AnalysisModel,
}

/// The narrow sweeps of the fixture.
pub fn params() -> AnalysisParams {
    AnalysisParams {
        gesture_range: MRange::new(4, 6),
        prosody_range: MRange::new(4, 5),
        joint_range: MRange::new(5, 7),
        restarts: 2,
        eps_n_trials: 2,
        ..AnalysisParams::default()
    }
}

/// Writes a synthetic corpus (no video) into `dir`; returns its manifest.
pub fn write_corpus(dir: &Path, stories: usize, seconds: f64) -> PathBuf {
    let p = SynthParams {
        stories,
        story_seconds: seconds,
        video: false,
        ..SynthParams::default()
    };
    let report = synthetic::synthesize(dir, &p, Control::none()).expect("synthesise the corpus");
    report.manifest
}

pub fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temp dir");
        let manifest = write_corpus(dir.path(), 4, 30.0);
        let corpus = Corpus::load(&manifest).expect("load the corpus");
        let params = params();
        let data = load_corpus_data(&corpus, &params.prosody, &Control::none()).expect("load");
        let model =
            analyze_data(&data, &params, Choices::default(), &Control::none()).expect("analyse");
        Fixture {
            _dir: dir,
            manifest,
            corpus,
            data,
            model,
        }
    })
}

/// A folder of the shared data, or None (with the reason printed) when it is absent.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(rel);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("SKIP: {} is absent", p.display());
        None
    }
}
