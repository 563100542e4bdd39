//! The bridge from the workbench to the core's analysis API: the same calls, in the same order, as
//! `headgesture analyze`, `synthesize` and `evaluate` (`analysis::load_corpus_data` → `stage1_sweep` →
//! `stage1_choose` → `stage2_sweep` → `stage2_choose` → `AnalysisModel::assemble`; `synthesis::synthesize`;
//! `analysis::evaluate::evaluate_corpus`), each on a job thread with progress and cancel, and the
//! conversion of their results into the panel-side types of [`super::analysis`] (§3.1 Figs. 6–9, §3.2
//! Figs. 10–11, §4, Table 1).
//!
//! **What reaches the analysis.** The workspace's corpus manifest, with two workspace overrides: the
//! per-story train/test split, and, for video stories, the angle CSV the Tracking panel wrote (or the
//! synthetic speaker's true angles) in place of the video. Every parameter comes from the workspace.
//!
//! **When it runs.** [`tick`] runs every frame and starts at most what is due: Stage I once every story
//! has angles and a prosody stream; a re-choice ("choose M and retrain") when the analyst picked another
//! M; Stage II once Stage I is current; Stage II's re-choice; then one synthesis from the workspace's
//! speech file, so that the Synthesis panel is filled too. Each result carries the inputs it was made
//! from (a token); a stage whose token differs from the current inputs is stale and is redone. A stage
//! is started once per token, so a failed or cancelled stage waits for [`rerun`] (the Run analysis
//! button) instead of restarting forever.
//!
//! **The saved model.** When Stage II finishes, the model is saved atomically as [`model_file`] next to
//! the workspace (the `headgesture analyze` format, which `synthesize --model` reads): first as the
//! scratch file beside it ([`scratch_model_file`], recorded in the open document only), moved into place
//! on the UI thread once its inputs are those of the workspace as saved (at once, or by Save), and
//! recorded in the workspace file with a fingerprint of its inputs (corpus manifest, per-story splits, every analysis
//! parameter and chosen M, and the length and hash of every speech and angle file read), which the
//! model file also carries. It names no path, so a "Save as" into another folder keeps the model
//! current. The "Save as" copies the model file beside the new workspace file
//! ([`super::workspace::Workspace::save_as`]), so that the two workspaces do not share one. On open,
//! before any Stage I, a recorded model whose fingerprint matches (in the workspace
//! file and in the model file) is loaded and the panels are filled from it (the corpus data are loaded for decoding the test stories);
//! a stale, missing or unreadable model is named with the reason in the Patterns panel and the analysis
//! runs as usual. The model keeps every swept fit, so the sweeps are rebuilt from it and choosing another
//! M takes the sweep's own fit; only a model saved without them (older versions) runs the Stage I sweep
//! again.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context;

use crate::analysis::evaluate::{EvaluateParams, evaluate_corpus};
use crate::analysis::stage1::{StoryLabels, decode_story};
use crate::analysis::{
    self, AnalysisModel, AnalysisParams, CorpusData, MRange, PatternChoice, PatternTrajectory,
    Stage1, Stage1Sweep, Stage2Sweep, model::SweepSummary,
};
use crate::corpus::{AngleFormat, Corpus, Motion, Split};
use crate::hmm::Segment as HmmSegment;
use crate::time::{PROSODY_RATE_HZ, convert_index};

use super::analysis::{
    JointResult, MethodScores, Segment, StreamResult, Sweep, SweepRow, SynthesisResult, Trajectory,
};
use super::jobs::{Jobs, apply};
use super::workbench::State;
use super::workspace::{
    AnglesSource, Stream, WorkspaceFile, is_scratch_model_file, scratch_model_file,
};

/// Job keys.
pub const STAGE1: &str = "stage1";
pub const STAGE2: &str = "stage2";
pub const SYNTHESIS: &str = "synthesis";
pub const EVALUATE: &str = "evaluate";
pub const SAVED_MODEL: &str = "saved_model";

pub use super::workspace::{MODEL_FILE, model_file};

/// The core's intermediate results, kept so that a re-choice of M needs no new sweep.
#[derive(Default, Clone)]
pub struct EngineState {
    corpus: Option<Arc<Corpus>>,
    data: Option<Arc<CorpusData>>,
    params: Option<Arc<AnalysisParams>>,
    sweep1: Option<(String, Arc<Stage1Sweep>)>,
    stage1: Option<(String, Arc<Stage1>)>,
    sweep2: Option<(String, Arc<Stage2Sweep>)>,
    model: Option<(String, Arc<AnalysisModel>)>,
    /// The token each job key was last started for.
    started: BTreeMap<&'static str, String>,
    /// How many Stage I jobs (sweeps or re-choices) were started.
    stage1_starts: usize,
}

impl EngineState {
    pub(super) fn clear_from_stage2(&mut self) {
        self.sweep2 = None;
        self.model = None;
    }

    /// How many Stage I jobs (sweeps or re-choices) this workbench started.
    pub fn stage1_starts(&self) -> usize {
        self.stage1_starts
    }

    /// What in the loaded corpus analysed without error but deserves a look (silent speech, a still
    /// head): `CorpusData::warnings`.
    pub fn warnings(&self) -> &[String] {
        self.data.as_ref().map_or(&[], |d| d.warnings.as_slice())
    }

    /// The trained model (Stages I and II), when current.
    pub fn model(&self) -> Option<&Arc<AnalysisModel>> {
        self.model.as_ref().map(|(_, m)| m)
    }
}

/// The analysis settings of a workspace (the CLI's defaults where the workspace has no field).
pub fn analysis_params(f: &WorkspaceFile) -> AnalysisParams {
    let p = &f.params;
    AnalysisParams {
        gesture_states: p.stage1.gesture_states,
        prosody_states: p.stage1.prosody_states,
        joint_states: p.stage2.states,
        gesture_range: MRange::new(p.stage1.m_min, p.stage1.m_max),
        prosody_range: MRange::new(
            p.stage1.prosody_m_min.unwrap_or(p.stage1.m_min),
            p.stage1.prosody_m_max.unwrap_or(p.stage1.m_max),
        ),
        joint_range: MRange::new(p.stage2.m_min, p.stage2.m_max),
        restarts: p.stage1.restarts,
        seed: p.stage1.seed,
        m_rule: p.stage1.m_rule,
        stream_weights: [p.stage2.kappa_gesture, p.stage2.kappa_prosody],
        prosody: p.prosody.clone(),
        // The speech normalisation only concerns new speech (Stage II scores its held-out ε_n on
        // features made with the model's statistics), and Stage II's synthesis trials draw their
        // seeds from the analysis seed: neither is an analysis input.
        synthesis: crate::synthesis::SynthesisParams {
            speech_stats: Default::default(),
            seed: Default::default(),
            ..synthesis_params(f)
        },
        ..AnalysisParams::default()
    }
}

/// The synthesis settings of a workspace.
pub fn synthesis_params(f: &WorkspaceFile) -> crate::synthesis::SynthesisParams {
    let s = &f.params.synthesis;
    crate::synthesis::SynthesisParams {
        seed: s.seed,
        overlap_frames: s.overlap_frames,
        median_width: s.median_frames,
        gaussian_width: s.gaussian_frames,
        label_decoding: s.label_decoding,
        speech_stats: s.speech_stats,
        ..Default::default()
    }
}

