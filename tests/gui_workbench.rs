//! The workbench in egui_kittest (AccessKit queries, headless wgpu on lavapipe) on a small synthetic
//! workspace: every panel opens from the panel list and shows its content; a transplant starts and both
//! heads render; a split edit is undoable and saved; a broken workspace ends up in the error list without
//! a panic. Skips with a printed reason when there is no GPU adapter.

#![cfg(feature = "gui")]

mod gui_support;
mod render_support;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use gui_support::*;
use headgesture::app::workspace::WorkspaceFile;
use headgesture::app::{Panel, Start};
use headgesture::corpus::Split;
use render_support::video::{decode_frame, ffmpeg_tools_or_skip, pane_difference, probe};

const SIZE: [f32; 2] = [1280.0, 800.0];

#[test]
fn every_panel_opens_from_the_panel_list() {
    if gpu_or_skip().is_none() {
        return;
    }
    let mut h = harness(Start::File(shared_workspace()), SIZE);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert_eq!(w.state.session.stories.len(), 2);
        assert!(w.state.session.stories.iter().all(|s| s.prosody.is_some()));
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
    }
    // What each panel must show (an AccessKit label inside it).
    let expect: [(Panel, &str); 8] = [
        (Panel::Import, "Corpus check"),
        (Panel::Tracking, "frame 0 / 239"),
        (Panel::Prosody, "Active utterances"),
        (Panel::Patterns, "Patterns (Stage I)"),
        (Panel::Segments, "Segments"),
        (Panel::Joint, "Joint model (Stage II)"),
        (Panel::Synthesis, "Synthesis"),
        (Panel::Transplant, "▶ Start transplant"),
    ];
    for (panel, text) in expect {
        nav(&mut h, panel);
        h.run_steps(3);
        assert_eq!(wb(&mut h).panel, panel);
        assert!(
            h.query_all_by_label(text).next().is_some(),
            "{} shows {text:?}",
            panel.title()
        );
    }
    // The Import panel lists the check's verdict and both stories.
    nav(&mut h, Panel::Import);
    h.run_steps(3);
    assert!(h.query_by_label("✔ no problems").is_some());
    assert!(h.query_by_label("story1").is_some() && h.query_by_label("story2").is_some());
}

#[test]
fn starting_a_transplant_plays_both_heads() {
    if gpu_or_skip().is_none() {
        return;
    }
    let mut h = harness(Start::File(shared_workspace()), SIZE);
    settle(&mut h);
    nav(&mut h, Panel::Transplant);
    h.run_steps(3);
    assert!(!wb(&mut h).player.is_playing());
    h.get_by_label("▶ Start transplant").click();
    h.run_steps(3);
    {
        let w = wb(&mut h);
        let run = w
            .panels
            .transplant
            .running
            .clone()
            .expect("a transplant runs");
        assert_eq!(run.story, "story1");
        assert_eq!(w.player.clip_key(), Some("transplant:story1"));
        assert!(w.player.is_playing());
    }
    // Both heads are drawn: warm (skin) pixels in each half of the head area.
    let img = h.render().expect("frame renders");
    let warm = |x0: u32, x1: u32| {
        let mut n = 0usize;
        for y in img.height() / 4..img.height() * 3 / 4 {
            for x in x0..x1 {
                let p = img.get_pixel(x, y);
                if p[0] as i32 - p[2] as i32 > 40 && p[0] > 120 {
                    n += 1;
                }
            }
        }
        n
    };
    let side = (200.0 * img.width() as f32 / SIZE[0]) as u32;
    let mid = side + (img.width() - side) / 2;
    let (l, r) = (warm(side, mid), warm(mid, img.width()));
    assert!(l > 3000 && r > 3000, "both heads drawn: {l} {r} px");
    // Pause from the transport.
    h.get_by_label("⏸ Pause").click();
    h.run_steps(2);
    assert!(!wb(&mut h).player.is_playing());
    // Full screen shows the story the picker shows, also one that was never started.
    wb(&mut h).story = Some("story2".into());
    h.run_steps(2);
    assert_eq!(wb(&mut h).player.clip_key(), Some("transplant:story2"));
    h.get_by_label("⛶ Full screen").click();
    h.run_steps(3);
    assert!(wb(&mut h).presenter);
    assert_eq!(wb(&mut h).player.clip_key(), Some("transplant:story2"));
}

#[test]
fn the_transplant_renders_to_a_video_of_both_heads_with_the_speech() {
    use headgesture::app::panels::Pick;
    use headgesture::app::workbench::Action;
    use headgesture::render::{Gpu, HeadView, OffscreenRenderer, side_by_side};
    if gpu_or_skip().is_none() {
        return;
    }
    if !ffmpeg_tools_or_skip() {
        return;
    }
    let (dir, ws) = workspace_copy();
    let mut h = harness(Start::File(ws), SIZE);
    settle(&mut h);
    nav(&mut h, Panel::Transplant);
    h.run_steps(3);
    assert!(h.query_by_label("Render video").is_some());
    // The button captures what the panel shows and opens a save dialog (in the harness, one that
    // answers "cancelled" at once); the answer, a name without extension, is given as a dialog would.
    {
        let w = wb(&mut h);
        w.panels.transplant.video_size = [160, 120];
        w.panels.transplant.yaw_deg = 20.0;
        w.panels.transplant.choose_file = true;
    }
    h.run_steps(2);
    h.get_by_label("Render video…").click();
    h.run_steps(2);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(
            w.panels.transplant.pending_video.is_some(),
            "the press captured the transplant"
        );
        // Settings changed while the dialog is open do not change what is rendered.
        w.panels.transplant.yaw_deg = -40.0;
        w.panels.transplant.video_size = [640, 480];
        w.state.actions.push(Action::Picked(
            Pick::TransplantVideo,
            dir.path().join("transplant"),
        ));
    }
    settle_ok(&mut h);
    let clip = dir.path().join("transplant.mp4");
    let (angles, a, b) = {
        let w = wb(&mut h);
        let story = &w.state.session.stories[w.state.session.index_of("story1").unwrap()];
        let heads = w.heads.as_ref().unwrap();
        (
            story.angles.as_ref().unwrap().angles.clone(),
            heads.a.clone(),
            heads.b.clone(),
        )
    };
    let p = probe(&clip).unwrap();
    assert!(
        p.contains(&format!(
            "codec_type=video|width=320|height=120|nb_frames={}",
            angles.len()
        )),
        "{p}"
    );
    assert!(p.contains("codec_type=audio"), "{p}");
    // Head A on the left and head B on the right, both in the story's pose of that frame, seen from the
    // panel's camera yaw: each half matches that render far better than the other head's.
    let k = angles.len() / 2;
    let frame = decode_frame(&clip, k);
    let mut r = OffscreenRenderer::new(Gpu::headless().unwrap(), 320, 120).unwrap();
    let rects = side_by_side(2, 320, 120);
    let view = |m: &headgesture::render::MeshHandle| {
        let mut v = HeadView::new(m.clone()).with_angles(angles.deg[k]);
        v.camera = v.camera.orbit(20.0, 0.0);
        v
    };
    let ab = r
        .render_image(&[(view(&a), rects[0]), (view(&b), rects[1])])
        .unwrap();
    let ba = r
        .render_image(&[(view(&b), rects[0]), (view(&a), rects[1])])
        .unwrap();
    let (l, l_wrong) = (
        pane_difference(&frame, &ab, 0, 160),
        pane_difference(&frame, &ba, 0, 160),
    );
    let (rr, r_wrong) = (
        pane_difference(&frame, &ab, 160, 320),
        pane_difference(&frame, &ba, 160, 320),
    );
    eprintln!("left {l:.2} (other head {l_wrong:.2}), right {rr:.2} ({r_wrong:.2})");
    assert!(
        l < 3.0 && rr < 3.0,
        "close to the reference renders: {l} {rr}"
    );
    assert!(
        l < 0.5 * l_wrong && rr < 0.5 * r_wrong,
        "{l} {l_wrong} {rr} {r_wrong}"
    );
    // Without a dialog: a new name in the workspace's exports folder.
    {
        let w = wb(&mut h);
        w.panels.transplant.choose_file = false;
        w.panels.transplant.video_size = [160, 120];
    }
    h.run_steps(2);
    // Pressed twice while the first still renders: two videos, neither cancelled.
    h.get_by_label("Render video").click();
    h.run_steps(2);
    h.get_by_label("Render video").click();
    h.run_steps(2);
    settle_ok(&mut h);
    for name in [
        "story1.gesture-transplant.mp4",
        "story1.gesture-transplant-2.mp4",
    ] {
        let p = probe(&dir.path().join("exports").join(name)).unwrap();
        assert!(
            p.contains(&format!(
                "codec_type=video|width=320|height=120|nb_frames={}",
                angles.len()
            )),
            "{name}: {p}"
        );
    }
}

