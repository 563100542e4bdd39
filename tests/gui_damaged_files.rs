//! Damaged or out-of-range files met by the workbench: nothing already saved is written over, and one
//! bad story does not stop the others from loading. The harness tests skip with a printed reason when
//! there is no GPU adapter.

#![cfg(feature = "gui")]

mod gui_support;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use gui_support::*;
use headgesture::app::workspace::{WorkspaceFile, autosave_path};
use headgesture::app::{Panel, Start, session};
use headgesture::progress::Control;

const SIZE: [f32; 2] = [1280.0, 800.0];

#[test]
fn a_damaged_workspace_is_left_as_it_is_and_its_autosave_is_offered() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let good = WorkspaceFile::load(&ws).unwrap();
    good.save(&autosave_path(&ws)).unwrap();
    let text = std::fs::read_to_string(&ws).unwrap();
    let damaged = &text[..text.len() / 2];
    std::fs::write(&ws, damaged).unwrap();
    let mut h = harness(Start::File(ws.clone()), SIZE);
    run_until(&mut h, |h| !wb(h).jobs.errors().is_empty());
    let errors = wb(&mut h).jobs.errors().to_vec();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].message.contains("workspace.json") && errors[0].message.contains("left as it is"),
        "{}",
        errors[0].message
    );
    assert!(wb(&mut h).offers_recovery(), "the autosave copy is offered");
    assert!(wb(&mut h).state.ws.protected().is_some());
    // Saving (Ctrl+S's call) is refused, and the frames after it write nothing.
    assert!(wb(&mut h).state.ws.save().is_err());
    h.run_steps(20);
    assert_eq!(std::fs::read_to_string(&ws).unwrap(), damaged);
    assert_eq!(WorkspaceFile::load(&autosave_path(&ws)).unwrap(), good);
}

#[test]
fn a_workspace_with_no_file_yet_opens_empty_without_an_error() {
    if gpu_or_skip().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("new.json");
    let mut h = harness(Start::File(ws.clone()), SIZE);
    h.run_steps(5);
    assert!(
        wb(&mut h).jobs.errors().is_empty(),
        "{:?}",
        wb(&mut h).jobs.errors()
    );
    assert!(wb(&mut h).state.ws.protected().is_none());
    wb(&mut h).state.ws.save().unwrap();
    assert!(WorkspaceFile::load(&ws).is_ok());
}

#[test]
fn values_beyond_a_widgets_range_are_kept_when_their_panel_is_drawn() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let mut file = WorkspaceFile::load(&ws).unwrap();
    // Valid for the analysis, beyond the widgets' drag ranges (ceiling 100–1200 Hz, trials 1–1000).
    file.params.prosody.pitch.pitch_ceiling_hz = 1500.0;
    file.params.synthesis.trials = 5000;
    file.save(&ws).unwrap();
    let mut h = harness(Start::File(ws.clone()), SIZE);
    settle(&mut h);
    for panel in [Panel::Prosody, Panel::Synthesis] {
        nav(&mut h, panel);
        h.run_steps(3);
    }
    let p = &wb(&mut h).state.ws.file.params;
    assert_eq!(p.prosody.pitch.pitch_ceiling_hz, 1500.0);
    assert_eq!(p.synthesis.trials, 5000);
    assert!(
        !wb(&mut h).state.ws.is_dirty(),
        "drawing a panel changed the workspace"
    );
}

#[test]
fn a_story_whose_tracked_angles_are_gone_waits_and_the_others_load() {
    let (_dir, ws) = workspace_copy();
    let mut file = WorkspaceFile::load(&ws).unwrap();
    let Some(id) = file.tracked.keys().next().cloned() else {
        eprintln!("skipping: the test corpus has no video stories (ffmpeg is not installed)");
        return;
    };
    file.tracked.get_mut(&id).unwrap().path = "corpus/truth/gone.csv".into();
    let dir = ws.parent().unwrap();
    let corpus = dir.join(file.corpus.as_deref().unwrap());
    let s = session::load(&corpus, &file, dir, Control::none()).expect("the corpus loads");
    assert_eq!(s.stories.len(), 2, "both stories are listed");
    let bad = s.story(&id).unwrap();
    assert!(bad.angles.is_none());
    let note = bad.angles_note.as_deref().unwrap_or_default();
    assert!(
        note.contains("gone.csv") && note.contains(&format!("tracked.{id}.path")),
        "{note}"
    );
    assert!(
        s.stories
            .iter()
            .filter(|st| st.id != id)
            .all(|st| st.angles.is_some())
    );
}