fn choice(m: Option<usize>) -> PatternChoice {
    m.map_or(PatternChoice::Auto, PatternChoice::Fixed)
}

/// The tokens of the current inputs: Stage I's sweep, Stage I's choice, Stage II's choice; and the
/// fingerprint of a trained model's inputs as stored in the workspace (stable across launches).
struct Tokens {
    sweep1: String,
    choose1: String,
    choose2: String,
    fingerprint: String,
}

/// The saved form of a fingerprint ([`crate::fsutil::fnv1a64`]).
fn fnv1a_hex(text: &str) -> String {
    format!("fnv1a64:{:016x}", crate::fsutil::fnv1a64(text.as_bytes()))
}

/// The settings only Stage II reads: Γgp's own and the synthesis settings (for its held-out ε_n). They are
/// inputs of the Stage I choice, whose job hands the parameters on to Stage II, not of the Stage I sweep.
/// [`stage2_key`] lists the same fields.
fn set_stage2_settings(into: &mut AnalysisParams, from: &AnalysisParams) {
    into.synthesis = from.synthesis.clone();
    into.stream_weights = from.stream_weights;
    into.joint_states = from.joint_states;
    into.joint_range = from.joint_range;
    into.eps_n_trials = from.eps_n_trials;
}

/// The fields of [`set_stage2_settings`], serialised for the tokens.
fn stage2_key(p: &AnalysisParams) -> String {
    serde_json::to_string(&(
        &p.synthesis,
        p.stream_weights,
        p.joint_states,
        p.joint_range,
        p.eps_n_trials,
    ))
    .unwrap_or_default()
}

fn tokens(state: &State) -> Tokens {
    tokens_of(state, &state.ws.file)
}

/// The fingerprint the analysis inputs of the workspace *as saved* have, when its corpus is the one
/// loaded (the corpus is fingerprinted by the loaded manifest); None otherwise.
fn saved_fingerprint(state: &State) -> Option<String> {
    let saved = state.ws.saved_file()?;
    (saved.corpus == state.ws.file.corpus).then(|| tokens_of(state, saved).fingerprint)
}

/// [`tokens`] of the document `f` (the open one, or the saved one) with the loaded corpus.
fn tokens_of(state: &State, f: &WorkspaceFile) -> Tokens {
    let mut params = analysis_params(f);
    let synth = stage2_key(&params);
    set_stage2_settings(&mut params, &AnalysisParams::default());
    // The M rule only reads the sweep's curves: an input of the Stage I choice, not of the sweep.
    let m_rule = std::mem::take(&mut params.m_rule);
    // The inputs by what they are, never by a path: a "Save as" into another folder rewrites every
    // path the workspace stores (relative to itself) and changes no input, so its model stays current.
    // The workspace's tracked angles, by their source and lost frames; their files, like every speech
    // and angle file, by the stamps the session took when it read them.
    let tracked: BTreeMap<&str, (&AnglesSource, &[usize])> = f
        .tracked
        .iter()
        .map(|(id, t)| (id.as_str(), (&t.source, t.lost_frames.as_slice())))
        .collect();
    let stamps: Vec<(&str, &[String])> = state
        .session
        .stories
        .iter()
        .map(|s| (s.id.as_str(), s.stamps.as_slice()))
        .collect();
    let inputs1 = format!(
        "{}|{:?}|{tracked:?}|{stamps:?}",
        serde_json::to_string(&params).unwrap_or_default(),
        f.params.splits,
    );
    let s1 = &f.params.stage1;
    let inputs2 = format!(
        "{inputs1}|{:?}|{:?}|{m_rule:?}|{synth}",
        choice(s1.gesture_m),
        choice(s1.prosody_m)
    );
    let inputs3 = format!("{inputs2}|{:?}", choice(f.params.stage2.joint_m));
    let splits: BTreeMap<&str, Split> = state
        .session
        .stories
        .iter()
        .map(|s| (s.id.as_str(), state.session.split_of(f, &s.id)))
        .collect();
    // The corpus by its manifest (the stories, their splits and files), not by where it is.
    let corpus = serde_json::to_string(&state.session.manifest).unwrap_or_default();
    let fingerprint = fnv1a_hex(&format!("{corpus}|{splits:?}|{inputs3}"));
    let generation = state.session.generation;
    Tokens {
        sweep1: format!("{generation}|{inputs1}"),
        choose1: format!("{generation}|{inputs2}"),
        choose2: format!("{generation}|{inputs3}"),
        fingerprint,
    }
}

/// Why the analysis cannot start yet, if it cannot.
fn not_ready(state: &State) -> Option<String> {
    let s = &state.session;
    if s.corpus_path.is_none() || s.stories.is_empty() {
        return Some("The workspace has no corpus yet (Import panel).".into());
    }
    if let Some(st) = s.stories.iter().find(|st| st.angles.is_none()) {
        return Some(format!(
            "Waiting for the head angles of story `{}` ({}).",
            st.id,
            st.angles_note.as_deref().unwrap_or("Tracking panel")
        ));
    }
    if let Some(st) = s.stories.iter().find(|st| st.prosody.is_none()) {
        return Some(format!("Waiting for the prosody of story `{}`.", st.id));
    }
    if !s
        .stories
        .iter()
        .any(|st| s.split_of(&state.ws.file, &st.id) == Split::Train)
    {
        return Some("No story is in the train split (Import panel).".into());
    }
    None
}

/// Forgets which stages were started, so that failed or cancelled ones run again.
pub fn rerun(state: &mut State) {
    state.analysis.engine.started.clear();
    state.analysis.unavailable = None;
}

/// Starts whatever analysis is due (see the module docs). Called once per frame.
pub fn tick(state: &mut State, jobs: &mut Jobs<State>) {
    if let Some(why) = not_ready(state) {
        state.analysis.unavailable = Some(why);
        return;
    }
    if jobs.is_busy(STAGE1) || jobs.is_busy(STAGE2) || jobs.is_busy(SAVED_MODEL) {
        return;
    }
    let t = tokens(state);
    let e = &state.analysis.engine;
    if e.model.is_none()
        && e.sweep1.is_none()
        && e.started.get(SAVED_MODEL).map(String::as_str) != Some(t.choose2.as_str())
    {
        state
            .analysis
            .engine
            .started
            .insert(SAVED_MODEL, t.choose2.clone());
        if open_saved_model(state, jobs, &t) {
            return;
        }
    }
    let e = &state.analysis.engine;
    let fresh =
        |key: &'static str, token: &str| e.started.get(key).map(String::as_str) != Some(token);
    let model_current = token_of(&e.model) == Some(t.choose2.as_str());
    if model_current {
        start_first_synthesis(state, jobs, &t);
    } else if token_of(&e.sweep1) != Some(t.sweep1.as_str()) {
        if fresh(STAGE1, &t.sweep1) {
            start_stage1(state, jobs, &t);
        }
    } else if token_of(&e.stage1) != Some(t.choose1.as_str()) {
        if fresh(STAGE1, &t.choose1) {
            start_choose1(state, jobs, &t);
        }
    } else if token_of(&e.sweep2) != Some(t.choose1.as_str()) {
        if fresh(STAGE2, &t.choose1) {
            start_stage2(state, jobs, &t);
        }
    } else if fresh(STAGE2, &t.choose2) {
        start_choose2(state, jobs, &t);
    }
}