#[test]
fn split_edits_undo_and_save() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws_path) = workspace_copy();
    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    settle(&mut h);
    nav(&mut h, Panel::Import);
    h.run_steps(3);
    assert!(!wb(&mut h).state.ws.is_dirty());
    // story1 is a training story; make it a test story through its split combo box (the first combo
    // box of the story table), choosing "test" in the list that opens under it.
    let combo = h
        .get_all_by_role(egui::accesskit::Role::ComboBox)
        .next()
        .expect("a split combo box");
    let under = combo.rect();
    combo.click();
    h.run_steps(3);
    let item = h
        .query_all_by_label("test")
        .filter(|n| n.rect().top() >= under.bottom() - 1.0 && n.rect().left() < under.right())
        .min_by(|a, b| a.rect().top().total_cmp(&b.rect().top()))
        .expect("the popup's test item");
    item.click();
    h.run_steps(3);
    {
        let w = wb(&mut h);
        assert_eq!(
            w.state.ws.file.params.splits.get("story1"),
            Some(&Split::Test)
        );
        assert!(w.state.ws.is_dirty());
        assert!(w.state.ws.history.can_undo());
    }
    // Ctrl+Z undoes it.
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    h.run_steps(3);
    assert!(wb(&mut h).state.ws.file.params.splits.is_empty());
    // Redo, then Ctrl+S saves atomically; the file holds the split.
    h.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    h.run_steps(3);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h.run_steps(3);
    assert!(!wb(&mut h).state.ws.is_dirty());
    let saved = WorkspaceFile::load(&ws_path).unwrap();
    assert_eq!(saved.params.splits.get("story1"), Some(&Split::Test));
    assert_eq!(saved.corpus.as_deref(), Some("corpus/corpus.json"));
}

#[test]
fn a_broken_workspace_lands_in_the_error_list() {
    if gpu_or_skip().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = WorkspaceFile {
        corpus: Some("nowhere/corpus.json".into()),
        ..WorkspaceFile::default()
    };
    let mut h = harness(
        Start::Document {
            file: Box::new(file),
            path: Some(dir.path().join("ws.json")),
        },
        SIZE,
    );
    for _ in 0..100 {
        wb(&mut h).pump();
        h.run_steps(1);
        if wb(&mut h).jobs.pending() == 0 && !wb(&mut h).jobs.errors().is_empty() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let errors = wb(&mut h).jobs.errors().to_vec();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].message.contains("nowhere/corpus.json"),
        "{}",
        errors[0].message
    );
    // The status bar counts it; clicking opens the error list with the message.
    h.get_by_label("⚠ 1 error").click();
    h.run_steps(3);
    assert!(h.query_by_label("Errors").is_some());
    assert!(
        h.query_all_by_label_contains("nowhere/corpus.json")
            .next()
            .is_some()
    );
    // The Import panel reports the missing manifest as a problem.
    nav(&mut h, Panel::Import);
    h.run_steps(3);
    assert!(h.query_all_by_label_contains("problem").next().is_some());
    // The status line shows the newest error on one line; dismissing an older one keeps it, dismissing
    // it or a job that finishes without an error ends it.
    assert!(wb(&mut h).status_line().contains("nowhere/corpus.json"));
    wb(&mut h).jobs.report_error("Second", "line one\nline two");
    assert_eq!(wb(&mut h).status_line(), "⚠ Second: line one line two");
    wb(&mut h).jobs.dismiss_error(0);
    assert_eq!(wb(&mut h).status_line(), "⚠ Second: line one line two");
    wb(&mut h).jobs.dismiss_error(0);
    assert!(!wb(&mut h).status_line().starts_with('⚠'));
    wb(&mut h).jobs.report_error("Third", "again");
    assert!(wb(&mut h).status_line().starts_with("⚠ Third"));
    wb(&mut h).jobs.spawn("quiet", "a job that works", |_| {
        Ok(headgesture::app::jobs::apply(|_: &mut _| Ok(())))
    });
    for _ in 0..100 {
        wb(&mut h).pump();
        if wb(&mut h).jobs.pending() == 0 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        !wb(&mut h).status_line().starts_with('⚠'),
        "a finished job is newer than the error"
    );
}

#[test]
fn quitting_with_unsaved_changes_asks_first() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws_path) = workspace_copy();
    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    settle(&mut h);
    wb(&mut h).state.ws.file.params.stage1.m_max = 11;
    h.run_steps(2);
    assert!(wb(&mut h).state.ws.is_dirty());
    close_window(&mut h);
    assert!(
        h.query_by_label("Unsaved changes").is_some(),
        "the guard asks before quitting"
    );
    h.get_by_label("Save").click();
    h.run_steps(3);
    assert!(h.query_by_label("Unsaved changes").is_none());
    assert!(!wb(&mut h).state.ws.is_dirty());
    assert_eq!(
        WorkspaceFile::load(&ws_path).unwrap().params.stage1.m_max,
        11
    );
}