#[test]
fn regenerating_the_demo_corpus_keeps_the_demo_workspace() {
    use headgesture::app::demo;
    let params = headgesture::corpus::synthetic::SynthParams {
        stories: 2,
        story_seconds: 6.0,
        video: false,
        ..small_params()
    };
    let dir = tempfile::tempdir().unwrap();
    let ws = dir.path().join("workspace.json");
    let mut first = demo::generate(&ws, &params, Control::none()).unwrap();
    // The user's settings; then the corpus is deleted and the demo made again.
    first.params.stage1.m_max = 6;
    first.labels.gesture.insert(0, "Nod".into());
    first.save(&ws).unwrap();
    let saved = std::fs::read_to_string(&ws).unwrap();
    std::fs::remove_dir_all(dir.path().join("corpus")).unwrap();
    let again = demo::generate(&ws, &params, Control::none()).unwrap();
    assert_eq!(again, first);
    assert_eq!(std::fs::read_to_string(&ws).unwrap(), saved);
    assert!(demo::exists(&ws));
    // An unreadable demo workspace is moved aside, not written over.
    std::fs::write(&ws, "{\"format_version\": 1, \"par").unwrap();
    std::fs::remove_dir_all(dir.path().join("corpus")).unwrap();
    demo::generate(&ws, &params, Control::none()).unwrap();
    assert_eq!(
        std::fs::read_to_string(dir.path().join("workspace.unreadable.json")).unwrap(),
        "{\"format_version\": 1, \"par"
    );
    assert!(WorkspaceFile::load(&ws).is_ok());
}

#[test]
fn a_trained_model_that_cannot_be_saved_is_an_error_and_stays_in_use() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    // A file where the models folder should be: the save fails.
    std::fs::write(ws.parent().unwrap().join("models"), "not a folder").unwrap();
    let mut h = harness_with(
        headgesture::app::workbench::Options {
            start: Start::File(ws.clone()),
            analyse: true,
            ..Default::default()
        },
        SIZE,
    );
    settle(&mut h);
    let w = wb(&mut h);
    assert!(w.state.analysis.joint.is_some(), "the model is in use");
    let errors = w.jobs.errors().to_vec();
    assert!(
        errors
            .iter()
            .any(|e| e.message.contains("could not be saved") && e.message.contains("models")),
        "{errors:?}"
    );
    assert!(
        WorkspaceFile::load(&ws).unwrap().models.analysis.is_none(),
        "nothing recorded"
    );
}