/// The workspace's speech file, synthesized once per model, so the Synthesis panel is filled.
fn start_first_synthesis(state: &mut State, jobs: &mut Jobs<State>, t: &Tokens) {
    let fresh = state.analysis.engine.started.get(SYNTHESIS) != Some(&t.choose2);
    if state.analysis.synthesis.is_none()
        && !jobs.is_busy(SYNTHESIS)
        && fresh
        && let Some(wav) = state.ws.file.synthesis_wav.as_deref()
    {
        let wav = state.ws.resolve(wav);
        state
            .analysis
            .engine
            .started
            .insert(SYNTHESIS, t.choose2.clone());
        synthesize(state, jobs, &wav);
    }
}

/// Opens the workspace's saved model when it matches the current inputs: loads it here (a JSON parse)
/// and starts a job that loads the corpus data and fills the panels from it, with no Stage I or II.
/// Returns false, with the reason in [`super::analysis::AnalysisState::model_note`], when there is no
/// usable model (then the analysis runs as usual).
fn open_saved_model(state: &mut State, jobs: &mut Jobs<State>, t: &Tokens) -> bool {
    let Some(path) = state.ws.recorded_model() else {
        return false;
    };
    // As the messages name it: a copy may name the original's file as `…/copy/../orig/models/…`.
    let shown = crate::fsutil::absolute_path(&path);
    let models = &state.ws.file.models;
    if models.fingerprint.as_deref() != Some(t.fingerprint.as_str()) {
        state.analysis.model_note = Some(format!(
            "The saved model {} was trained from other inputs (the corpus, a speech or angle \
             file, a split or a parameter has changed, or an older version saved the workspace); \
             running the analysis again.",
            shown.display()
        ));
        return false;
    }
    let model = match AnalysisModel::load(&path) {
        Ok(m) => m,
        Err(e) => {
            // The new model will be saved under this name: an unreadable file (damaged, or from a
            // newer build) is first moved aside, not written over.
            // Only the file this workspace's next model is saved as (not another workspace's model
            // that a "Save as" left recorded, nor anything beside a protected workspace).
            let replaced = model_dir(state).is_some_and(|(d, r)| d.join(r) == path);
            let kept = if replaced && path.is_file() {
                crate::fsutil::move_aside_unreadable(&path)
                    .map(|aside| format!(" It was moved to {}.", aside.display()))
                    .unwrap_or_default()
            } else {
                String::new()
            };
            state.analysis.model_note = Some(format!(
                "The saved model {} could not be loaded ({e}); running the analysis again.{kept}",
                shown.display()
            ));
            return false;
        }
    };
    // The workspace file names the model's path, and another workspace (one that a "Save as" of an
    // older build, or one that could not copy the model, left naming this file) or `headgesture
    // analyze --out` may have written another model there since.
    if model.inputs_fingerprint.as_deref() != Some(t.fingerprint.as_str()) {
        state.analysis.model_note = Some(format!(
            "The saved model {} is not the one this workspace recorded (another training has \
             written it since); running the analysis again.",
            shown.display()
        ));
        return false;
    }
    let Some(view) = CorpusView::of(state) else {
        return false;
    };
    let params = analysis_params(&state.ws.file);
    // The fingerprint names the inputs the workspace recorded; the file itself must also have been
    // trained with these parameters (it may have been replaced, e.g. by `headgesture analyze --out`).
    // The pooled prosody statistics are filled in by the analysis, so they are not compared.
    let same_params = {
        let (mut a, mut b) = (model.params.clone(), params.clone());
        a.prosody.fixed_stats = None;
        b.prosody.fixed_stats = None;
        a == b
    };
    if !same_params {
        state.analysis.model_note = Some(format!(
            "The saved model {} was trained with other parameters than this workspace's; running the \
             analysis again.",
            shown.display()
        ));
        return false;
    }
    let key = t.choose2.clone();
    let (k_sweep1, k_choose1) = (t.sweep1.clone(), t.choose1.clone());
    jobs.spawn(SAVED_MODEL, "Loading the saved model", move |ctl| {
        let filled = (|| -> anyhow::Result<_> {
            let corpus = view.load()?;
            let data = analysis::load_corpus_data(&corpus, &params.prosody, &ctl)?;
            let s1 = Stage1 {
                gesture: model.gesture.chosen.clone(),
                prosody: model.prosody.chosen.clone(),
                labels: model.labels.clone(),
                gesture_patterns: model.gesture.patterns.clone(),
                prosody_patterns: model.prosody.patterns.clone(),
            };
            let (g, p) = stream_results(&data, [&model.gesture.sweep, &model.prosody.sweep], &s1)?;
            let joint = joint_result(&data, &model)?;
            // The sweeps as they were, when the model kept every swept fit: choosing another M then
            // needs no new sweep, and gives what the sweep gave.
            let sweeps = (!model.gesture.swept.is_empty()
                && !model.prosody.swept.is_empty()
                && !model.joint.swept.is_empty())
            .then(|| {
                let sweep1 = Stage1Sweep {
                    gesture: analysis::StreamSweep::from_saved(
                        analysis::Stream::Gesture,
                        model.gesture.sweep.clone(),
                        model.gesture.swept.clone(),
                    ),
                    prosody: analysis::StreamSweep::from_saved(
                        analysis::Stream::Prosody,
                        model.prosody.sweep.clone(),
                        model.prosody.swept.clone(),
                    ),
                };
                let sweep2 = Stage2Sweep::from_saved(
                    model.joint.sweep.clone(),
                    model.joint.eps_n_data.clone(),
                    s1.gesture.m,
                    model.joint.swept.clone(),
                );
                (Arc::new(sweep1), Arc::new(s1), Arc::new(sweep2))
            });
            Ok((corpus, data, g, p, joint, sweeps))
        })();
        Ok(apply(move |s: &mut State| {
            match filled {
                Ok((corpus, data, g, p, joint, sweeps)) => {
                    let e = &mut s.analysis.engine;
                    if let Some((sweep1, s1, sweep2)) = sweeps {
                        e.sweep1 = Some((k_sweep1, sweep1));
                        e.stage1 = Some((k_choose1.clone(), s1));
                        e.sweep2 = Some((k_choose1, sweep2));
                    }
                    e.corpus = Some(Arc::new(corpus));
                    e.data = Some(Arc::new(data));
                    e.params = Some(Arc::new(params));
                    e.model = Some((key, Arc::new(model)));
                    s.analysis.gesture = Some(g);
                    s.analysis.prosody = Some(p);
                    s.analysis.joint = Some(joint);
                    s.analysis.unavailable = None;
                    s.analysis.model_note = None;
                    s.messages
                        .push(format!("loaded the trained model {}", shown.display()));
                }
                Err(e) => {
                    s.analysis.model_note = Some(format!(
                        "The saved model {} does not fit the corpus ({e:#}); running the analysis \
                         again.",
                        shown.display()
                    ));
                }
            }
            Ok(())
        }))
    });
    true
}