/// Opening another workspace with unsaved changes: "Save as…" in the dialog refuses the very file the
/// switch is about to open (the switch would open these edits in its place, and its content would be
/// gone), keeps the dialog, and then saves elsewhere and opens the other workspace as it was.
#[test]
fn save_as_before_a_switch_refuses_the_workspace_being_opened() {
    use headgesture::app::panels::Pick;
    use headgesture::app::workbench::Action;
    if gpu_or_skip().is_none() {
        return;
    }
    let (dir, ws_path) = workspace_copy();
    let other = other_workspace(&ws_path);
    let other_text = std::fs::read_to_string(&other).unwrap();
    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    settle(&mut h);
    wb(&mut h).state.ws.file.params.stage1.m_max = 11;
    h.run_steps(2);
    // The file dialog is off in tests: its answer is queued as the dialog would.
    let answer = |h: &mut Bench<'_>, path: std::path::PathBuf| {
        h.get_by_label("Save as…").click();
        h.run_steps(2);
        // The file-dialog job (with its own Cancel in the status bar) ends without an answer here.
        run_until(h, |h| !wb(h).jobs.is_busy("dialog"));
        wb(h)
            .state
            .actions
            .push(Action::Picked(Pick::SaveWorkspaceAsThenGo, path));
        h.run_steps(3);
    };
    // A workspace to open that does not exist yet: not written either.
    let missing = dir.path().join("missing.json");
    wb(&mut h).state.actions.push(Action::Open(missing.clone()));
    h.run_steps(2);
    answer(&mut h, missing.clone());
    the_error(&mut h, "about to be opened");
    assert!(!missing.exists());
    h.get_by_label("Cancel").click();
    h.run_steps(2);

    wb(&mut h).state.actions.push(Action::Open(other.clone()));
    h.run_steps(2);
    assert!(h.query_by_label("Unsaved changes").is_some());
    answer(&mut h, other.clone());
    the_error(&mut h, "about to be opened");
    // Also when it is named another way.
    answer(&mut h, dir.path().join(".").join("other.json"));
    the_error(&mut h, "about to be opened");
    assert!(
        h.query_by_label("Unsaved changes").is_some(),
        "the dialog stays"
    );
    assert_eq!(std::fs::read_to_string(&other).unwrap(), other_text);
    assert_eq!(wb(&mut h).state.ws.path.as_deref(), Some(ws_path.as_path()));

    let rescued = dir.path().join("rescued.json");
    answer(&mut h, rescued.clone());
    settle(&mut h);
    assert!(h.query_by_label("Unsaved changes").is_none());
    assert_eq!(
        WorkspaceFile::load(&rescued).unwrap().params.stage1.m_max,
        11
    );
    let w = wb(&mut h);
    assert_eq!(
        w.state.ws.path.as_deref(),
        Some(other.as_path()),
        "switched"
    );
    assert_eq!(w.state.ws.file.params.stage1.m_max, 9);
    assert_eq!(std::fs::read_to_string(&other).unwrap(), other_text);
}

#[test]
fn an_autosaved_copy_is_offered_for_recovery() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws_path) = workspace_copy();
    let mut copy = WorkspaceFile::load(&ws_path).unwrap();
    copy.params.stage2.m_max = 7;
    copy.labels.gesture.insert(0, "Nod".into());
    // Written after the workspace file: newer.
    std::thread::sleep(Duration::from_millis(20));
    copy.save(&headgesture::app::workspace::autosave_path(&ws_path))
        .unwrap();
    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    h.run_steps(3);
    assert!(h.query_by_label("Recover unsaved changes?").is_some());
    h.get_by_label("Recover").click();
    settle(&mut h);
    let w = wb(&mut h);
    assert_eq!(w.state.ws.file.params.stage2.m_max, 7);
    assert_eq!(
        w.state
            .ws
            .file
            .labels
            .name(headgesture::app::workspace::Stream::Gesture, 0),
        "Nod"
    );
    assert!(w.state.ws.is_dirty(), "recovered edits are not saved yet");
}

#[test]
fn editing_utterance_thresholds_recomputes_the_prosody() {
    if gpu_or_skip().is_none() {
        return;
    }
    let mut h = harness(Start::File(shared_workspace()), SIZE);
    settle(&mut h);
    let utterances = |h: &mut Bench<'_>| {
        wb(h).state.session.stories[0]
            .prosody
            .as_ref()
            .map(|p| (p.utterances.len(), p.params.utterance.min_pause_s))
    };
    let (n0, pause0) = utterances(&mut h).unwrap();
    // Joining across pauses of up to 2 s leaves fewer utterances.
    wb(&mut h)
        .state
        .ws
        .file
        .params
        .prosody
        .utterance
        .min_pause_s = 2.0;
    h.run_steps(2);
    std::thread::sleep(Duration::from_millis(700));
    h.run_steps(2);
    settle(&mut h);
    let (n1, pause1) = utterances(&mut h).unwrap();
    assert_eq!((pause0, pause1), (0.15, 2.0));
    assert!(
        n1 < n0,
        "{n1} utterances with 2 s pauses bridged, {n0} before"
    );
    // Undo brings the old parameters (and, recomputed, the old utterances) back.
    assert!(wb(&mut h).state.ws.undo());
    h.run_steps(2);
    settle(&mut h);
    assert_eq!(utterances(&mut h).unwrap(), (n0, 0.15));
}

#[test]
fn analysis_settings_apply_as_one_undoable_edit() {
    if gpu_or_skip().is_none() {
        return;
    }
    use headgesture::analysis::MRange;
    use headgesture::app::engine::analysis_params;
    let (_dir, ws_path) = workspace_copy();
    let mut h = harness(Start::File(ws_path), SIZE);
    settle(&mut h);
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    let before = wb(&mut h).state.ws.file.params.stage1.clone();
    assert_eq!(
        before.prosody_m_max, None,
        "one range for both streams at first"
    );
    h.get_by_label("Stage I settings").click();
    h.run_steps(3);
    // The spin buttons in grid order: N of Λg, N of Λp, M from/to of Λg, M from/to of Λp, restarts, seed.
    assert_eq!(
        h.get_all_by_role(egui::accesskit::Role::SpinButton).count(),
        8
    );
    // Type a new upper end of Λp's range into its field (a click turns a drag value into a text field).
    h.get_all_by_role(egui::accesskit::Role::SpinButton)
        .nth(5)
        .unwrap()
        .click();
    h.run_steps(2);
    h.key_combination_modifiers(egui::Modifiers::COMMAND, &[egui::Key::A]);
    h.event(egui::Event::Text((before.m_max + 3).to_string()));
    h.key_press(egui::Key::Enter);
    h.run_steps(3);
    // Nothing reaches the workspace before "Apply and retrain".
    assert_eq!(wb(&mut h).state.ws.file.params.stage1, before);
    h.get_by_label("Apply and retrain").click();
    h.run_steps(3);
    let after = wb(&mut h).state.ws.file.params.stage1.clone();
    assert_eq!(after.prosody_m_max, Some(before.m_max + 3));
    assert_eq!((after.m_min, after.m_max), (before.m_min, before.m_max));
    let p = analysis_params(&wb(&mut h).state.ws.file);
    assert_eq!(p.gesture_range, MRange::new(before.m_min, before.m_max));
    assert_eq!(p.prosody_range, MRange::new(before.m_min, before.m_max + 3));
    // One undo step brings back the shared range.
    assert!(wb(&mut h).state.ws.undo());
    h.run_steps(2);
    assert_eq!(wb(&mut h).state.ws.file.params.stage1, before);
}