/// Quitting a protected workspace with changes: "Save" cannot write it, so the dialog stays (and the
/// damaged file is untouched); "Save as…" from the same dialog writes the edits elsewhere and then quits.
#[test]
fn quitting_a_damaged_workspace_offers_save_as_and_keeps_the_dialog_until_saved() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (dir, ws) = workspace_copy();
    let text = std::fs::read_to_string(&ws).unwrap();
    let damaged = &text[..text.len() / 2];
    std::fs::write(&ws, damaged).unwrap();
    let mut h = harness(Start::File(ws.clone()), SIZE);
    run_until(&mut h, |h| !wb(h).jobs.errors().is_empty());
    h.run_steps(3);
    // One error, the workspace's own (no autosave copy exists, so none is reported).
    let errors = wb(&mut h).jobs.errors().to_vec();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(wb(&mut h).state.ws.protected().is_some());
    wb(&mut h).state.ws.file.params.stage1.m_max = 11;
    h.run_steps(2);
    assert!(wb(&mut h).state.ws.is_dirty());
    close_window(&mut h);
    assert!(h.query_by_label("Unsaved changes").is_some());
    assert!(
        h.query_all_by_label_contains("Save cannot write it")
            .next()
            .is_some(),
        "the dialog says why Save cannot write"
    );
    let errors_before = wb(&mut h).jobs.errors().len();
    h.get_by_label("Save").click();
    h.run_steps(3);
    assert!(
        h.query_by_label("Unsaved changes").is_some(),
        "a failed save does not quit"
    );
    assert!(wb(&mut h).jobs.errors().len() > errors_before);
    assert_eq!(std::fs::read_to_string(&ws).unwrap(), damaged);

    // "Save as…" (the file dialog is off in tests: its answer is queued as the dialog would). A
    // file that cannot be written (its folder is a file) keeps the dialog, and the window.
    let answer = |h: &mut Bench<'_>, path: std::path::PathBuf| {
        h.get_by_label("Save as…").click();
        h.run_steps(2);
        assert!(h.query_by_label("Unsaved changes").is_some());
        wb(h)
            .state
            .actions
            .push(headgesture::app::workbench::Action::Picked(
                headgesture::app::panels::Pick::SaveWorkspaceAsThenGo,
                path,
            ));
        h.run_steps(3);
    };
    std::fs::write(dir.path().join("file"), "").unwrap();
    let errors_before = wb(&mut h).jobs.errors().len();
    answer(&mut h, dir.path().join("file/ws.json"));
    assert!(h.query_by_label("Unsaved changes").is_some());
    assert!(!wb(&mut h).is_closing());
    assert_eq!(wb(&mut h).jobs.errors().len(), errors_before + 1);
    // A file chosen after that dialog was cancelled is saved, but does not quit when another close
    // brings the dialog back.
    h.get_by_label("Save as…").click();
    h.run_steps(2);
    // The file-dialog job (with its own Cancel in the status bar) ends without an answer here.
    run_until(&mut h, |h| !wb(h).jobs.is_busy("dialog"));
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert!(h.query_by_label("Unsaved changes").is_none());
    wb(&mut h).state.ws.file.params.stage1.m_max = 11;
    close_window(&mut h);
    assert!(h.query_by_label("Unsaved changes").is_some());
    let late = dir.path().join("late.json");
    wb(&mut h)
        .state
        .actions
        .push(headgesture::app::workbench::Action::Picked(
            headgesture::app::panels::Pick::SaveWorkspaceAsThenGo,
            late.clone(),
        ));
    h.run_steps(3);
    assert!(WorkspaceFile::load(&late).is_ok(), "the late answer saves");
    assert!(
        h.query_by_label("Unsaved changes").is_some() && !wb(&mut h).is_closing(),
        "but only the dialog that asked goes ahead"
    );
    let other = dir.path().join("rescued.json");
    answer(&mut h, other.clone());
    assert!(
        h.query_by_label("Unsaved changes").is_none() && wb(&mut h).is_closing(),
        "saved elsewhere, the quit goes ahead"
    );
    assert_eq!(WorkspaceFile::load(&other).unwrap().params.stage1.m_max, 11);
    assert_eq!(std::fs::read_to_string(&ws).unwrap(), damaged);
}

/// An autosave copy that cannot be read is reported and set aside when the workspace opens, so the
/// next autosave does not replace what may be left of the unsaved changes.
#[test]
fn an_unreadable_autosave_copy_is_reported_and_kept_aside() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let auto = autosave_path(&ws);
    let text = std::fs::read_to_string(&ws).unwrap();
    let cut = &text[..text.len() / 3];
    std::fs::write(&auto, cut).unwrap();
    std::fs::File::options()
        .write(true)
        .open(&auto)
        .unwrap()
        .set_modified(std::time::SystemTime::now() + Duration::from_secs(5))
        .unwrap();
    let mut h = harness(Start::File(ws.clone()), SIZE);
    run_until(&mut h, |h| !wb(h).jobs.errors().is_empty());
    let errors = wb(&mut h).jobs.errors().to_vec();
    assert_eq!(errors.len(), 1, "{errors:?}");
    let aside = auto.with_extension("unreadable.json");
    assert!(
        errors[0].message.contains("autosave copy cannot be read")
            && errors[0].message.contains(&aside.display().to_string()),
        "{}",
        errors[0].message
    );
    assert!(!wb(&mut h).offers_recovery());
    assert_eq!(std::fs::read_to_string(&aside).unwrap(), cut);
    assert!(
        wb(&mut h).state.ws.protected().is_none(),
        "the workspace itself reads"
    );
}