/// Saves a freshly trained model at `target` (a [`training_target`]: the workspace's scratch file) and
/// records it with the
/// fingerprint of its inputs, so that reopening the workspace reloads it instead of re-running.
/// Returns what to apply on the UI thread; a failed save or record is an error for the error list
/// (the model stays in use).
fn save_trained(
    model: &mut AnalysisModel,
    target: Option<(std::path::PathBuf, String)>,
    fingerprint: String,
) -> impl FnOnce(&mut State) -> anyhow::Result<()> + Send + 'static {
    model.inputs_fingerprint = Some(fingerprint.clone());
    // The scratch file is this workspace's own and holds no model anyone recorded: what is at the
    // model file is set aside, if need be, when the scratch model moves there
    // (`Workspace::promote_scratch`).
    let saved = target.map(|(dir, rel)| {
        let path = dir.join(&rel);
        model
            .save(&path)
            .map(|()| (dir, rel))
            .map_err(|e| e.to_string())
    });
    move |s: &mut State| record_saved(s, saved, fingerprint)
}

/// Records a model that [`save_trained`] saved (or reports why it was not saved).
fn record_saved(
    s: &mut State,
    saved: Option<Result<(std::path::PathBuf, String), String>>,
    fingerprint: String,
) -> anyhow::Result<()> {
    match saved {
        // The workspace was saved elsewhere ("Save as") while the model trained. The fingerprint
        // names no path, so while the inputs are still those the model was trained from, it goes
        // with the workspace as a "Save as" takes a model along: copied to the moved file's own
        // model file and recorded there (or, when it cannot be copied, recorded where it was
        // saved, as seen from the workspace's new folder).
        Some(Ok(at)) if !is_home(s, &at) => {
            let file = at.0.join(&at.1);
            if model_dir(s).is_some() && tokens(s).fingerprint == fingerprint {
                let why = s.ws.take_model_along(&file, &fingerprint).map_err(|e| {
                    anyhow::anyhow!("the model is in use, but could not be recorded: {e}")
                })?;
                if let Some(why) = why {
                    s.messages.push(format!(
                        "the moved workspace names the trained model {}: {why}",
                        file.display()
                    ));
                }
                return Ok(());
            }
            s.messages.push(format!(
                "the trained model was saved as {}, but the workspace has moved or changed since: \
                 not recorded (Run analysis saves it beside the workspace)",
                file.display()
            ));
            Ok(())
        }
        Some(Ok((_, rel))) => {
            s.ws.record_model(&rel, &fingerprint).map_err(|e| {
                anyhow::anyhow!("the model is in use, but could not be recorded: {e}")
            })?;
            promote_if_saved(s).map_err(|e| {
                anyhow::anyhow!("the model is in use, but could not be moved into place: {e}")
            })
        }
        Some(Err(e)) => Err(anyhow::anyhow!(
            "the model is in use, but could not be saved: {e}"
        )),
        None => Ok(()),
    }
}

/// The folder a trained model is saved in and its name there ([`model_file`]): the workspace's, once
/// it has a file (and not while that file is one that could not be opened: its folder's model may be
/// the good one).
fn model_dir(state: &State) -> Option<(std::path::PathBuf, String)> {
    let path = state.ws.path.as_deref()?;
    state
        .ws
        .protected()
        .is_none()
        .then(|| (state.ws.dir(), model_file(path)))
}

/// Where a training (or an export) saves its model: always the scratch file beside the workspace's
/// model file ([`scratch_model_file`]), written on the job's thread. Only the UI thread moves it
/// onto the model file ([`promote_if_saved`], and Save: [`prepare_save`]), and only when its inputs
/// are those of the workspace as saved. So the model the saved file records, trained from the saved
/// settings, is never replaced by one trained from edits that may never be saved: after "Don't
/// save", opening the workspace again reuses it instead of running the analysis again.
fn training_target(state: &State) -> Option<(std::path::PathBuf, String)> {
    let (dir, rel) = model_dir(state)?;
    let scratch = scratch_model_file(&rel);
    Some((dir, scratch))
}

/// Before Save: a scratch model the document records goes into place when its fingerprint is that
/// of the inputs being saved; otherwise it is not what the saved file may name, and the saved
/// file's own record stays (found stale on open, if it is). Notes go to the status bar.
pub fn prepare_save(s: &mut State) -> anyhow::Result<()> {
    let Some((path, fp)) = recorded_scratch(s) else {
        return Ok(());
    };
    if tokens(s).fingerprint == fp {
        s.ws.promote_scratch(&path)?;
    } else {
        s.ws.keep_saved_record();
    }
    let notes = s.ws.take_notes();
    s.messages.extend(notes);
    Ok(())
}

/// A scratch model the document records goes into place, and into the saved file, as soon as its
/// inputs are those of the saved workspace (a training from unsaved edits that finished after they
/// were saved, or after they were undone): "Don't save" must not drop it then.
fn promote_if_saved(s: &mut State) -> anyhow::Result<()> {
    let Some((path, fp)) = recorded_scratch(s) else {
        return Ok(());
    };
    if saved_fingerprint(s).as_deref() != Some(fp.as_str()) {
        return Ok(());
    }
    s.ws.promote_scratch(&path)?;
    let notes = s.ws.take_notes();
    s.messages.extend(notes);
    if let Some(rel) = s.ws.file.models.analysis.clone() {
        s.ws.record_model(&rel, &fp)?;
    }
    Ok(())
}

/// The workspace file and the fingerprint of the scratch model the open document records, when it
/// records one and the workspace may be written ([`prepare_save`], [`promote_if_saved`]).
fn recorded_scratch(s: &State) -> Option<(std::path::PathBuf, String)> {
    let path = s.ws.path.clone()?;
    let fp = s.ws.file.models.fingerprint.clone()?;
    let recorded = s.ws.file.models.analysis.as_deref().unwrap_or_default();
    (is_scratch_model_file(recorded) && s.ws.protected().is_none()).then_some((path, fp))
}

/// Whether a model saved at `at` (a [`training_target`]) is still this workspace's: its model file or
/// scratch file, in its folder.
fn is_home(state: &State, at: &(std::path::PathBuf, String)) -> bool {
    model_dir(state)
        .is_some_and(|(d, r)| d == at.0 && (r == at.1 || scratch_model_file(&r) == at.1))
}

fn token_of<T>(slot: &Option<(String, T)>) -> Option<&str> {
    slot.as_ref().map(|(k, _)| k.as_str())
}

/// The workspace's view of its corpus: which stories, their splits, and the angle files in use for
/// video stories. Built on the UI thread; [`CorpusView::load`] (which checks the manifest) runs on a job.
pub struct CorpusView {
    pub manifest: std::path::PathBuf,
    pub splits: BTreeMap<String, Split>,
    pub angles: BTreeMap<String, std::path::PathBuf>,
}