#[cfg(feature = "vision")]
#[test]
fn angles_tracked_into_the_corpus_show_with_lost_frames_and_overlay() {
    if gpu_or_skip().is_none() || !headgesture::video::ffmpeg_available() {
        eprintln!("skipping: needs the GPU adapter and ffmpeg (video stories)");
        return;
    }
    // story1 loses its workspace entry (the demo points it at the true angles) and gets what
    // `headgesture track --corpus` writes instead: tracked/story1.csv and tracked/story1.frames.csv.
    let (dir, ws_path) = workspace_without_story1_angles();
    let tracked = dir.path().join("corpus/tracked");
    track_story1_into(
        &dir.path().join("corpus"),
        &[
            (0, "reference", "32 24 10 14 5", "30.5 20.25;33 26"),
            (1, "incremental", "32 24 10 14 5", "30.5 20.25"),
            (5, "no_face", "", ""),
        ],
    );

    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let s1 = &w.state.session.stories[0];
        let a = s1.angles.as_ref().expect("story1 has its tracked angles");
        assert!(a.source.contains("tracked/story1.csv"), "{}", a.source);
        let lost: Vec<usize> = (0..a.lost.len()).filter(|&k| a.lost[k]).collect();
        assert_eq!(lost, vec![5]);
        let o = a.overlay[0].as_ref().expect("frame 0 overlay");
        assert_eq!(o.ellipse, Some([32.0, 24.0, 10.0, 14.0, 5.0]));
        assert_eq!(o.points, vec![[30.5, 20.25], [33.0, 26.0]]);
        assert!(a.overlay[5].as_ref().unwrap().ellipse.is_none());
        assert!(a.overlay[2].is_none());
        assert_eq!(
            s1.stamps.len(),
            2,
            "the speech and the tracked file are stamped"
        );
        // story2 keeps the workspace's entry, whose file is stamped too.
        let s2 = &w.state.session.stories[1];
        assert!(s2.angles.as_ref().unwrap().source.contains("true angles"));
        assert_eq!(s2.stamps.len(), 2);
    }
    drop(h);
    // Angles older than the video are stale: no angles, and the note says how to track again.
    let old = std::time::SystemTime::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000);
    std::fs::File::options()
        .write(true)
        .open(tracked.join("story1.csv"))
        .unwrap()
        .set_modified(old)
        .unwrap();
    let mut h = harness(Start::File(ws_path), SIZE);
    settle(&mut h);
    let s1 = &wb(&mut h).state.session.stories[0];
    assert!(s1.angles.is_none());
    let note = s1.angles_note.clone().unwrap_or_default();
    assert!(note.contains("older than the video"), "{note}");
}

#[cfg(feature = "vision")]
#[test]
fn tracking_a_story_from_the_panel_writes_the_corpus_file_and_reloads() {
    if gpu_or_skip().is_none() || !headgesture::video::ffmpeg_available() {
        eprintln!("skipping: needs the GPU adapter and ffmpeg (video stories)");
        return;
    }
    let (dir, ws_path) = workspace_without_story1_angles();
    let mut h = harness(Start::File(ws_path), SIZE);
    settle(&mut h);
    assert!(wb(&mut h).state.session.stories[0].angles.is_none());
    nav(&mut h, Panel::Tracking);
    h.run_steps(3);
    h.get_by_label("▶ Track this story").click();
    h.run_steps(3);
    settle(&mut h);
    let tracked = dir.path().join("corpus/tracked/story1.csv");
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        assert!(tracked.is_file(), "{} written", tracked.display());
        assert!(
            dir.path()
                .join("corpus/tracked/story1.frames.csv")
                .is_file(),
            "the details CSV beside it"
        );
        let a = w.state.session.stories[0]
            .angles
            .as_ref()
            .expect("story1 has angles after tracking");
        assert!(a.source.contains("tracked/story1.csv"), "{}", a.source);
        assert_eq!(
            a.overlay.len(),
            a.angles.len(),
            "one overlay slot per frame"
        );
        assert!(
            w.state
                .messages
                .iter()
                .any(|m| m.starts_with("tracked story1"))
        );
    }
    // One tracked angle per video frame (the accuracy of the tracker is tested in tests/vision_*.rs on
    // larger video; this 64×48 clip only shows the panel's path).
    let truth = headgesture::gesture::angles::HeadAngles::read_csv(
        &dir.path().join("corpus/truth/story1/angles.csv"),
    )
    .unwrap();
    let got = headgesture::gesture::angles::HeadAngles::read_csv(&tracked).unwrap();
    assert_eq!(got.len(), truth.len());

    // The tracker settings reach the tracker: with the Kalman smoothing switched off in the panel, the
    // next run writes other angles; the edit is one undo step.
    let smoothed = std::fs::read_to_string(&tracked).unwrap();
    h.get_by_label("Tracker settings").click();
    h.run_steps(3);
    h.get_by_label("Kalman smoothing (eqs. 6–7)").click();
    h.run_steps(3);
    assert!(
        wb(&mut h).state.ws.file.params.tracking.smooth,
        "a draft edit is not applied yet"
    );
    // ...and the panel says so, beside the settings' buttons and beside the Track button.
    let pending = [
        "edited, not applied",
        "the tracker settings below are edited but not applied",
    ];
    for text in pending {
        assert!(h.query_by_label_contains(text).is_some(), "{text}");
    }
    h.get_by_label("Apply tracker settings").click();
    h.run_steps(3);
    assert!(!wb(&mut h).state.ws.file.params.tracking.smooth);
    for text in pending {
        assert!(
            h.query_by_label_contains(text).is_none(),
            "{text} after Apply"
        );
    }
    h.get_by_label("▶ Track again").click();
    h.run_steps(3);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
    }
    let raw = std::fs::read_to_string(&tracked).unwrap();
    assert_ne!(
        raw, smoothed,
        "unsmoothed angles differ from the smoothed ones"
    );
    {
        let w = wb(&mut h);
        assert!(w.state.ws.undo());
        assert!(
            w.state.ws.file.params.tracking.smooth,
            "undo restores the smoothing"
        );
    }

    // The cascade file typed into the panel reaches the tracker: a missing one is an error naming it,
    // and the angles already tracked are kept.
    h.run_steps(3);
    let field = h.get_by_label("Haar cascade file");
    field.focus();
    h.run_steps(1);
    h.get_by_label("Haar cascade file")
        .type_text("no/such/cascade.xml");
    h.run_steps(3);
    assert!(
        wb(&mut h).state.ws.file.params.tracking.cascade.is_none(),
        "a draft edit is not applied yet"
    );
    h.get_by_label("Apply tracker settings").click();
    h.run_steps(3);
    assert_eq!(
        wb(&mut h).state.ws.file.params.tracking.cascade.as_deref(),
        Some(std::path::Path::new("no/such/cascade.xml"))
    );
    h.get_by_label("▶ Track again").click();
    h.run_steps(3);
    settle(&mut h);
    let w = wb(&mut h);
    let errors = format!("{:?}", w.jobs.errors());
    let expected = dir.path().join("no/such/cascade.xml");
    assert!(
        errors.contains(&expected.display().to_string()),
        "the error names the cascade, resolved against the workspace: {errors}"
    );
    assert_eq!(
        std::fs::read_to_string(&tracked).unwrap(),
        raw,
        "a failed run keeps the tracked file"
    );
}