impl CorpusView {
    pub fn of(state: &State) -> Option<Self> {
        let f = &state.ws.file;
        Some(Self {
            manifest: state.session.corpus_path.clone()?,
            splits: state
                .session
                .stories
                .iter()
                .map(|s| (s.id.clone(), state.session.split_of(f, &s.id)))
                .collect(),
            angles: f
                .tracked
                .iter()
                .map(|(id, t)| (id.clone(), state.ws.resolve(&t.path)))
                .collect(),
        })
    }

    /// The corpus with the workspace's splits and angle files; stories the workbench left out (the
    /// check found problems with them) are left out here too.
    pub fn load(&self) -> anyhow::Result<Corpus> {
        let mut corpus = Corpus::load(&self.manifest)
            .with_context(|| format!("loading the corpus {}", self.manifest.display()))?;
        corpus
            .manifest
            .stories
            .retain(|s| self.splits.contains_key(&s.id));
        for story in &mut corpus.manifest.stories {
            if let Some(split) = self.splits.get(&story.id) {
                story.split = *split;
            }
            if !matches!(story.motion, Motion::Angles { .. })
                && let Some(path) = self.angles.get(&story.id)
            {
                story.motion = Motion::Angles {
                    path: path.display().to_string(),
                    format: AngleFormat::HeadGesture,
                    rate_hz: None,
                };
            }
        }
        Ok(corpus)
    }
}

fn start_stage1(state: &mut State, jobs: &mut Jobs<State>, t: &Tokens) {
    let Some(view) = CorpusView::of(state) else {
        return;
    };
    let params = analysis_params(&state.ws.file);
    let s1 = &state.ws.file.params.stage1;
    let (cg, cp) = (choice(s1.gesture_m), choice(s1.prosody_m));
    let (k_sweep, k_choose) = (t.sweep1.clone(), t.choose1.clone());
    state
        .analysis
        .engine
        .started
        .insert(STAGE1, k_sweep.clone());
    state.analysis.engine.stage1_starts += 1;
    state.analysis.clear_from_stage1();
    jobs.spawn(STAGE1, "Stage I sweeps (gesture, prosody)", move |ctl| {
        let corpus = view.load()?;
        let data = analysis::load_corpus_data(&corpus, &params.prosody, &ctl)?;
        let sweep = analysis::stage1_sweep(&data, &params, &ctl)?;
        let s1 = analysis::stage1_choose(&data, &sweep, cg, cp, &params, &ctl)?;
        let (g, p) = stream_results(&data, [&sweep.gesture.curve, &sweep.prosody.curve], &s1)?;
        let (corpus, data, params) = (Arc::new(corpus), Arc::new(data), Arc::new(params));
        let (sweep, s1) = (Arc::new(sweep), Arc::new(s1));
        Ok(apply(move |s: &mut State| {
            let e = &mut s.analysis.engine;
            e.corpus = Some(corpus);
            e.data = Some(data);
            e.params = Some(params);
            e.sweep1 = Some((k_sweep, sweep));
            e.stage1 = Some((k_choose, s1));
            s.analysis.gesture = Some(g);
            s.analysis.prosody = Some(p);
            s.analysis.unavailable = None;
            Ok(())
        }))
    });
}

fn start_choose1(state: &mut State, jobs: &mut Jobs<State>, t: &Tokens) {
    let e = &state.analysis.engine;
    let (Some(data), Some((_, sweep)), Some(params)) =
        (e.data.clone(), e.sweep1.clone(), e.params.clone())
    else {
        return;
    };
    let s1p = &state.ws.file.params.stage1;
    let (cg, cp) = (choice(s1p.gesture_m), choice(s1p.prosody_m));
    // The Stage II settings and the M rule may have changed since the sweep; the suggestions are
    // made again by the current rule (the sweep's own copy is replaced once this choice is applied).
    let mut params = (*params).clone();
    let current = analysis_params(&state.ws.file);
    set_stage2_settings(&mut params, &current);
    params.m_rule = current.m_rule;
    let sweep_key = e.sweep1.as_ref().map(|(k, _)| k.clone());
    let key = t.choose1.clone();
    state.analysis.engine.started.insert(STAGE1, key.clone());
    state.analysis.engine.stage1_starts += 1;
    jobs.spawn(STAGE1, "Stage I: retrain with the chosen M", move |ctl| {
        let mut resuggested = (*sweep).clone();
        resuggested.resuggest(params.m_rule);
        let sweep = Arc::new(resuggested);
        let s1 = analysis::stage1_choose(&data, &sweep, cg, cp, &params, &ctl)?;
        let (g, p) = stream_results(&data, [&sweep.gesture.curve, &sweep.prosody.curve], &s1)?;
        let (s1, params) = (Arc::new(s1), Arc::new(params));
        Ok(apply(move |s: &mut State| {
            s.analysis.clear_from_stage2();
            let e = &mut s.analysis.engine;
            if let Some((k, kept)) = e.sweep1.as_mut()
                && Some(&*k) == sweep_key.as_ref()
            {
                *kept = sweep;
            }
            e.stage1 = Some((key, s1));
            e.params = Some(params);
            s.analysis.gesture = Some(g);
            s.analysis.prosody = Some(p);
            Ok(())
        }))
    });
}

fn start_stage2(state: &mut State, jobs: &mut Jobs<State>, t: &Tokens) {
    let e = &state.analysis.engine;
    let (Some(data), Some((_, sweep1)), Some((_, s1)), Some(params)) = (
        e.data.clone(),
        e.sweep1.clone(),
        e.stage1.clone(),
        e.params.clone(),
    ) else {
        return;
    };
    let cj = choice(state.ws.file.params.stage2.joint_m);
    let (k_sweep, k_choose) = (t.choose1.clone(), t.choose2.clone());
    state
        .analysis
        .engine
        .started
        .insert(STAGE2, k_sweep.clone());
    let (dir, fingerprint) = (training_target(state), t.fingerprint.clone());
    jobs.spawn(STAGE2, "Stage II sweep (joint model)", move |ctl| {
        let sweep2 = analysis::stage2_sweep(&data, &s1, &params, &ctl)?;
        let s2 = analysis::stage2_choose(&s1, &sweep2, cj, &params, &ctl)?;
        let mut model = AnalysisModel::assemble(&data, &params, &sweep1, &s1, &sweep2, &s2)?;
        let joint = joint_result(&data, &model)?;
        // A cancelled (superseded) job saves nothing: its result would not be applied.
        ctl.check()?;
        let record = save_trained(&mut model, dir, fingerprint);
        let (sweep2, model) = (Arc::new(sweep2), Arc::new(model));
        Ok(apply(move |s: &mut State| {
            let recorded = record(s);
            let e = &mut s.analysis.engine;
            e.sweep2 = Some((k_sweep, sweep2));
            e.model = Some((k_choose, model));
            s.analysis.joint = Some(joint);
            // A failed save goes to the error list, after the model is in place.
            recorded
        }))
    });
}