/// A copy of the shared workspace in which story1 (a video story) has no angles of the workspace's own.
fn workspace_without_story1_angles() -> (tempfile::TempDir, std::path::PathBuf) {
    let (dir, ws_path) = workspace_copy();
    let mut file = WorkspaceFile::load(&ws_path).unwrap();
    assert!(file.tracked.remove("story1").is_some());
    file.save(&ws_path).unwrap();
    (dir, ws_path)
}

/// `other.json` beside `ws_path`: the same workspace with another largest Stage I M (9), to tell the two
/// apart once opened.
fn other_workspace(ws_path: &std::path::Path) -> std::path::PathBuf {
    let other = ws_path.with_file_name("other.json");
    let mut file = WorkspaceFile::load(ws_path).unwrap();
    file.params.stage1.m_max = 9;
    file.save(&other).unwrap();
    other
}

/// Writes what `headgesture track --corpus` leaves for story1: `tracked/story1.csv` (here the true
/// angles) and `tracked/story1.frames.csv` with one row per (frame, quality, ellipse "cx cy a b deg" or
/// "", landmark points "x y;x y" or "").
fn track_story1_into(corpus: &std::path::Path, rows: &[(usize, &str, &str, &str)]) {
    use headgesture::vision::run::DETAILS_HEADER;
    let tracked = corpus.join("tracked");
    std::fs::create_dir_all(&tracked).unwrap();
    std::fs::copy(
        corpus.join("truth/story1/angles.csv"),
        tracked.join("story1.csv"),
    )
    .unwrap();
    let cols = DETAILS_HEADER.split(',').count();
    let mut lines = vec![DETAILS_HEADER.to_string()];
    for &(frame, quality, ellipse, points) in rows {
        let mut c = vec![String::new(); cols];
        c[0] = frame.to_string();
        c[2] = quality.into();
        for (i, v) in ellipse.split_whitespace().enumerate() {
            c[11 + i] = v.into();
        }
        c[cols - 1] = points.into();
        lines.push(c.join(","));
    }
    std::fs::write(tracked.join("story1.frames.csv"), lines.join("\n")).unwrap();
}

/// Every file under `dir` (relative path → bytes).
fn tree(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// Presses `button` (it opens a dialog, which in the harness answers "cancelled" at once), then gives
/// the answer `path` for `pick` as a dialog would.
fn press_and_answer(
    h: &mut Bench<'_>,
    button: &str,
    pick: headgesture::app::panels::Pick,
    path: std::path::PathBuf,
) {
    h.get_by_label(button).click();
    h.run_steps(2);
    wb(h)
        .state
        .actions
        .push(headgesture::app::workbench::Action::Picked(pick, path));
    h.run_steps(1);
}

/// The one error of the list, which must contain `text`, and the status line's; the list is cleared.
fn the_error(h: &mut Bench<'_>, text: &str) {
    let errors = wb(h).jobs.errors().to_vec();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(errors[0].message.contains(text), "{errors:?}");
    // The status line names it too (not only the counter), until the list is cleared.
    let line = wb(h).status_line();
    assert!(line.starts_with("⚠ ") && line.contains(text), "{line}");
    wb(h).jobs.clear_errors();
    assert!(!wb(h).status_line().starts_with('⚠'));
}

#[test]
fn a_corpus_is_created_from_talking_heads_clips_and_from_a_synthetic_speaker() {
    use headgesture::app::panels::Pick;
    if gpu_or_skip().is_none() {
        return;
    }
    let cli = |args: &[&std::ffi::OsStr]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_headgesture"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let (dir, ws) = workspace_copy();
    let d = dir.path();
    let mut h = harness(Start::File(ws), SIZE);
    settle(&mut h);
    nav(&mut h, Panel::Import);
    h.get_by_label("Create a corpus").click();
    h.run_steps(3);
    wb(&mut h).panels.import.create.choose_file = true;
    h.run_steps(2);
    assert!(h.query_by_label("Create corpus…").is_some());
    assert!(h.query_by_label("Generate into a folder…").is_some());
    let loaded_ids = |h: &mut Bench<'_>| -> Vec<String> {
        wb(h)
            .state
            .session
            .stories
            .iter()
            .map(|s| s.id.clone())
            .collect()
    };

    // From the shared talking_heads clips: the manifest `corpus from-talking-heads` writes, opened.
    let th = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/talking_heads");
    if th.is_dir() {
        {
            let f = &mut wb(&mut h).panels.import.create;
            f.th_dir = th.display().to_string();
            f.th_speaker = "andrew".into();
        }
        h.run_steps(2);
        // Not over the corpus manifest the workspace reads.
        let loaded = d.join("corpus/corpus.json");
        let before = std::fs::read(&loaded).unwrap();
        press_and_answer(
            &mut h,
            "Create corpus…",
            Pick::TalkingHeadsManifest,
            loaded.clone(),
        );
        settle(&mut h);
        the_error(&mut h, "refusing to write the manifest over");
        assert!(std::fs::read(&loaded).unwrap() == before);
        let manifest = d.join("andrew.json");
        press_and_answer(
            &mut h,
            "Create corpus…",
            Pick::TalkingHeadsManifest,
            manifest.clone(),
        );
        settle_ok(&mut h);
        assert_eq!(wb(&mut h).state.ws.corpus_path(), Some(manifest.clone()));
        assert_eq!(loaded_ids(&mut h), ["andrew_clip_1", "andrew_clip_2"]);
        let by_cli = d.join("andrew_cli.json");
        cli(&[
            "corpus".as_ref(),
            "from-talking-heads".as_ref(),
            th.as_os_str(),
            "--speaker".as_ref(),
            "andrew".as_ref(),
            "--out".as_ref(),
            by_cli.as_os_str(),
        ]);
        assert!(std::fs::read(&manifest).unwrap() == std::fs::read(&by_cli).unwrap());
        // Without a dialog: a new name in the workspace's corpora folder each time, opened, its
        // paths relative to that folder.
        wb(&mut h).panels.import.create.choose_file = false;
        h.run_steps(2);
        for name in ["andrew_corpus.json", "andrew_corpus-2.json"] {
            h.get_by_label("Create corpus").click();
            h.run_steps(2);
            settle_ok(&mut h);
            let m = d.join("corpora").join(name);
            assert_eq!(wb(&mut h).state.ws.corpus_path(), Some(m));
            assert_eq!(loaded_ids(&mut h), ["andrew_clip_1", "andrew_clip_2"]);
        }
        wb(&mut h).panels.import.create.choose_file = true;
        h.run_steps(2);
    } else {
        eprintln!(
            "skipping the talking_heads part: {} is absent",
            th.display()
        );
    }

    // A synthetic speaker: the files `corpus synth` writes with the same settings, opened.
    {
        let f = &mut wb(&mut h).panels.import.create;
        f.synth.stories = 2;
        f.synth.story_seconds = 6.0;
        f.synth.seed = 5;
        f.synth.video = false;
    }
    let syn = d.join("syn");
    press_and_answer(
        &mut h,
        "Generate into a folder…",
        Pick::SynthFolder,
        syn.clone(),
    );
    settle_ok(&mut h);
    assert_eq!(
        wb(&mut h).state.ws.corpus_path(),
        Some(syn.join("corpus.json"))
    );
    assert_eq!(loaded_ids(&mut h), ["story1", "story2"]);
    let by_cli = d.join("syn_cli");
    cli(&[
        "corpus".as_ref(),
        "synth".as_ref(),
        "--out".as_ref(),
        by_cli.as_os_str(),
        "--stories".as_ref(),
        "2".as_ref(),
        "--story-seconds".as_ref(),
        "6".as_ref(),
        "--seed".as_ref(),
        "5".as_ref(),
        "--no-video".as_ref(),
    ]);
    let (gui_files, cli_files) = (tree(&syn), tree(&by_cli));
    assert_eq!(
        gui_files.keys().collect::<Vec<_>>(),
        cli_files.keys().collect::<Vec<_>>()
    );
    assert!(gui_files == cli_files, "the same bytes as `corpus synth`");

    // Without a dialog: a new folder in the workspace's corpora folder, opened.
    wb(&mut h).panels.import.create.choose_file = false;
    h.run_steps(2);
    h.get_by_label("Generate").click();
    h.run_steps(2);
    settle_ok(&mut h);
    let default = d.join("corpora/synthetic-seed5");
    assert_eq!(
        wb(&mut h).state.ws.corpus_path(),
        Some(default.join("corpus.json"))
    );
    assert!(
        tree(&default) == cli_files,
        "the same bytes as `corpus synth`"
    );
    wb(&mut h).panels.import.create.choose_file = true;
    h.run_steps(2);

    // Into a folder that is not empty, or a link to an empty one: refused, and the folders and the
    // open corpus stay as they were.
    press_and_answer(
        &mut h,
        "Generate into a folder…",
        Pick::SynthFolder,
        syn.clone(),
    );
    settle(&mut h);
    the_error(&mut h, "is not empty");
    assert!(tree(&syn) == gui_files);
    let (empty, link) = (d.join("empty"), d.join("link"));
    std::fs::create_dir(&empty).unwrap();
    std::os::unix::fs::symlink(&empty, &link).unwrap();
    press_and_answer(
        &mut h,
        "Generate into a folder…",
        Pick::SynthFolder,
        link.clone(),
    );
    settle(&mut h);
    the_error(&mut h, "is a symbolic link");
    assert!(std::fs::read_link(&link).unwrap() == empty);
    assert_eq!(std::fs::read_dir(&empty).unwrap().count(), 0);
    assert_eq!(loaded_ids(&mut h), ["story1", "story2"]);

    // Cancelled while generating, into a new name and into an existing empty folder: afterwards the
    // name is still free and the folder still empty, nothing is left beside them, and the open corpus
    // stays.
    {
        let f = &mut wb(&mut h).panels.import.create;
        f.synth.stories = 20;
        f.synth.story_seconds = 30.0;
    }
    let names_before = tree(d).len();
    for target in [d.join("cancelled"), empty.clone()] {
        press_and_answer(
            &mut h,
            "Generate into a folder…",
            Pick::SynthFolder,
            target.clone(),
        );
        assert!(wb(&mut h).jobs.is_busy("new corpus"));
        wb(&mut h).jobs.cancel_key("new corpus");
        settle_ok(&mut h);
        if target == empty {
            assert_eq!(std::fs::read_dir(&empty).unwrap().count(), 0);
        } else {
            assert!(!target.exists(), "nothing at {}", target.display());
        }
        assert_eq!(tree(d).len(), names_before, "no files left behind");
        assert_eq!(loaded_ids(&mut h), ["story1", "story2"]);
    }
}