fn start_choose2(state: &mut State, jobs: &mut Jobs<State>, t: &Tokens) {
    let e = &state.analysis.engine;
    let (Some(data), Some((_, sweep1)), Some((_, s1)), Some((_, sweep2)), Some(params)) = (
        e.data.clone(),
        e.sweep1.clone(),
        e.stage1.clone(),
        e.sweep2.clone(),
        e.params.clone(),
    ) else {
        return;
    };
    let cj = choice(state.ws.file.params.stage2.joint_m);
    let key = t.choose2.clone();
    state.analysis.engine.started.insert(STAGE2, key.clone());
    let (dir, fingerprint) = (training_target(state), t.fingerprint.clone());
    jobs.spawn(STAGE2, "Stage II: retrain with the chosen M", move |ctl| {
        let s2 = analysis::stage2_choose(&s1, &sweep2, cj, &params, &ctl)?;
        let mut model = AnalysisModel::assemble(&data, &params, &sweep1, &s1, &sweep2, &s2)?;
        let joint = joint_result(&data, &model)?;
        // A cancelled (superseded) job saves nothing: its result would not be applied.
        ctl.check()?;
        let record = save_trained(&mut model, dir, fingerprint);
        let model = Arc::new(model);
        Ok(apply(move |s: &mut State| {
            let recorded = record(s);
            s.analysis.synthesis = None;
            s.analysis.evaluation = None;
            s.analysis.engine.model = Some((key, model));
            s.analysis.joint = Some(joint);
            recorded
        }))
    });
}

/// Synthesis from a speech file with the current model (§4), as `headgesture synthesize`.
pub fn synthesize(state: &mut State, jobs: &mut Jobs<State>, wav: &Path) {
    let Some(model) = state.analysis.engine.model().cloned() else {
        jobs.report_error(
            "Synthesis",
            "Train Stages I and II first (Patterns, Joint model).",
        );
        return;
    };
    let params = synthesis_params(&state.ws.file);
    let wav = wav.to_path_buf();
    // The story whose speech this is, for the recorded angles.
    let story = state
        .session
        .stories
        .iter()
        .find(|s| same_file(&s.audio_path, &wav));
    let (story_id, original, known_audio) = match story {
        Some(s) => (
            Some(s.id.clone()),
            s.angles.as_ref().map(|a| Arc::new(a.angles.clone())),
            Some(s.audio.clone()),
        ),
        None => (None, None, None),
    };
    jobs.spawn(SYNTHESIS, "Synthesis", move |ctl| {
        let audio = match known_audio {
            Some(a) => a,
            // Its errors name the file.
            None => Arc::new(crate::audio::load_wav(&wav)?),
        };
        let s = crate::synthesis::synthesize(&model, &audio, &params, &ctl)?;
        let warnings: Vec<String> = s
            .warnings
            .iter()
            .map(|w| format!("⚠ {}: {w}", wav.display()))
            .collect();
        let result = SynthesisResult {
            story: story_id,
            wav,
            audio,
            synthesized: Arc::new(s.angles),
            original,
            seed: params.seed,
        };
        Ok(apply(move |st: &mut State| {
            st.analysis.synthesis = Some(result);
            st.messages.extend(warnings);
            Ok(())
        }))
    });
}

/// The same file: equal paths, or equal canonical paths.
pub fn same_file(a: &Path, b: &Path) -> bool {
    a == b
        || match (a.canonicalize(), b.canonicalize()) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        }
}

/// The current model with the workspace's pattern names (as `headgesture analyze` saves it, so that
/// `headgesture synthesize --model` and `export textgrid` read it), and one Praat TextGrid per training
/// story with the named gesture, prosody and joint tiers: the model file ([`model_file`]) and
/// `exports/<story>.TextGrid` next to the workspace file.
pub fn export(state: &mut State, jobs: &mut Jobs<State>) {
    let Some(model) = state.analysis.engine.model() else {
        jobs.report_error(
            "Export",
            "Train Stages I and II first (Patterns, Joint model).",
        );
        return;
    };
    let mut model = (**model).clone();
    let names = &state.ws.file.labels;
    let [mg, mp, mj] = model.pattern_counts();
    for (stream, ws_stream, m) in [
        (analysis::Stream::Gesture, Stream::Gesture, mg),
        (analysis::Stream::Prosody, Stream::Prosody, mp),
        (analysis::Stream::Joint, Stream::Joint, mj),
    ] {
        for k in 0..m {
            if let Err(e) = model.rename(stream, k, &names.name(ws_stream, k)) {
                jobs.report_error("Export", e.to_string());
                return;
            }
        }
    }
    let fingerprint = model.inputs_fingerprint.clone();
    // Saved where a training saves it, and moved into place the same way.
    let Some((dir, rel)) = training_target(state) else {
        jobs.report_error(
            "Export",
            match state.ws.protected() {
                Some(_) => {
                    "The workspace file could not be opened, so nothing is written beside it: \
                            use \"Save as…\" in the Workspace menu first."
                }
                None => "Save the workspace first: the model and TextGrids go next to it.",
            },
        );
        return;
    };
    // Kept: once the model is saved, a cancel (or a newer export) still records it and says so.
    jobs.spawn_keeping("export", "Saving the model and TextGrids", move |ctl| {
        let path = dir.join(&rel);
        model.save(&path)?;
        let ids: Vec<String> = model.labels.iter().map(|l| l.id.clone()).collect();
        let exports = dir.join("exports");
        // The model is saved: whatever happens to the TextGrids, it is recorded below and the note
        // of a file set aside is kept (a failure here is reported after both; a cancel is said in
        // the note).
        let mut written = 0;
        let grids = (|| -> anyhow::Result<()> {
            for (i, id) in ids.iter().enumerate() {
                ctl.report("TextGrids", i as u64, ids.len() as u64);
                ctl.check()?;
                let grid = model.story_textgrid(id)?;
                grid.write(&exports.join(format!("{id}.TextGrid")))?;
                written += 1;
            }
            Ok(())
        })();
        let n_grids = ids.len();
        Ok(apply(move |s: &mut State| {
            // The file is now the workspace's model (as a training saves it), while it is still
            // the workspace's own and current: recorded, and moved into place when its inputs are
            // those saved, so a later training or export replaces it instead of setting it aside.
            let before = s.messages.len();
            let mut unrecorded = None;
            if let Some(fp) = fingerprint
                && is_home(s, &(dir.clone(), rel.clone()))
                && tokens(s).fingerprint == fp
            {
                let recorded =
                    s.ws.record_model(&rel, &fp)
                        .map_err(anyhow::Error::from)
                        .and_then(|()| promote_if_saved(s));
                if let Err(e) = recorded {
                    unrecorded = Some(format!(
                        "the model was exported, but could not be recorded: {e:#}"
                    ));
                }
            }
            let notes: Vec<String> = s.messages.drain(before..).collect();
            let notes = if notes.is_empty() {
                String::new()
            } else {
                format!(" ({})", notes.join("; "))
            };
            // Where the model is now (moved into place, or still the scratch file).
            let shown =
                s.ws.recorded_model()
                    .filter(|p| p.is_file())
                    .unwrap_or_else(|| path.clone());
            let (message, failed) = match grids {
                Ok(()) => (
                    format!(
                        "saved {} and {n_grids} TextGrid(s) in {}{notes}",
                        shown.display(),
                        exports.display(),
                    ),
                    None,
                ),
                Err(e) => {
                    let cancelled = super::jobs::is_cancellation(&e);
                    (
                        format!(
                            "saved {}{notes}; {written} of {n_grids} TextGrid(s) written in {} \
                             before the export {}",
                            shown.display(),
                            exports.display(),
                            if cancelled { "was cancelled" } else { "failed" }
                        ),
                        (!cancelled).then_some(e),
                    )
                }
            };
            s.messages.push(message);
            if let Some(unrecorded) = unrecorded {
                return Err(match failed {
                    Some(f) => anyhow::anyhow!("{f:#}; {unrecorded}"),
                    None => anyhow::anyhow!(unrecorded),
                });
            }
            failed.map_or(Ok(()), Err)
        }))
    });
}