/// "Workspace → Open recent": the workspaces opened and saved, most recent first, kept for the next
/// window; a missing one is greyed out and does nothing; clicking another opens it.
#[test]
fn recent_workspaces_are_kept_listed_and_opened() {
    use headgesture::app::Options;
    use headgesture::app::panels::Pick;
    use headgesture::app::recent::Recent;
    use headgesture::app::workbench::Action;
    if gpu_or_skip().is_none() {
        return;
    }
    let (dir, ws_path) = workspace_copy();
    let recent = dir.path().join("data/recent.json");
    let opts = |start| Options {
        start,
        analyse: false,
        recent_file: Some(recent.clone()),
        ..Options::default()
    };
    let listed = || Recent::load(Some(recent.clone())).0.entries().to_vec();
    let mut h = harness_with(opts(Start::File(ws_path.clone())), SIZE);
    settle(&mut h);
    assert_eq!(listed(), std::slice::from_ref(&ws_path), "opened");
    let copy = dir.path().join("copy.json");
    wb(&mut h)
        .state
        .actions
        .push(Action::Picked(Pick::SaveWorkspaceAs, copy.clone()));
    h.run_steps(3);
    assert_eq!(listed(), [copy.clone(), ws_path.clone()], "saved as");
    drop(h);

    // One that has gone since, listed first.
    let gone = dir.path().join("gone.json");
    assert_eq!(Recent::load(Some(recent.clone())).0.add(&gone), None);
    let mut h = harness_with(opts(Start::File(copy.clone())), SIZE);
    settle(&mut h);
    assert_eq!(listed(), [copy.clone(), gone.clone(), ws_path.clone()]);
    let open_menu = |h: &mut Bench<'_>| {
        h.get_by_label("Workspace").click();
        h.run_steps(2);
        h.get_by_label_contains("Open recent").hover();
        h.run_steps(2);
    };
    open_menu(&mut h);
    h.get_by_label_contains("gone.json").click();
    h.run_steps(3);
    assert_eq!(wb(&mut h).state.ws.path.as_deref(), Some(copy.as_path()));
    assert!(wb(&mut h).state.actions.is_empty());
    if h.query_by_label_contains("gone.json").is_none() {
        open_menu(&mut h);
    }
    h.get_by_label_contains("workspace.json").click();
    settle_ok(&mut h);
    assert_eq!(
        wb(&mut h).state.ws.path.as_deref(),
        Some(ws_path.as_path()),
        "opened from the list"
    );
    assert_eq!(listed(), [ws_path.clone(), copy.clone(), gone.clone()]);
    // Another window lists a workspace meanwhile; Ctrl+S here puts this one first again, above it.
    let other = dir.path().join("other.json");
    assert_eq!(Recent::load(Some(recent.clone())).0.add(&other), None);
    wb(&mut h).state.ws.file.params.stage1.m_max = 11;
    h.run_steps(2);
    h.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::S);
    h.run_steps(2);
    assert!(!wb(&mut h).state.ws.is_dirty(), "saved");
    assert_eq!(listed(), [ws_path, other, copy, gone]);
}