/// The first rows of the workbench's Table 1 are its methods (Γgp, the IOHMM, random segments, the
/// mean pose); the rows after them are yardsticks (the true labels, Γgp's and the IOHMM's expected motions,
/// the degraded true labels), which the panel does not mark as best.
pub const TABLE1_METHODS: usize = 4;

/// Table 1 on the test split, as `headgesture evaluate`.
pub fn evaluate(state: &mut State, jobs: &mut Jobs<State>) {
    let e = &state.analysis.engine;
    let (Some(model), Some(corpus)) = (e.model().cloned(), e.corpus.clone()) else {
        jobs.report_error(
            "Evaluation",
            "Train Stages I and II first (Patterns, Joint model).",
        );
        return;
    };
    let s = &state.ws.file.params.synthesis;
    let params = EvaluateParams {
        trials: s.trials.max(1),
        seed: s.seed,
        synthesis: synthesis_params(&state.ws.file),
        speech_stats: s.speech_stats,
        ..EvaluateParams::default()
    };
    jobs.spawn(
        EVALUATE,
        format!("Evaluation ({} trials)", params.trials),
        move |ctl| {
            let ev = evaluate_corpus(&model, &corpus, Split::Test, &params, &ctl)?;
            let row = |method: &str, m: &crate::analysis::evaluate::MethodScores| MethodScores {
                method: method.to_owned(),
                eps_n: m.eps_n,
                eps_m: m.eps_m,
                eps_e: m.eps_e,
            };
            let mut rows = vec![
                row(
                    &format!(
                        "Γgp (this model; labels agree on {:.0} % of frames; the most common \
                         training label's share: {:.0} %)",
                        100.0 * ev.label_agreement.gamma_gp,
                        100.0 * ev.label_agreement.majority
                    ),
                    &ev.gamma_gp,
                ),
                row(&format!("IOHMM ({} states)", ev.iohmm_states), &ev.iohmm),
                row("random segments", &ev.random_segments),
                row("mean pose", &ev.mean_pose),
                row("Γgp with the true labels", &ev.oracle_labels),
            ];
            // What Γgp knows, rather than how its lively motion scores (analysis::evaluate's docs).
            if let Some(x) = &ev.gamma_gp_expected {
                rows.push(row(
                    "Γgp's expected motion (mean of the trials' motion; damped, not an animation)",
                    x,
                ));
            }
            if let Some(x) = &ev.iohmm_expected {
                rows.push(row(
                    "the IOHMM's expected motion (the same, along its drawn state paths)",
                    x,
                ));
            }
            // The yardstick: how good the labels must be (Γgp's own agreement is in the first row's
            // name, measured against the same labels: Λg's decoding of the test motion).
            rows.extend(ev.oracle_degraded.iter().map(|d| {
                row(
                    &format!(
                        "true labels, {:.0} % of frames kept",
                        100.0 * d.agreement[0]
                    ),
                    &d.scores,
                )
            }));
            Ok(apply(move |s: &mut State| {
                s.analysis.evaluation = Some(rows);
                Ok(())
            }))
        },
    );
}

// ---- conversion to the panel-side types ----

fn sweep_of(curve: &SweepSummary, chosen_m: usize) -> Sweep {
    let with_eps: Vec<(usize, f64)> = curve
        .points
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.eps_n.filter(|e| e.is_finite()).map(|e| (i, e)))
        .collect();
    let eps_norm =
        analysis::select::min_max_normalise(&with_eps.iter().map(|&(_, e)| e).collect::<Vec<_>>());
    let eps_of = |i: usize| {
        with_eps
            .iter()
            .position(|&(k, _)| k == i)
            .map(|j| eps_norm[j])
    };
    Sweep {
        rows: curve
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| SweepRow {
                m: p.m,
                alpha: p.alpha,
                beta: p.beta,
                eps_n: p.eps_n,
                alpha_norm: p.alpha_norm,
                beta_norm: p.beta_norm,
                eps_n_norm: eps_of(i),
            })
            .collect(),
        suggested_m: Some(curve.suggestion.m),
        suggestion_rule: curve.suggestion.rule.clone(),
        other_rule: curve.suggestion.other_rule(),
        chosen_m,
    }
}

fn trajectories(patterns: &[PatternTrajectory]) -> Vec<Trajectory> {
    let opt = |v: &Vec<Vec<Option<f64>>>| -> Vec<Vec<f64>> {
        v.iter()
            .map(|ch| ch.iter().map(|x| x.unwrap_or(f64::NAN)).collect())
            .collect()
    };
    patterns
        .iter()
        .map(|p| Trajectory {
            label: p.pattern,
            count: p.segments,
            mean_duration_s: p.mean_duration_s,
            mean: opt(&p.mean),
            std: opt(&p.std),
        })
        .collect()
}

/// Every story's Stage I labels: the training stories' from Stage I, the others decoded with Λg, Λp.
fn all_labels(data: &CorpusData, s1: &Stage1) -> Result<Vec<StoryLabels>, analysis::AnalysisError> {
    let mut out = s1.labels.clone();
    for story in &data.stories {
        if !out.iter().any(|l| l.id == story.id) {
            out.push(decode_story(story, &s1.gesture.model, &s1.prosody.model)?);
        }
    }
    Ok(out)
}

/// Segments of one story with log P(ε_l | λ_label), their frames converted to `to_hz`.
fn scored_segments<F: AsRef<[f64]>>(
    story: &str,
    model: &crate::hmm::ParallelGaussianHmm,
    seq: &[F],
    segments: &[HmmSegment],
    from_hz: f64,
    to_hz: f64,
) -> Result<Vec<Segment>, analysis::AnalysisError> {
    if segments.is_empty() {
        return Ok(Vec::new());
    }
    let ll = model
        .segment_log_likelihoods(seq, segments)
        .map_err(analysis::AnalysisError::from)?;
    Ok(segments
        .iter()
        .zip(ll)
        .map(|(g, row)| Segment {
            story: story.to_owned(),
            label: g.branch,
            start: convert_index(g.start, from_hz, to_hz),
            end: convert_index(g.end, from_hz, to_hz),
            log_likelihood: row.get(g.branch).copied().unwrap_or(f64::NAN),
        })
        .collect())
}

fn labels_map(
    labels: &[StoryLabels],
    f: impl Fn(&StoryLabels) -> &Vec<usize>,
) -> BTreeMap<String, Vec<Option<usize>>> {
    labels
        .iter()
        .map(|l| (l.id.clone(), f(l).iter().map(|&k| Some(k)).collect()))
        .collect()
}