/// The Cancel of the status bar stops a long job, and the status line then says which job it stopped
/// and that it was cancelled (a cancelled job has no result and no error to show otherwise). Only frames
/// are stepped after the click, as the window would run them (not `pump`, which would also record the
/// "cancelled" line itself).
#[test]
fn a_cancel_says_so_in_the_status_line() {
    use std::time::Instant;
    if gpu_or_skip().is_none() {
        return;
    }
    let (dir, ws) = workspace_copy();
    let mut h = harness(Start::File(ws), SIZE);
    settle(&mut h);
    let corpus_before = wb(&mut h).state.ws.corpus_path();
    nav(&mut h, Panel::Import);
    h.get_by_label("Create a corpus").click();
    h.run_steps(3);
    // A synthetic speaker far too long to finish before the Cancel: 50 stories (the most the form's
    // field keeps) of 5 minutes' speech, about 10 s on two cores; a Cancel stops it within a story.
    {
        let f = &mut wb(&mut h).panels.import.create;
        f.choose_file = false;
        f.synth.stories = 50;
        f.synth.story_seconds = 300.0;
        f.synth.seed = 11;
        f.synth.video = false;
    }
    h.run_steps(2);
    assert_eq!(wb(&mut h).jobs.pending(), 0, "no job runs before Generate");
    h.get_by_label("Generate").click();
    h.run_steps(3);
    let out = dir.path().join("corpora/synthetic-seed11");
    let name = format!("Generating a synthetic speaker in {}", out.display());
    // Still running: the status bar shows the job with its Cancel (the only one).
    let names: Vec<String> = wb(&mut h)
        .jobs
        .status()
        .iter()
        .map(|s| s.name.clone())
        .collect();
    assert_eq!(names, std::slice::from_ref(&name), "the generation runs");
    // The job's text changes length with its stage and counts; the Cancel comes before it, so that it
    // stays where the eye found it (after the text it jumped 230 points right when the first stage
    // appeared, and a click aimed at it missed).
    let t0 = Instant::now();
    while h.query_by_label_contains(&format!("{name} — ")).is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "the status bar shows no progress of {name:?}"
        );
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(wb(&mut h).jobs.is_busy("new corpus"), "still running");
    let cancel = h.get_by_label("Cancel").rect();
    let text = h.get_by_label_contains(&format!("{name} — ")).rect();
    assert!(
        cancel.max.x <= text.min.x,
        "the Cancel comes before the job's text: {cancel:?}, text {text:?}"
    );
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert!(
        !wb(&mut h).jobs.is_busy("new corpus"),
        "the Cancel reached the job: {:?}",
        wb(&mut h).jobs.status()
    );
    let t0 = Instant::now();
    while wb(&mut h).jobs.pending() > 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the cancelled generation has not stopped after 30 s: {:?}",
            wb(&mut h)
                .jobs
                .status()
                .iter()
                .map(|s| (s.name.clone(), s.cancelling))
                .collect::<Vec<_>>()
        );
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(20));
    }
    h.run_steps(2);
    // It was cancelled, not finished: nothing was opened and nothing is left where it wrote.
    assert!(
        wb(&mut h).jobs.errors().is_empty(),
        "a cancel is not an error: {:?}",
        wb(&mut h).jobs.errors()
    );
    assert_eq!(wb(&mut h).state.ws.corpus_path(), corpus_before);
    assert!(!out.exists(), "nothing at {}", out.display());
    let hidden: Vec<_> = std::fs::read_dir(out.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".synthetic-seed11.synth-"))
        .collect();
    assert!(
        hidden.is_empty(),
        "the cancelled run's folder is removed: {hidden:?}"
    );
    let expected = format!("{name}: cancelled");
    let line = wb(&mut h).status_line();
    assert_eq!(
        line, expected,
        "the status line says what the Cancel stopped"
    );
    assert!(
        h.query_by_label(&expected).is_some(),
        "the status bar shows {expected:?}"
    );
}

/// A story with one video (not a stereo pair) shows one view, named as such and as wide as the panel,
/// with no empty "right camera" beside it; the hints say "the view", name the Track button as it reads,
/// and, once tracked, explain the tracker's reference frame.
#[test]
fn a_single_video_story_tracks_in_one_full_width_view() {
    use headgesture::corpus::{Manifest, Motion};
    if gpu_or_skip().is_none() || !headgesture::video::ffmpeg_available() {
        eprintln!("skipping: needs the GPU adapter and ffmpeg (video stories)");
        return;
    }
    // story1's left video becomes the story's one video (`"kind": "video"`).
    let (dir, ws_path) = workspace_copy();
    let manifest_path = dir.path().join("corpus/corpus.json");
    let mut m: Manifest =
        serde_json::from_str(&std::fs::read_to_string(&manifest_path).unwrap()).unwrap();
    assert_eq!(m.stories[0].id, "story1");
    let Motion::Stereo { left, rate_hz, .. } = m.stories[0].motion.clone() else {
        panic!("story1 is a stereo pair: {:?}", m.stories[0].motion)
    };
    m.stories[0].motion = Motion::Video {
        path: left,
        intrinsics: None,
        rate_hz,
    };
    m.save(&manifest_path).unwrap();

    // What the Tracking panel paints (not AccessKit labels): the texts, and the black view rectangles.
    fn painted(h: &Bench<'_>) -> (Vec<String>, Vec<egui::Rect>) {
        fn walk(s: &egui::Shape, texts: &mut Vec<String>, views: &mut Vec<egui::Rect>) {
            match s {
                egui::Shape::Vec(v) => v.iter().for_each(|s| walk(s, texts, views)),
                egui::Shape::Text(t) => texts.push(t.galley.text().to_owned()),
                egui::Shape::Rect(r)
                    if r.fill == egui::Color32::BLACK
                        && r.rect.width() > 100.0
                        && r.rect.height() > 100.0 =>
                {
                    views.push(r.rect)
                }
                _ => {}
            }
        }
        let (mut texts, mut views) = (Vec::new(), Vec::new());
        for c in &h.output().shapes {
            walk(&c.shape, &mut texts, &mut views);
        }
        (texts, views)
    }
    let one_full_width_view = |h: &mut Bench<'_>| {
        assert!(
            h.query_by_label("the camera (a single video)").is_some(),
            "the one view is named as such"
        );
        for text in ["right camera", "left camera"] {
            assert!(h.query_by_label(text).is_none(), "no {text:?} view");
        }
        let (texts, views) = painted(h);
        assert!(
            !texts.iter().any(|t| t.contains("no video for this view")),
            "no empty view: {texts:?}"
        );
        // The rest of the window beside the panel list, less margins, is the view's.
        let central = SIZE[0] - headgesture::app::workbench::PANEL_LIST_WIDTH;
        assert!(
            views.len() == 1 && views[0].width() > 0.9 * central,
            "one view, about {central} points wide: {views:?}"
        );
    };

    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let v = w.state.session.stories[0].video.as_ref().expect("a video");
        assert!(v.right.is_none(), "story1 has one video: {v:?}");
    }
    nav(&mut h, Panel::Tracking);
    h.run_steps(3);
    one_full_width_view(&mut h);
    // Not tracked yet (the workspace's angles are the true ones): the hint names the Track button.
    assert!(h.query_by_label("▶ Track this story").is_some());
    let hint = "drawn on the view by a tracking run of this workbench or of the CLI \
                (▶ Track this story, above;";
    assert!(h.query_by_label_contains(hint).is_some(), "{hint}");
    drop(h);

    // Tracked into the corpus (as `headgesture track --corpus` writes it, with a details CSV): the
    // button reads "Track again", and the note explains the angles' reference frame.
    let mut file = WorkspaceFile::load(&ws_path).unwrap();
    assert!(file.tracked.remove("story1").is_some());
    file.save(&ws_path).unwrap();
    track_story1_into(
        &dir.path().join("corpus"),
        &[(0, "reference", "32 24 10 14 5", "30.5 20.25")],
    );
    let mut h = harness(Start::File(ws_path), SIZE);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let a = w.state.session.stories[0].angles.as_ref().expect("angles");
        assert!(a.source.contains("tracked/story1.csv"), "{}", a.source);
    }
    nav(&mut h, Panel::Tracking);
    h.run_steps(3);
    one_full_width_view(&mut h);
    assert!(h.query_by_label("▶ Track again").is_some());
    for note in [
        "On the view: the fitted face ellipse",
        "in the tracker's reference frame",
    ] {
        assert!(h.query_by_label_contains(note).is_some(), "{note}");
    }
}

/// On a desktop without a file chooser (a bare X session), every file dialog asks for a typed path
/// instead: the typed path is taken in the workspace's folder and arrives as the dialog's answer would
/// (here: open another workspace, then save it as a new one), a missing file is named before the button
/// is pressed and cannot be opened, and Cancel asks nothing more.
#[test]
fn without_a_file_chooser_a_typed_path_stands_in_for_the_dialog() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (dir, ws_path) = workspace_copy();
    let other = other_workspace(&ws_path);
    let mut h = harness(Start::File(ws_path.clone()), SIZE);
    settle(&mut h);
    // As after a dialog that could not open (the tests' dialogs never open).
    wb(&mut h).state.no_file_chooser = true;
    let menu = |h: &mut Bench<'_>, item: &str| {
        h.get_by_label("Workspace").click();
        h.run_steps(2);
        h.get_by_label(item).click();
        h.run_steps(2);
        run_until(h, |h| !wb(h).jobs.is_busy("dialog"));
        h.run_steps(2);
    };
    let path_field = |h: &mut Bench<'_>, text: &str| {
        h.get_by_label("Path").focus();
        h.run_steps(1);
        h.get_by_label("Path").type_text(text);
        h.run_steps(2);
    };

    // Open…: a missing file is named, and its Open does nothing.
    menu(&mut h, "Open…");
    assert!(
        h.query_by_label("Type a path").is_some(),
        "the prompt opens"
    );
    path_field(&mut h, "nope.json");
    let missing = dir.path().join("nope.json");
    assert!(
        h.query_by_label(&format!("no such file: {}", missing.display()))
            .is_some(),
        "the missing file is named"
    );
    h.get_by_label("Open").click();
    h.run_steps(3);
    assert!(h.query_by_label("Type a path").is_some(), "still asking");
    assert_eq!(wb(&mut h).state.ws.path.as_deref(), Some(ws_path.as_path()));
    h.get_by_label("Cancel").click();
    h.run_steps(3);
    assert!(h.query_by_label("Type a path").is_none(), "cancelled");
    assert!(wb(&mut h).state.path_prompt.is_none());

    // Escape cancels too, as in a native dialog.
    menu(&mut h, "Open…");
    assert!(h.query_by_label("Type a path").is_some());
    h.key_press(egui::Key::Escape);
    h.run_steps(3);
    assert!(wb(&mut h).state.path_prompt.is_none(), "Escape cancels");

    // A relative path, in the workspace's folder; Enter in the field opens it as the button would.
    menu(&mut h, "Open…");
    path_field(&mut h, "other.json");
    h.key_press(egui::Key::Enter);
    settle_ok(&mut h);
    assert_eq!(
        wb(&mut h).state.ws.path.as_deref(),
        Some(other.as_path()),
        "opened the typed workspace"
    );
    assert_eq!(wb(&mut h).state.ws.file.params.stage1.m_max, 9);

    // Save as…: the proposed name is there to edit; a new name writes a new workspace.
    menu(&mut h, "Save as…");
    assert_eq!(
        wb(&mut h)
            .state
            .path_prompt
            .as_ref()
            .map(|p| p.text.clone()),
        Some("workspace.json".to_owned()),
        "the proposed file name"
    );
    assert!(
        h.query_by_label_contains("exists and will be replaced")
            .is_some(),
        "an existing file is said to be replaced"
    );
    wb(&mut h).state.path_prompt.as_mut().unwrap().text.clear();
    h.run_steps(1);
    path_field(&mut h, "saved copy.json");
    h.get_by_label("Save").click();
    settle_ok(&mut h);
    let saved = dir.path().join("saved copy.json");
    assert_eq!(WorkspaceFile::load(&saved).unwrap().params.stage1.m_max, 9);
    assert_eq!(wb(&mut h).state.ws.path.as_deref(), Some(saved.as_path()));
    assert!(h.query_by_label("Type a path").is_none());
}

/// With two jobs running, neither Cancel moves while the texts before them change length with every
/// progress report (each text has a fixed share of the status bar, cut short, whole on hover), and
/// each Cancel stops its own job.
#[test]
fn the_status_bar_cancels_stay_put_while_two_jobs_report() {
    use headgesture::app::jobs::apply;
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let mut h = harness(Start::File(ws), SIZE);
    settle(&mut h);
    // Two jobs whose counts grow by a digit at every report, until cancelled.
    for (key, name) in [("fake-a", "First long job"), ("fake-b", "Second long job")] {
        wb(&mut h).jobs.spawn(key, name, |ctl| {
            let mut done = 1u64;
            while !ctl.is_cancelled() {
                ctl.report("counting", done, u64::MAX);
                done = done.saturating_mul(10);
                std::thread::sleep(Duration::from_millis(15));
            }
            ctl.check()?;
            Ok(apply(|_| Ok(())))
        });
    }
    let cancels = |h: &mut Bench<'_>| -> Vec<egui::Rect> {
        h.query_all_by_label("Cancel").map(|n| n.rect()).collect()
    };
    h.run_steps(3);
    let first = cancels(&mut h);
    assert_eq!(first.len(), 2, "two Cancels: {first:?}");
    let mut texts = std::collections::BTreeSet::new();
    for _ in 0..12 {
        std::thread::sleep(Duration::from_millis(40));
        h.run_steps(1);
        let now = cancels(&mut h);
        for (a, b) in first.iter().zip(&now) {
            assert!(
                (a.min - b.min).length() < 0.5,
                "a Cancel moved while the counts grew: {first:?} → {now:?}"
            );
        }
        for s in wb(&mut h).jobs.status() {
            texts.insert(format!("{:?}", s.progress.as_ref().map(|p| p.done)));
        }
    }
    assert!(texts.len() > 4, "the counts changed meanwhile: {texts:?}");
    // The left one is the newest job's (the second); each Cancel stops its own.
    let left = h
        .query_all_by_label("Cancel")
        .min_by(|a, b| a.rect().min.x.total_cmp(&b.rect().min.x))
        .unwrap();
    left.click();
    h.run_steps(2);
    assert!(!wb(&mut h).jobs.is_busy("fake-b"), "the newest job stopped");
    assert!(wb(&mut h).jobs.is_busy("fake-a"), "the other runs on");
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    run_until(&mut h, |h| wb(h).jobs.pending() == 0);
}