/// The Patterns and Segments panels' view of Stage I.
fn stream_results(
    data: &CorpusData,
    [g_curve, p_curve]: [&SweepSummary; 2],
    s1: &Stage1,
) -> Result<(StreamResult, StreamResult), analysis::AnalysisError> {
    let labels = all_labels(data, s1)?;
    let rate = data.gesture_rate_hz;
    let mut g_segments = Vec::new();
    let mut p_segments = Vec::new();
    for l in &labels {
        let Some(story) = data.story(&l.id) else {
            continue;
        };
        g_segments.extend(scored_segments(
            &l.id,
            &s1.gesture.model,
            &story.gesture,
            &l.gesture_segments,
            rate,
            rate,
        )?);
        p_segments.extend(scored_segments(
            &l.id,
            &s1.prosody.model,
            &story.prosody.frames(),
            &l.prosody_segments,
            PROSODY_RATE_HZ,
            rate,
        )?);
    }
    // The names the plots show, for the model's channel keys.
    let shown = |key: &str| -> String {
        match key {
            "theta_deg" => "θ nod",
            "phi_deg" => "φ turn",
            "psi_deg" => "ψ tilt",
            "pitch_hz" => "F0",
            "intensity_db" => "intensity",
            other => other,
        }
        .to_owned()
    };
    let channels = |p: &[PatternTrajectory], default: &[&str]| {
        p.first().map_or_else(
            || default.iter().map(|s| s.to_string()).collect(),
            |t| t.channels.iter().map(|c| shown(c)).collect(),
        )
    };
    let g = StreamResult {
        stream: Stream::Gesture,
        sweep: sweep_of(g_curve, s1.gesture.m),
        rate_hz: rate,
        labels: labels_map(&labels, |l| &l.gesture),
        segments: g_segments,
        trajectories: trajectories(&s1.gesture_patterns),
        channels: channels(&s1.gesture_patterns, &["θ nod", "φ turn", "ψ tilt"]),
    };
    let p = StreamResult {
        stream: Stream::Prosody,
        sweep: sweep_of(p_curve, s1.prosody.m),
        rate_hz: rate,
        labels: labels_map(&labels, |l| &l.prosody),
        segments: p_segments,
        trajectories: trajectories(&s1.prosody_patterns),
        channels: channels(&s1.prosody_patterns, &["F0", "intensity"]),
    };
    Ok((g, p))
}

/// The Joint model panel's view of Stage II; stories outside the training split are decoded with Γgp.
fn joint_result(
    data: &CorpusData,
    model: &AnalysisModel,
) -> Result<JointResult, analysis::AnalysisError> {
    let mut labels = labels_map(&model.labels, |l| &l.joint);
    for story in &data.stories {
        if labels.contains_key(&story.id) {
            continue;
        }
        let l = decode_story(story, model.lambda_g(), model.lambda_p())?;
        let d = model.gamma_gp().decode(&l.joint_stream())?;
        labels.insert(story.id.clone(), d.labels.into_iter().map(Some).collect());
    }
    Ok(JointResult {
        sweep: sweep_of(&model.joint.sweep, model.joint.m),
        states_per_branch: model.params.joint_states,
        gesture_emissions: model.joint.gesture_emissions.clone(),
        prosody_emissions: model.joint.prosody_emissions.clone(),
        labels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::{CurvePoint, Suggestion};

    #[test]
    fn each_workspace_of_a_folder_has_its_own_model_file() {
        use std::path::Path;
        assert_eq!(
            model_file(Path::new("/d/workspace.json")),
            "models/analysis.json"
        );
        assert_eq!(
            model_file(Path::new("/d/ws2.json")),
            "models/ws2.analysis.json"
        );
        assert_eq!(
            model_file(Path::new("rel/a.b.json")),
            "models/a.b.analysis.json"
        );
    }

    fn point(m: usize, alpha: f64, beta: f64, eps_n: Option<f64>) -> CurvePoint {
        CurvePoint {
            m,
            alpha,
            beta,
            alpha_norm: 0.0,
            beta_norm: 0.0,
            log_likelihood: 0.0,
            segments: 0,
            eps_n,
        }
    }

    #[test]
    fn sweep_rows_normalise_eps_n_over_the_points_that_have_it() {
        let curve = SweepSummary {
            n_states: 4,
            requested: MRange::new(2, 5),
            max_supported_m: 5,
            frames: 100,
            points: vec![
                point(2, -3.0, 1.0, Some(0.9)),
                point(3, -2.0, 0.5, None),
                point(4, -1.0, 0.2, Some(0.5)),
                point(5, -0.5, 0.1, Some(0.7)),
            ],
            suggestion: Suggestion {
                m: 4,
                crossing: Some(3.6),
                rule: "test".into(),
                ..Suggestion::default()
            },
        };
        let s = sweep_of(&curve, 5);
        assert_eq!((s.suggested_m, s.chosen_m), (Some(4), 5));
        let eps: Vec<Option<f64>> = s.rows.iter().map(|r| r.eps_n_norm).collect();
        // (0.9, 0.5, 0.7) over [0.5, 0.9]: 1, 0, 0.5; M = 3 has none.
        assert_eq!(eps.len(), 4);
        assert!((eps[0].unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(eps[1], None);
        assert!(eps[2].unwrap().abs() < 1e-12);
        assert!((eps[3].unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(s.rows[1].alpha, -2.0);
    }

    /// A new workspace analyses and synthesizes as the CLI does with its defaults, so that
    /// `headgesture analyze`, `synthesize` and `evaluate` reproduce what the workbench shows.
    #[test]
    fn a_new_workspace_has_the_cli_defaults() {
        let f = WorkspaceFile::default();
        assert_eq!(analysis_params(&f), AnalysisParams::default());
        assert_eq!(
            synthesis_params(&f),
            crate::synthesis::SynthesisParams::default()
        );
        let e = crate::analysis::evaluate::EvaluateParams::default();
        assert_eq!(
            (f.params.synthesis.trials, f.params.synthesis.seed),
            (e.trials, e.seed)
        );
    }

    #[test]
    fn workspace_parameters_reach_the_analysis() {
        let mut f = WorkspaceFile::default();
        f.params.stage1.m_min = 3;
        f.params.stage1.m_max = 7;
        f.params.stage1.restarts = 2;
        f.params.stage1.m_rule = crate::analysis::select::MRule::Crossing;
        f.params.stage2.m_max = 9;
        f.params.synthesis.median_frames = 7;
        f.params.synthesis.seed = 9;
        let p = analysis_params(&f);
        assert_eq!(p.gesture_range, MRange::new(3, 7));
        assert_eq!(p.prosody_range, MRange::new(3, 7));
        assert_eq!(p.joint_range, MRange::new(2, 9));
        assert_eq!(p.restarts, 2);
        assert_eq!(p.m_rule, crate::analysis::select::MRule::Crossing);
        assert_eq!(p.synthesis.median_width, 7);
        // The synthesis seed is not the analysis's (Stage II seeds its trials from `seed`).
        assert_eq!(p.synthesis.seed, AnalysisParams::default().synthesis.seed);
        assert_eq!(choice(None), PatternChoice::Auto);
        assert_eq!(choice(Some(4)), PatternChoice::Fixed(4));
    }
}
