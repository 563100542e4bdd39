//! The workbench's analysis panels in egui_kittest (headless wgpu on lavapipe) on the small synthetic
//! workspace: the background analysis fills Patterns, Segments and Joint model with what the core's
//! `analysis::analyze` gives on the same corpus (run here independently, from the manifest and the true
//! angle files); a pattern name reaches the saved model and TextGrid; clicking another M on the α/β plot
//! chooses it and retrains Stages I and II; Synthesis gives one frame per video frame of the speech;
//! Table 1 gives what `evaluate_corpus` gives; cancelling Stage I stops it and Run analysis restarts it;
//! an impossible M range fails once, with the reason in the panel; a reopened workspace reloads its
//! trained model without Stage I, and a corrupt or stale saved model is named and the analysis re-runs.
//! Skips when there is no GPU adapter.

#![cfg(feature = "gui")]

mod gui_support;
mod render_support;

use std::time::{Duration, Instant};

use egui_kittest::kittest::Queryable;
use gui_support::*;
use headgesture::analysis::{self, AnalysisModel, Choices};
use headgesture::app::workbench::Options;
use headgesture::app::{Panel, Start, engine};
use headgesture::corpus::{AngleFormat, Corpus, Motion};
use headgesture::progress::Control;
use render_support::video::{decode_frame, ffmpeg_tools_or_skip, pane_difference, probe};

const SIZE: [f32; 2] = [1280.0, 800.0];

/// The CLI's analysis of the workspace's corpus, built here without the workbench: the manifest with the
/// video stories' motion replaced by their true angle files, the workspace's parameters.
fn reference_model(ws_path: &std::path::Path) -> (AnalysisModel, analysis::CorpusData) {
    let file = headgesture::app::workspace::WorkspaceFile::load(ws_path).expect("workspace");
    let corpus = true_angle_corpus(ws_path);
    let params = engine::analysis_params(&file);
    let data = analysis::load_corpus_data(&corpus, &params.prosody, &Control::none()).unwrap();
    let model = analysis::analyze_data(&data, &params, Choices::default(), &Control::none())
        .expect("reference analysis");
    (model, data)
}

/// The workspace's corpus manifest with every video story's motion replaced by its true angle file.
fn true_angle_corpus(ws_path: &std::path::Path) -> Corpus {
    let dir = ws_path.parent().unwrap();
    let mut corpus = Corpus::load(&dir.join("corpus/corpus.json")).expect("corpus");
    for s in &mut corpus.manifest.stories {
        if !matches!(s.motion, Motion::Angles { .. }) {
            s.motion = Motion::Angles {
                path: dir
                    .join(format!("corpus/truth/{}/angles.csv", s.id))
                    .display()
                    .to_string(),
                format: AngleFormat::HeadGesture,
                rate_hz: None,
            };
        }
    }
    corpus
}

/// The panel shows each text as often as it occurs in `texts` (both streams may have the same M).
fn assert_shows_each(h: &Bench<'_>, texts: &[String]) {
    for text in texts {
        let expected = texts.iter().filter(|t| *t == text).count();
        assert_eq!(
            h.query_all_by_label(text).count(),
            expected,
            "Patterns shows {text:?}"
        );
    }
}

fn analysing(start: Start) -> Bench<'static> {
    harness_with(
        Options {
            start,
            analyse: true,
            ..Options::default()
        },
        SIZE,
    )
}

#[test]
fn the_analysis_fills_patterns_segments_and_joint_model() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let (reference, data) = reference_model(&ws);
    let mut h = analysing(Start::File(ws.clone()));
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        assert!(w.state.analysis.joint.is_some(), "Stage II ran");
    }
    let [mg, mp, mj] = reference.pattern_counts();
    // Patterns: the chosen M of each stream, as the reference chose it.
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    let texts = [
        format!(
            "M = {mg} (suggested {})",
            reference.gesture.sweep.suggestion.m
        ),
        format!(
            "M = {mp} (suggested {})",
            reference.prosody.sweep.suggestion.m
        ),
    ];
    assert_shows_each(&h, &texts);
    assert!(
        h.query_by_label("Pattern trajectories, mean ± std")
            .is_some()
    );
    // Segments: pattern G1 lists as many segments as the reference's decoding has of branch 0, over the
    // training stories (from the model) and the test story (decoded with the reference's Λg).
    let mut g1 = reference
        .labels
        .iter()
        .flat_map(|l| &l.gesture_segments)
        .filter(|s| s.branch == 0)
        .count();
    for story in &data.stories {
        if reference.labels.iter().all(|l| l.id != story.id) {
            let d = reference.lambda_g().decode(&story.gesture).unwrap();
            g1 += d.segments.iter().filter(|s| s.branch == 0).count();
        }
    }
    assert!(g1 > 0);
    nav(&mut h, Panel::Segments);
    h.run_steps(3);
    let text = format!("G1: {g1} segments");
    assert!(h.query_by_label(&text).is_some(), "Segments shows {text:?}");
    let rows = wb(&mut h)
        .state
        .analysis
        .gesture
        .as_ref()
        .unwrap()
        .segments_of(0)
        .count();
    assert_eq!(rows, g1);
    // Selecting a segment plays it.
    h.get_by_label("1").click();
    h.run_steps(3);
    assert!(wb(&mut h).player.is_playing());
    // Any cell of a row selects it, not only its number: the first row's start time.
    let (first, start) = {
        let g = wb(&mut h).state.analysis.gesture.clone().unwrap();
        let (i, s) = g.segments_of(0).next().unwrap();
        (
            i,
            headgesture::app::playback::clock(s.start as f64 / g.rate_hz),
        )
    };
    wb(&mut h).panels.segments.selected = None;
    h.run_steps(1);
    h.get_by_label(&start).click();
    h.run_steps(3);
    assert_eq!(wb(&mut h).panels.segments.selected, Some(first));
    // Naming G1 "Nod" (the Segments panel's text field) renames it everywhere.
    wb(&mut h)
        .state
        .ws
        .file
        .labels
        .gesture
        .insert(0, "Nod".into());
    h.run_steps(3);
    let text = format!("Nod: {g1} segments");
    assert!(h.query_by_label(&text).is_some(), "Segments shows {text:?}");
    // Joint model: M of Γgp and one emission row per state.
    nav(&mut h, Panel::Joint);
    h.run_steps(3);
    let text = format!(
        "M = {mj} (suggested {}), {} states per branch",
        reference.joint.sweep.suggestion.m, reference.params.joint_states
    );
    assert!(h.query_by_label(&text).is_some(), "Joint shows {text:?}");
    let j = wb(&mut h).state.analysis.joint.clone().unwrap();
    assert_eq!(
        j.gesture_emissions.len(),
        mj * reference.params.joint_states
    );
    assert_eq!(j.gesture_emissions[0].len(), mg);
    assert_eq!(j.prosody_emissions[0].len(), mp);
    // Saving: the model file the CLI reads, with the name, and a TextGrid whose gesture tier has it.
    h.get_by_label("💾 Save model and TextGrids").click();
    settle_ok(&mut h);
    let dir = ws.parent().unwrap();
    let saved = AnalysisModel::load(&dir.join("models/analysis.json")).expect("saved model");
    assert_eq!(saved.names.gesture[0], "Nod");
    assert_eq!(saved.pattern_counts(), reference.pattern_counts());
    let id = &saved.labels[0].id;
    let text = std::fs::read_to_string(dir.join(format!("exports/{id}.TextGrid"))).unwrap();
    let grid = headgesture::export::textgrid::TextGrid::parse(&text).unwrap();
    let gesture = grid.tiers.iter().find(|t| t.name == "gesture").unwrap();
    let nods = gesture.intervals.iter().filter(|i| i.text == "Nod").count();
    // One interval per run of frames labelled G1 (back-to-back segments of a pattern form one run).
    let g = &saved.labels[0].gesture;
    let expected = (0..g.len())
        .filter(|&k| g[k] == 0 && (k == 0 || g[k - 1] != 0))
        .count();
    assert!(expected > 0);
    assert_eq!(nods, expected);
    // Saving again replaces the workspace's own model: nothing is set aside as another's.
    h.get_by_label("💾 Save model and TextGrids").click();
    settle_ok(&mut h);
    let recorded = headgesture::app::workspace::WorkspaceFile::load(&ws).unwrap();
    assert_eq!(
        recorded.models.analysis.as_deref(),
        Some("models/analysis.json")
    );
    let aside: Vec<_> = std::fs::read_dir(dir.join("models"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("replaced") || n.contains("unreadable"))
        .collect();
    assert!(aside.is_empty(), "{aside:?}");
    // A TextGrid that cannot be written (a folder holds its name) after the model was saved over one
    // the workspace no longer records: the error names it, the status bar still says the model was
    // saved and where the other was kept, and the saved model is recorded (the next export sets
    // nothing more aside).
    let last = saved.labels.last().unwrap().id.clone();
    let blocked = dir.join(format!("exports/{last}.TextGrid"));
    std::fs::remove_file(&blocked).unwrap();
    std::fs::create_dir(&blocked).unwrap();
    wb(&mut h).state.ws.file.models.analysis = None;
    save_as_the_workbench_does(&mut h);
    h.get_by_label("💾 Save model and TextGrids").click();
    h.run_steps(2);
    settle(&mut h);
    let errors: Vec<String> = wb(&mut h)
        .jobs
        .errors()
        .iter()
        .map(|e| e.message.clone())
        .collect();
    assert!(
        errors.len() == 1 && errors[0].contains(&format!("{last}.TextGrid")),
        "{errors:?}"
    );
    let said = wb(&mut h)
        .state
        .messages
        .last()
        .cloned()
        .unwrap_or_default();
    let n = saved.labels.len();
    assert!(
        said.contains(&format!("{} of {n} TextGrid(s)", n - 1))
            && said.contains("failed")
            && said.contains("analysis.replaced.json"),
        "{said}"
    );
    assert_eq!(
        wb(&mut h).state.ws.file.models.analysis.as_deref(),
        Some("models/analysis.json")
    );
    std::fs::remove_dir(&blocked).unwrap();
    wb(&mut h).jobs.clear_errors();
    h.get_by_label("💾 Save model and TextGrids").click();
    settle_ok(&mut h);
    assert!(blocked.is_file());
    let aside = std::fs::read_dir(dir.join("models"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("replaced"))
        .count();
    assert_eq!(aside, 1, "only the one set aside above");
}

/// Frame `k` (the middle frame, or the one where the two series differ most) of the side-by-side
/// `clip` shows, left and right, head `mesh_l` / `mesh_r` in the poses of `series` at the clock of
/// `series[clock]` (seen at camera `yaw_deg`): each pane is close to a reference render of that pose
/// and much closer to it than to a render with the two series swapped.
fn assert_heads_match(
    clip: &std::path::Path,
    series: [&headgesture::gesture::angles::HeadAngles; 2],
    clock: usize,
    mesh_l: &headgesture::render::MeshHandle,
    mesh_r: &headgesture::render::MeshHandle,
    yaw_deg: f32,
) {
    use headgesture::render::clip::at_time_of;
    use headgesture::render::{Gpu, HeadView, OffscreenRenderer, side_by_side};
    let c = series[clock];
    let pose = |i: usize, k: usize| at_time_of(series[i], k, c.rate_hz);
    let gap = |k: usize| {
        let (a, b) = (pose(0, k), pose(1, k));
        (0..3).map(|j| (a[j] - b[j]).abs()).fold(0.0, f64::max)
    };
    let k = (0..c.len())
        .max_by(|&x, &y| gap(x).total_cmp(&gap(y)))
        .unwrap();
    assert!(gap(k) > 5.0, "the series differ somewhere ({}°)", gap(k));
    let frame = decode_frame(clip, k);
    let mut r = OffscreenRenderer::new(Gpu::headless().unwrap(), 320, 120).unwrap();
    let rects = side_by_side(2, 320, 120);
    let view = |m: &headgesture::render::MeshHandle, a: [f64; 3]| {
        let mut v = HeadView::new(m.clone()).with_angles(a);
        v.camera = v.camera.orbit(yaw_deg, 0.0);
        v
    };
    let right = r
        .render_image(&[
            (view(mesh_l, pose(0, k)), rects[0]),
            (view(mesh_r, pose(1, k)), rects[1]),
        ])
        .unwrap();
    let swapped = r
        .render_image(&[
            (view(mesh_l, pose(1, k)), rects[0]),
            (view(mesh_r, pose(0, k)), rects[1]),
        ])
        .unwrap();
    for (x0, x1) in [(0, 160), (160, 320)] {
        let (good, bad) = (
            pane_difference(&frame, &right, x0, x1),
            pane_difference(&frame, &swapped, x0, x1),
        );
        eprintln!(
            "{}: frame {k}, columns {x0}..{x1}: {good:.2} (swapped {bad:.2})",
            clip.display()
        );
        assert!(good < 3.0 && good < 0.5 * bad, "{good} vs {bad}");
    }
}

/// The Synthesis panel's save buttons, with the dialog's answer given as the chosen file: the angle CSV,
/// the BVH (Head joint = [θ, −φ, −ψ] per frame), the glTF (the bytes `export gltf` writes for the head
/// the panel shows) and the video (recorded and synthesized heads side by side, one frame per synthesized
/// frame, with the speech); a save over the speech file is refused and leaves it as it was.
fn saves_the_synthesized_motion_in_every_format(h: &mut Bench<'_>, ws: &std::path::Path) {
    use headgesture::app::motion::MotionFormat;
    use headgesture::app::panels::Pick;
    use headgesture::app::workbench::Action;
    // Without a dialog: a new name in the workspace's exports folder each time.
    let s = wb(h).state.analysis.synthesis.clone().expect("synthesized");
    let stem = s.wav.file_stem().unwrap().to_string_lossy().into_owned();
    let exports = ws.parent().unwrap().join("exports");
    for _ in 0..2 {
        h.get_by_label(&MotionFormat::AnglesCsv.button(false))
            .click();
        h.run_steps(2);
        settle_ok(h);
    }
    for name in [
        format!("{stem}.synth-seed{}.csv", s.seed),
        format!("{stem}.synth-seed{}-2.csv", s.seed),
    ] {
        let back = headgesture::gesture::angles::HeadAngles::read_csv(&exports.join(&name))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(back.len(), s.synthesized.len());
    }
    wb(h).panels.synthesis.choose_file = true;
    h.run_steps(2);
    for f in MotionFormat::ALL {
        assert!(
            h.query_by_label(&f.button(true)).is_some(),
            "{:?} button",
            f
        );
    }
    let out = ws.parent().unwrap().join("saved");
    std::fs::create_dir(&out).unwrap();
    let n = s.synthesized.len();
    wb(h).panels.synthesis.video_size = [160, 120];
    let video = ffmpeg_tools_or_skip();
    // Each button captures the export and opens a save dialog (in the harness, one that answers
    // "cancelled" at once); its answer is given as a dialog would, a name without extension.
    for f in MotionFormat::ALL {
        if f == MotionFormat::Video && !video {
            continue;
        }
        h.get_by_label(&f.button(true)).click();
        h.run_steps(2);
        assert!(wb(h).panels.synthesis.pending.is_some(), "{f:?} pressed");
        wb(h).state.actions.push(Action::Picked(
            Pick::SynthesisExport(f),
            out.join(format!("motion_{:?}", f)),
        ));
        h.run_steps(2);
    }
    settle(h);
    assert!(wb(h).jobs.errors().is_empty(), "{:?}", wb(h).jobs.errors());
    // The CSV: the synthesized angles at the gesture rate (6 decimals).
    let csv = headgesture::gesture::angles::HeadAngles::read_csv(&out.join("motion_AnglesCsv.csv"))
        .unwrap();
    assert_eq!(csv.rate_hz, s.synthesized.rate_hz);
    assert_eq!(csv.len(), n);
    for (a, b) in csv.deg.iter().zip(&s.synthesized.deg) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= 5e-7, "{a:?} vs {b:?}");
        }
    }
    // The BVH: one motion line per frame; the Head joint's channels are θ, −φ, −ψ.
    let bvh = std::fs::read_to_string(out.join("motion_Bvh.bvh")).unwrap();
    assert!(bvh.contains(&format!("Frames: {n}\n")), "frame count");
    let motion: Vec<Vec<f64>> = bvh
        .split("Frame Time:")
        .nth(1)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(motion.len(), n);
    for (m, e) in motion.iter().zip(&s.synthesized.deg) {
        for (got, want) in m[6..9].iter().zip([e[0], -e[1], -e[2]]) {
            assert!((got - want).abs() <= 5e-6, "{got} vs {want}");
        }
    }
    // The glTF: what `export gltf` writes for the series and the panel's head.
    let glb_path = out.join("motion_Gltf.glb");
    let mesh = wb(h).heads.as_ref().expect("renderer").a.clone();
    let want = headgesture::export::gltf::to_glb(&s.synthesized, mesh.mesh(), &glb_path).unwrap();
    assert!(std::fs::read(&glb_path).unwrap() == want, "the glb bytes");
    if video {
        let clip = out.join("motion_Video.mp4");
        let p = probe(&clip).unwrap();
        assert!(
            p.contains(&format!(
                "codec_type=video|width=320|height=120|nb_frames={n}"
            )),
            "{p}"
        );
        assert!(p.contains("codec_type=audio"), "{p}");
        // The recorded head on the left, the synthesized one on the right, at the synthesized clock.
        let recorded = s.original.as_ref().unwrap();
        assert_heads_match(&clip, [recorded, &s.synthesized], 1, &mesh, &mesh, 0.0);
    }
    // Nothing else (no temporary file) is left in the folder.
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), if video { 4 } else { 3 }, "{names:?}");
    // A save over a file the workspace reads (the story's true angles) is refused, and the file is as
    // it was. (A CSV saved as `audio.wav` becomes `audio.wav.csv`, so the speech cannot be hit.)
    let story = s.story.clone().expect("the test story's speech");
    let truth = ws
        .parent()
        .unwrap()
        .join(format!("corpus/truth/{story}/angles.csv"));
    let before = std::fs::read(&truth).unwrap();
    h.get_by_label(&MotionFormat::AnglesCsv.button(true))
        .click();
    h.run_steps(2);
    wb(h).state.actions.push(Action::Picked(
        Pick::SynthesisExport(MotionFormat::AnglesCsv),
        truth.clone(),
    ));
    h.run_steps(2);
    settle(h);
    let errors = wb(h).jobs.errors().to_vec();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].message.contains("refusing")
            && errors[0].message.contains(&*truth.display().to_string()),
        "{errors:?}"
    );
    assert!(std::fs::read(&truth).unwrap() == before);
    wb(h).jobs.clear_errors();

    // The prosody transplant of the same story: its recorded motion and the motion synthesized from its
    // speech, both on head A, timed by the synthesized series.
    if video {
        use headgesture::app::panels::transplant::Mode;
        let story = s.story.clone().expect("the test story's speech");
        {
            let w = wb(h);
            w.story = Some(story);
            w.panels.transplant.mode = Mode::Prosody;
            w.panels.transplant.video_size = [160, 120];
            w.panels.transplant.choose_file = true;
        }
        nav(h, Panel::Transplant);
        h.run_steps(3);
        h.get_by_label("Render video…").click();
        h.run_steps(2);
        let clip = out.join("prosody.mp4");
        wb(h)
            .state
            .actions
            .push(Action::Picked(Pick::TransplantVideo, clip.clone()));
        settle_ok(h);
        let p = probe(&clip).unwrap();
        assert!(
            p.contains(&format!(
                "codec_type=video|width=320|height=120|nb_frames={n}"
            )),
            "{p}"
        );
        let recorded = s.original.as_ref().unwrap();
        assert_heads_match(&clip, [recorded, &s.synthesized], 1, &mesh, &mesh, 0.0);
        nav(h, Panel::Synthesis);
        h.run_steps(3);
    }
}

#[test]
fn choosing_another_m_retrains_and_synthesis_covers_the_speech() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let mut h = analysing(Start::File(ws.clone()));
    settle(&mut h);
    let (chosen, suggested, swept) = {
        let g = wb(&mut h).state.analysis.gesture.clone().expect("Stage I");
        (
            g.sweep.chosen_m,
            g.sweep.suggested_m.unwrap(),
            g.sweep.rows.iter().map(|r| r.m).collect::<Vec<_>>(),
        )
    };
    let other = *swept.iter().find(|&&m| m != chosen).expect("two M swept");
    // The analyst clicks the α point of another M on the gesture sweep plot.
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    let (transform, alpha) = {
        let w = wb(&mut h);
        let g = w.state.analysis.gesture.as_ref().unwrap();
        let row = g.sweep.rows.iter().find(|r| r.m == other).unwrap();
        (
            w.panels.patterns.sweep_transforms[0].expect("the gesture sweep plot is drawn"),
            row.alpha_norm,
        )
    };
    let pos = transform.position_from_point(&egui_plot::PlotPoint::new(other as f64, alpha));
    h.hover_at(pos);
    h.run_steps(1);
    h.drag_at(pos);
    h.run_steps(1);
    h.drop_at(pos);
    h.run_steps(2);
    assert_eq!(
        wb(&mut h).state.ws.file.params.stage1.gesture_m,
        Some(other),
        "the click chose M"
    );
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let g = w.state.analysis.gesture.as_ref().unwrap();
        assert_eq!(g.sweep.chosen_m, other);
        assert!(g.segments.iter().all(|s| s.label < other));
        let j = w.state.analysis.joint.as_ref().expect("Stage II retrained");
        assert_eq!(j.gesture_emissions[0].len(), other);
    }
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    let text = format!("M = {other} (suggested {suggested})");
    assert!(h.query_by_label(&text).is_some(), "Patterns shows {text:?}");
    // Synthesis from the test story's speech (the demo's default).
    nav(&mut h, Panel::Synthesis);
    h.run_steps(3);
    h.get_by_label("✨ Synthesize").click();
    h.run_steps(2);
    settle(&mut h);
    let w = wb(&mut h);
    assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
    let s = w.state.analysis.synthesis.clone().expect("synthesized");
    let audio = headgesture::audio::load_wav(&s.wav).unwrap();
    let expected =
        (audio.samples.len() as f64 / audio.sample_rate_hz as f64 * 30.0).round() as usize;
    assert_eq!(s.synthesized.len(), expected);
    assert_eq!(s.synthesized.rate_hz, 30.0);
    assert!(s.original.is_some(), "the test story's recorded motion");
    h.run_steps(3);
    assert!(h.query_by_label("synthesized").is_some());
    saves_the_synthesized_motion_in_every_format(&mut h, &ws);
    // Another speech file (5.5 s of the test story's speech, written elsewhere): one frame per video
    // frame of it, and no recorded motion to compare with.
    let other_wav = ws.parent().unwrap().join("elsewhere.wav");
    let cut = headgesture::audio::Audio {
        sample_rate_hz: audio.sample_rate_hz,
        samples: audio.samples[..(audio.sample_rate_hz as usize * 11 / 2)].to_vec(),
    };
    headgesture::audio::write_wav(&other_wav, &cut).unwrap();
    wb(&mut h).panels.synthesis.wav_text = other_wav.display().to_string();
    h.run_steps(2);
    h.get_by_label("✨ Synthesize").click();
    h.run_steps(2);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let s = w.state.analysis.synthesis.clone().expect("synthesized");
        assert_eq!(s.wav, other_wav);
        assert_eq!(s.synthesized.len(), 165, "5.5 s at 30 fps");
        assert!(s.original.is_none() && s.story.is_none());
    }
    transplants_a_speech_file_that_is_no_story(&mut h, &other_wav, &audio);
    // Table 1 on the test split, a few trials: the rows are what `evaluate_corpus` gives for the
    // workbench's model on the corpus (run here on the manifest with the true angle files).
    wb(&mut h).state.ws.file.params.synthesis.trials = 3;
    h.run_steps(2);
    h.get_by_label("Evaluate on the test split").click();
    h.run_steps(2);
    settle(&mut h);
    let w = wb(&mut h);
    assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
    let rows = w.state.analysis.evaluation.clone().expect("evaluated");
    let model = w.state.analysis.engine.model().cloned().unwrap();
    let params = headgesture::analysis::evaluate::EvaluateParams {
        trials: 3,
        seed: w.state.ws.file.params.synthesis.seed,
        synthesis: engine::synthesis_params(&w.state.ws.file),
        ..Default::default()
    };
    let corpus = true_angle_corpus(&ws);
    let ev = headgesture::analysis::evaluate::evaluate_corpus(
        &model,
        &corpus,
        headgesture::corpus::Split::Test,
        &params,
        &Control::none(),
    )
    .unwrap();
    assert_eq!(rows.len(), 7 + ev.oracle_degraded.len());
    assert_eq!(rows[5].eps_m, ev.gamma_gp_expected.unwrap().eps_m);
    assert_eq!(rows[6].eps_n, ev.iohmm_expected.unwrap().eps_n);
    assert_eq!(rows[7].eps_e, ev.oracle_degraded[0].scores.eps_e);
    assert_eq!(rows[0].eps_n, ev.gamma_gp.eps_n);
    assert_eq!(rows[1].eps_m, ev.iohmm.eps_m);
    assert_eq!(rows[3].eps_e, ev.mean_pose.eps_e);
    h.run_steps(3);
    assert!(
        h.query_by_label("Test split, mean ± std over trials (Table 1)")
            .is_some()
    );
}

/// The Transplant panel's prosody transplant from `wav`, a speech file that is no story (just
/// synthesized): the still head at the synthesized motion's mean pose on the left, the synthesized
/// motion on the right, the file's speech in the transport and in a rendered video; a speech file picked
/// in the panel is synthesized from and shown.
fn transplants_a_speech_file_that_is_no_story(
    h: &mut Bench<'_>,
    wav: &std::path::Path,
    audio: &headgesture::audio::Audio,
) {
    use headgesture::app::panels::Pick;
    use headgesture::app::workbench::Action;
    nav(h, Panel::Transplant);
    h.run_steps(3);
    h.get_by_label("Prosody transplant").click();
    h.run_steps(2);
    // By default a story's speech: this one has no synthesis, and the panel points at the file.
    assert!(
        h.query_by_label_contains("The last synthesis is from elsewhere.wav, which is no story")
            .is_some()
    );
    h.get_by_label("A speech file").click();
    h.run_steps(3);
    assert!(
        h.query_by_label("elsewhere.wav").is_some(),
        "the file is named"
    );
    h.get_by_label("▶ Start transplant").click();
    h.run_steps(3);
    let (s, key) = {
        let w = wb(h);
        let s = w.state.analysis.synthesis.clone().unwrap();
        let run = w
            .panels
            .transplant
            .running
            .clone()
            .expect("a transplant runs");
        assert_eq!(run.left, "elsewhere.wav: no recorded motion (still head)");
        assert_eq!(run.right, "elsewhere.wav: synthesized by this model");
        assert!(w.player.is_playing());
        // (Paused here, not by the transport's button some frames on: the clip could end first.)
        w.player.pause();
        (s.clone(), w.player.clip_key().map(str::to_owned))
    };
    assert_eq!(
        key,
        Some(format!("transplant:file:{}:{}", wav.display(), s.seed)),
        "the file's speech plays"
    );
    // Pause on a frame where the synthesized head is well away from its mean pose: the left head shows
    // the mean pose, the right one that frame.
    let n = s.synthesized.len() as f64;
    let mut mean = [0.0; 3];
    for f in &s.synthesized.deg {
        for a in 0..3 {
            mean[a] += f[a] / n;
        }
    }
    let far = |f: &[f64; 3]| (0..3).map(|a| (f[a] - mean[a]).abs()).fold(0.0, f64::max);
    let k = (0..s.synthesized.len())
        .max_by(|&i, &j| far(&s.synthesized.deg[i]).total_cmp(&far(&s.synthesized.deg[j])))
        .unwrap();
    assert!(
        far(&s.synthesized.deg[k]) > 1.0,
        "the synthesized head moves"
    );
    wb(h).player.seek((k as f64 + 0.5) / s.synthesized.rate_hz);
    h.run_steps(2);
    let pose = |a: [f64; 3]| format!("θ {:+5.1}°  φ {:+5.1}°  ψ {:+5.1}°", a[0], a[1], a[2]);
    assert!(
        h.query_by_label(&pose(mean)).is_some(),
        "left: {}",
        pose(mean)
    );
    assert!(
        h.query_by_label(&pose(s.synthesized.deg[k])).is_some(),
        "right: {}",
        pose(s.synthesized.deg[k])
    );
    // Render video… (through a dialog) captures the two heads with the file's speech.
    wb(h).panels.transplant.choose_file = true;
    h.run_steps(2);
    h.get_by_label("Render video…").click();
    h.run_steps(2);
    {
        let w = wb(h);
        let e = w.panels.transplant.pending_video.take().expect("captured");
        assert_eq!(e.audio.as_deref(), Some(wav));
        assert!(e.inputs.iter().any(|p| p == wav), "the speech is protected");
        assert_eq!(e.panes.len(), 2);
        assert_eq!(e.clock, 1);
        assert_eq!(e.panes[1].angles.deg, s.synthesized.deg);
        assert_eq!(e.panes[0].angles.len(), s.synthesized.len());
        assert!(
            e.panes[0]
                .angles
                .deg
                .iter()
                .all(|f| *f == e.panes[0].angles.deg[0])
        );
        for (still, m) in e.panes[0].angles.deg[0].iter().zip(mean) {
            assert!((still - m).abs() < 1e-9, "{still} vs {m}");
        }
        w.panels.transplant.choose_file = false;
    }
    // Another speech file, picked in the panel (3 s) while a story's speech is shown: synthesized from,
    // and shown.
    h.get_by_label("A story's speech").click();
    h.run_steps(2);
    assert!(!wb(h).panels.transplant.speech_file);
    let third = wav.with_file_name("third.wav");
    let cut = headgesture::audio::Audio {
        sample_rate_hz: audio.sample_rate_hz,
        samples: audio.samples[..audio.sample_rate_hz as usize * 3].to_vec(),
    };
    headgesture::audio::write_wav(&third, &cut).unwrap();
    wb(h)
        .state
        .actions
        .push(Action::Picked(Pick::TransplantSpeech, third.clone()));
    h.run_steps(2);
    settle(h);
    {
        let w = wb(h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let s = w.state.analysis.synthesis.clone().expect("synthesized");
        assert_eq!(s.wav, third);
        assert_eq!(s.synthesized.len(), 90, "3 s at 30 fps");
        assert_eq!(w.panels.synthesis.wav_text, third.display().to_string());
        assert!(w.panels.transplant.speech_file, "the pick shows the file");
    }
    h.run_steps(3);
    assert!(
        h.query_by_label("third.wav").is_some(),
        "the picked file is named"
    );
    let key = wb(h).player.clip_key().map(str::to_owned);
    assert!(
        key.as_deref()
            .is_some_and(|k| k.starts_with("transplant:file:") && k.contains("third.wav")),
        "{key:?}"
    );
    // Back to a story's speech: the file's synthesis is no story's, and the panel says so.
    h.get_by_label("A story's speech").click();
    h.run_steps(3);
    assert!(
        h.query_by_label_contains("The last synthesis is from third.wav, which is no story")
            .is_some()
    );
    // A story's own speech picked as a speech file: shown as that story's prosody transplant.
    h.get_by_label("A speech file").click();
    h.run_steps(2);
    let (id, story_wav) = {
        let w = wb(h);
        let stories = &w.state.session.stories;
        let shown = w.story.clone().unwrap_or_else(|| stories[0].id.clone());
        let story = stories.iter().find(|s| s.id != shown).unwrap();
        (story.id.clone(), story.audio_path.clone())
    };
    wb(h)
        .state
        .actions
        .push(Action::Picked(Pick::TransplantSpeech, story_wav));
    h.run_steps(2);
    settle(h);
    {
        let w = wb(h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        assert!(!w.panels.transplant.speech_file);
        assert_eq!(w.story.as_deref(), Some(id.as_str()));
        let s = w.state.analysis.synthesis.as_ref().unwrap();
        assert_eq!(s.story.as_deref(), Some(id.as_str()));
    }
    h.run_steps(3);
    assert_eq!(
        wb(h).player.clip_key(),
        Some(format!("transplant:{id}").as_str())
    );
    assert!(h.query_by_label("▶ Start transplant").is_some());
    nav(h, Panel::Synthesis);
    h.run_steps(2);
}

#[test]
fn cancelling_stage_one_stops_it_and_run_analysis_restarts_it() {
    if gpu_or_skip().is_none() {
        return;
    }
    // A copy: a finished analysis saves its model next to the workspace, and the shared source
    // must stay untrained for the other tests.
    let (_dir, ws) = workspace_copy();
    let mut h = analysing(Start::File(ws));
    // Pump until Stage I runs.
    let t0 = Instant::now();
    while !wb(&mut h).jobs.is_busy(engine::STAGE1) {
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "Stage I never started"
        );
        wb(&mut h).pump();
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(20));
    }
    h.run_steps(2);
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(!w.jobs.is_busy(engine::STAGE1));
        assert!(
            w.state.analysis.gesture.is_none(),
            "a cancelled sweep leaves no result"
        );
        assert!(
            w.jobs.errors().is_empty(),
            "a cancel is not an error: {:?}",
            w.jobs.errors()
        );
    }
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    h.get_by_label("▶ Run analysis").click();
    h.run_steps(2);
    assert!(
        wb(&mut h).jobs.is_busy(engine::STAGE1),
        "Run analysis restarts Stage I"
    );
}

#[test]
fn a_stage_that_cannot_run_says_why_and_is_not_retried_forever() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    // 8 s of head motion at 30 fps support M ≤ 4 with N = 10; ask for 50..60.
    let mut file = headgesture::app::workspace::WorkspaceFile::load(&ws).unwrap();
    file.params.stage1.m_min = 50;
    file.params.stage1.m_max = 60;
    file.save(&ws).unwrap();
    let mut h = analysing(Start::File(ws));
    settle(&mut h);
    {
        let w = wb(&mut h);
        let errors = w.jobs.errors();
        assert_eq!(errors.len(), 1, "one failure, not a retry loop: {errors:?}");
        assert!(
            errors[0].message.contains("too little gesture data"),
            "{errors:?}"
        );
        assert!(w.state.analysis.gesture.is_none());
    }
    // Still idle after more frames.
    for _ in 0..5 {
        wb(&mut h).pump();
        h.run_steps(1);
    }
    assert!(wb(&mut h).is_ready());
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    // The Patterns panel says why, and so does the status line (the newest error).
    assert_eq!(
        h.query_all_by_label_contains("too little gesture data")
            .count(),
        2,
        "the Patterns panel and the status line say why"
    );
    assert!(wb(&mut h).status_line().contains("too little gesture data"));
}

#[test]
fn a_silent_story_is_warned_about_in_the_patterns_panel() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let corpus = Corpus::load(&ws.parent().unwrap().join("corpus/corpus.json")).unwrap();
    let story = &corpus.manifest.stories[0];
    let audio = corpus.load_audio(story).unwrap();
    let muted = headgesture::audio::Audio {
        sample_rate_hz: audio.sample_rate_hz,
        samples: vec![0.0; audio.samples.len()],
    };
    headgesture::audio::write_wav(&corpus.resolve(&story.audio), &muted).unwrap();
    let mut h = analysing(Start::File(ws));
    settle(&mut h);
    assert!(
        wb(&mut h).jobs.errors().is_empty(),
        "a silent story is analysed, not refused: {:?}",
        wb(&mut h).jobs.errors()
    );
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    let warning = format!("story `{}`: no speech found", story.id);
    assert!(
        h.query_by_label_contains(&warning).is_some(),
        "the Patterns panel shows {warning:?}"
    );
    let other = format!("story `{}`", corpus.manifest.stories[1].id);
    assert!(h.query_by_label_contains(&other).is_none());
}

/// The Patterns panel's chosen-M labels of the current analysis, from the panel-side results.
fn chosen_m_labels(h: &mut Bench<'_>) -> Vec<String> {
    let a = &wb(h).state.analysis;
    [a.gesture.as_ref(), a.prosody.as_ref()]
        .into_iter()
        .map(|r| {
            let s = &r.expect("Stage I results").sweep;
            format!("M = {} (suggested {})", s.chosen_m, s.suggested_m.unwrap())
        })
        .collect()
}

/// Names of the Stage I / Stage II jobs this workbench ran or is running.
fn stage_jobs(h: &mut Bench<'_>) -> Vec<String> {
    let w = wb(h);
    w.jobs
        .finished()
        .iter()
        .map(|(n, _)| n.clone())
        .chain(w.jobs.status().into_iter().map(|s| s.name))
        .filter(|n| n.starts_with("Stage "))
        .collect()
}

/// Runs the analysis once on a fresh copy of the small workspace; returns the chosen-M labels.
fn analysed_workspace() -> (tempfile::TempDir, std::path::PathBuf, Vec<String>) {
    let (dir, ws) = workspace_copy();
    let mut h = analysing(Start::File(ws.clone()));
    settle(&mut h);
    assert!(
        wb(&mut h).jobs.errors().is_empty(),
        "{:?}",
        wb(&mut h).jobs.errors()
    );
    assert!(wb(&mut h).state.analysis.joint.is_some(), "Stage II ran");
    assert!(!stage_jobs(&mut h).is_empty());
    let labels = chosen_m_labels(&mut h);
    drop(h);
    (dir, ws, labels)
}

/// Opens the workspace again and lets it settle; checks that no job failed.
fn reopened(ws: std::path::PathBuf) -> Bench<'static> {
    let mut h = analysing(Start::File(ws));
    settle(&mut h);
    let w = wb(&mut h);
    assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
    h
}

/// Opens the workspace again, lets it settle and checks that the saved model was not reused: no job
/// failed and Stage I ran once more. Returns the harness and the Patterns panel's note on the model.
fn reopened_and_rerun(ws: std::path::PathBuf) -> (Bench<'static>, String) {
    let mut h = reopened(ws);
    let w = wb(&mut h);
    assert_eq!(
        w.state.analysis.engine.stage1_starts(),
        1,
        "the analysis re-ran"
    );
    let note = w.state.analysis.model_note.clone().unwrap_or_default();
    (h, note)
}

/// Opens the workspace again, lets it settle and checks that the saved model was reused: no job
/// failed and no Stage I ran (the Patterns panel's note on the model is shown when it did).
fn reopened_and_reused(ws: std::path::PathBuf) -> Bench<'static> {
    let mut h = reopened(ws);
    let w = wb(&mut h);
    assert_eq!(
        w.state.analysis.engine.stage1_starts(),
        0,
        "the model was reused: {:?}",
        w.state.analysis.model_note
    );
    h
}

#[test]
fn reopening_a_workspace_reloads_its_trained_model_without_stage_one() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws, labels) = analysed_workspace();
    // The workspace file on disk records the model and its inputs; the model is the CLI's format.
    let file = headgesture::app::workspace::WorkspaceFile::load(&ws).unwrap();
    let rel = file.models.analysis.clone().expect("model recorded");
    assert!(file.models.fingerprint.is_some());
    let saved = AnalysisModel::load(&ws.parent().unwrap().join(&rel)).expect("model file loads");
    let [mg, mp, _] = saved.pattern_counts();
    assert!(labels[0].starts_with(&format!("M = {mg} ")), "{labels:?}");
    assert!(labels[1].starts_with(&format!("M = {mp} ")), "{labels:?}");

    let mut h = analysing(Start::File(ws.clone()));
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        assert_eq!(w.state.analysis.engine.stage1_starts(), 0);
        assert!(
            w.state.analysis.model_note.is_none(),
            "{:?}",
            w.state.analysis.model_note
        );
        assert!(
            w.state.analysis.joint.is_some(),
            "the Joint model panel is filled"
        );
        assert!(w.state.analysis.engine.model().is_some());
    }
    assert_eq!(
        stage_jobs(&mut h),
        Vec::<String>::new(),
        "no Stage I/II job"
    );
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    assert_shows_each(&h, &labels);
    // Choosing another swept M refits nothing from scratch: the saved model kept every swept fit, so the
    // re-choice takes the sweep's own model for that M, and no Stage I sweep runs.
    let other = another_swept_gesture_m(&saved);
    wb(&mut h).state.ws.file.params.stage1.gesture_m = Some(other);
    h.run_steps(2);
    settle(&mut h);
    {
        let w = wb(&mut h);
        assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
        let model = w.state.analysis.engine.model().expect("retrained model");
        assert_eq!(model.gesture.chosen.m, other);
        let swept = &saved
            .gesture
            .swept
            .iter()
            .find(|(m, _)| *m == other)
            .unwrap()
            .1;
        assert_eq!(
            &model.gesture.chosen.model, swept,
            "the sweep's fit for M = {other}"
        );
    }
    let jobs = stage_jobs(&mut h);
    assert!(
        !jobs.iter().any(|n| n.starts_with("Stage I sweeps")),
        "no Stage I sweep after reloading: {jobs:?}"
    );
    // A changed parameter makes the saved model stale: the analysis runs again, and the panel says why.
    drop(h);
    let mut file = headgesture::app::workspace::WorkspaceFile::load(&ws).unwrap();
    file.params.stage1.seed += 1;
    file.save(&ws).unwrap();
    let (_h, note) = reopened_and_rerun(ws);
    assert!(note.contains("other inputs"), "{note:?}");
}

#[test]
fn a_corrupt_saved_model_is_named_in_the_panel_and_the_analysis_reruns() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws, labels) = analysed_workspace();
    let model_path = ws.parent().unwrap().join(engine::MODEL_FILE);
    std::fs::write(&model_path, "{ \"kind\": \"headgesture-analysis\", trunc").unwrap();
    let (mut h, _) = reopened_and_rerun(ws.clone());
    assert!(wb(&mut h).state.analysis.joint.is_some());
    assert!(!stage_jobs(&mut h).is_empty());
    assert_eq!(chosen_m_labels(&mut h), labels, "same inputs, same result");
    nav(&mut h, Panel::Patterns);
    h.run_steps(3);
    let shown = model_path.display().to_string();
    assert!(
        h.query_by_label_contains(&shown).is_some(),
        "the Patterns panel names {shown}"
    );
    assert!(h.query_by_label_contains("could not be loaded").is_some());
    // The re-run saved a good model again, and the unreadable one was moved aside, not written over.
    assert!(AnalysisModel::load(&model_path).is_ok());
    let aside = model_path.with_extension("unreadable.json");
    assert_eq!(
        std::fs::read_to_string(&aside).unwrap(),
        "{ \"kind\": \"headgesture-analysis\", trunc"
    );
    assert!(h.query_by_label_contains("It was moved to").is_some());
}

#[test]
fn a_saved_model_trained_with_other_parameters_is_not_reused() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws, _labels) = analysed_workspace();
    let model_path = ws.parent().unwrap().join(engine::MODEL_FILE);
    // Replace the recorded model by one whose parameters differ (as if another `analyze` wrote it);
    // the workspace's fingerprint still matches.
    let mut model = AnalysisModel::load(&model_path).unwrap();
    model.params.restarts += 1;
    model.save(&model_path).unwrap();
    let (_h, note) = reopened_and_rerun(ws);
    assert!(note.contains("other parameters"), "{note:?}");
}

/// The saved model's fingerprint names its inputs, not where the workspace file refers to them from. A
/// "Save as" into another folder rewrites every path the workspace stores and copies the model beside
/// the new file; the copy opened from there reloads it without Stage I, also after the original
/// retrained. A copy that names the original's model file refuses it once another training replaced
/// it. A speech file with other bytes is a new input, and the model is then stale; one only touched
/// is not.
#[test]
fn a_workspace_saved_into_another_folder_takes_its_model_along_until_a_speech_file_changes() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (dir, ws, labels) = analysed_workspace();
    let moved = dir.path().join("elsewhere/deeper/copy.json");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    let mut opened = headgesture::app::workspace::Workspace::open(&ws).expect("workspace opens");
    let before = opened.file.clone();
    let saved = opened.save_as(&moved).expect("saved as");
    let own = moved.parent().unwrap().join(engine::model_file(&moved));
    assert_eq!(saved.model, Some(Ok(own.clone())));
    let after = headgesture::app::workspace::WorkspaceFile::load(&moved).unwrap();
    // The paths really were rewritten (the corpus, the model, the tracked angles), the fingerprint not.
    assert_ne!(after.corpus, before.corpus);
    assert_ne!(after.models.analysis, before.models.analysis);
    assert!(
        !before.tracked.is_empty(),
        "the demo's true angles are tracked"
    );
    assert!(
        after
            .tracked
            .iter()
            .zip(&before.tracked)
            .all(|((_, a), (_, b))| a.path != b.path),
        "tracked paths rebased"
    );

    // The model went with the copy: its own model file, beside it, with the original's bytes.
    let shared = ws.parent().unwrap().join(engine::MODEL_FILE);
    assert_eq!(
        after.models.analysis.as_deref(),
        Some(engine::model_file(&moved).as_str())
    );
    let copied = std::fs::read(&own).expect("the model copied beside the copy");
    assert_eq!(copied, std::fs::read(&shared).unwrap());
    let mut h = reopened_and_reused(moved.clone());
    assert!(wb(&mut h).state.analysis.engine.model().is_some());
    assert_eq!(chosen_m_labels(&mut h), labels);
    drop(h);

    // The original retrains Γgp with another M and writes its model file: the copy's own is untouched
    // and still reused.
    let first = AnalysisModel::load(&shared).unwrap();
    let [_, _, mj] = first.pattern_counts();
    let other_mj = first
        .joint
        .swept
        .iter()
        .map(|(m, _)| *m)
        .find(|&m| m != mj)
        .expect("two joint M swept");
    let mut file = headgesture::app::workspace::WorkspaceFile::load(&ws).unwrap();
    file.params.stage2.joint_m = Some(other_mj);
    file.save(&ws).unwrap();
    let mut h = analysing(Start::File(ws.clone()));
    settle(&mut h);
    assert!(wb(&mut h).jobs.errors().is_empty());
    drop(h);
    let retrained = AnalysisModel::load(&shared).unwrap();
    assert_eq!(
        retrained.pattern_counts()[2],
        other_mj,
        "the original wrote it"
    );
    assert_eq!(retrained.params, first.params);
    assert_eq!(std::fs::read(&own).unwrap(), copied);
    let mut h = reopened_and_reused(moved.clone());
    assert_eq!(chosen_m_labels(&mut h), labels);
    drop(h);

    // A copy that names the original's model file (as an older build's "Save as" left it, or one
    // whose model could not be copied) finds there a model trained for other choices: its inputs have
    // not changed, nor has any parameter the model file records, but the file is no longer its model.
    let mut file = headgesture::app::workspace::WorkspaceFile::load(&moved).unwrap();
    file.models.analysis = Some(headgesture::app::workspace::relative_to(
        moved.parent().unwrap(),
        &shared,
    ));
    file.save(&moved).unwrap();
    let (h, note) = reopened_and_rerun(moved.clone());
    assert!(
        note.contains("not the one this workspace recorded"),
        "{note:?}"
    );
    // The file is named as the user finds it, not as `…/elsewhere/../…`.
    let named = std::fs::canonicalize(&shared).unwrap();
    assert!(
        note.contains(&format!("{} ", named.display())) && !note.contains("/../"),
        "{note:?}"
    );
    drop(h);
    // The copy has now trained and saved its own model, beside it, after moving aside the model
    // file it found there and did not record: reused on the next open.
    let aside = own.with_extension("replaced.json");
    assert_eq!(std::fs::read(&aside).unwrap(), copied, "kept aside");
    let recorded = headgesture::app::workspace::WorkspaceFile::load(&moved).unwrap();
    assert_eq!(
        recorded.models.analysis.as_deref(),
        Some(engine::model_file(&moved).as_str())
    );
    drop(reopened_and_reused(moved.clone()));

    // A speech file touched (a new modification time, as a copy or a checkout gives) is the same
    // input; one with a sample changed (the same length) is not.
    let corpus = true_angle_corpus(&ws);
    let story = &corpus.manifest.stories[0];
    let audio = corpus.dir.join(&story.audio);
    let later = std::fs::metadata(&audio).unwrap().modified().unwrap() + Duration::from_secs(90);
    std::fs::File::options()
        .write(true)
        .open(&audio)
        .unwrap()
        .set_modified(later)
        .unwrap();
    drop(reopened_and_reused(moved.clone()));
    let mut bytes = std::fs::read(&audio).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x01;
    std::fs::write(&audio, bytes).unwrap();
    let (_h, note) = reopened_and_rerun(moved);
    assert!(note.contains("other inputs"), "{note:?}");
}

/// Opens a fresh copy of the small workspace, waits until Stage II trains, and saves the workspace as
/// `elsewhere/copy.json` in that moment (with `edit` applied to it too); then lets it settle. Returns
/// the copy's folder, the old workspace, and the moved one.
fn saved_as_while_stage_two_trains(
    edit: impl FnOnce(&mut headgesture::app::workspace::WorkspaceFile),
) -> (tempfile::TempDir, std::path::PathBuf, std::path::PathBuf) {
    let (dir, ws) = workspace_copy();
    let moved = dir.path().join("elsewhere/copy.json");
    std::fs::create_dir_all(moved.parent().unwrap()).unwrap();
    let mut h = analysing(Start::File(ws.clone()));
    let start = Instant::now();
    while !wb(&mut h).jobs.is_busy(engine::STAGE2) {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "Stage II never ran"
        );
        wb(&mut h).pump();
        h.run_steps(1);
        std::thread::sleep(Duration::from_millis(10));
    }
    // Between frames: the job's result is applied on a later frame, after this save.
    edit(&mut wb(&mut h).state.ws.file);
    wb(&mut h).state.ws.save_as(&moved).expect("saved as");
    settle(&mut h);
    let w = wb(&mut h);
    assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
    (dir, ws, moved)
}

/// A "Save as" into another folder while Stage II trains: the model is saved beside the old file (where
/// the job was told to, as its scratch model), and, since the inputs have not changed, copied beside the new one and recorded
/// there, which then reloads it without Stage I. Had an input changed with the save, that model is not recorded: the
/// analysis runs again and the new model, saved beside the moved file, is the one recorded.
#[test]
fn a_model_trained_while_the_workspace_moved_is_recorded_in_the_moved_file() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws, moved) = saved_as_while_stage_two_trains(|_| {});
    // (As its scratch model: the workspace there was not saved with those inputs.)
    let old_model = ws
        .parent()
        .unwrap()
        .join(headgesture::app::workspace::scratch_model_file(
            engine::MODEL_FILE,
        ));
    assert!(
        AnalysisModel::load(&old_model).is_ok(),
        "saved where the job began"
    );
    // Copied beside the moved file, as a "Save as" takes a model along, and recorded there.
    let recorded = headgesture::app::workspace::WorkspaceFile::load(&moved).unwrap();
    assert_eq!(
        recorded.models.analysis.as_deref(),
        Some(engine::model_file(&moved).as_str())
    );
    let own = moved.parent().unwrap().join(engine::model_file(&moved));
    assert!(!headgesture::fsutil::same_file(&own, &old_model));
    assert_eq!(
        std::fs::read(&own).unwrap(),
        std::fs::read(&old_model).unwrap()
    );
    drop(reopened_and_reused(moved));

    let (_dir, ws, moved) =
        saved_as_while_stage_two_trains(|f| f.params.stage2.kappa_prosody = 0.9);
    let recorded = headgesture::app::workspace::WorkspaceFile::load(&moved).unwrap();
    assert_eq!(
        recorded.models.analysis.as_deref(),
        Some(engine::model_file(&moved).as_str()),
        "the retrained model, beside the moved file"
    );
    let own = AnalysisModel::load(&moved.parent().unwrap().join(engine::model_file(&moved)))
        .unwrap()
        .inputs_fingerprint;
    let old = AnalysisModel::load(&ws.parent().unwrap().join(
        headgesture::app::workspace::scratch_model_file(engine::MODEL_FILE),
    ))
    .unwrap()
    .inputs_fingerprint;
    assert!(own.is_some() && old.is_some() && own != old);
    assert_eq!(own, recorded.models.fingerprint);
}

/// Another M rule in the Stage I settings chooses again from the sweep there is (the rule only reads
/// its curves): no new sweep, each stream's suggested and chosen M become what the crossing gives on
/// the same curves (as the CLI's analysis names it), and the saved model records the rule.
#[test]
fn another_m_rule_chooses_again_without_a_new_sweep() {
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws) = workspace_copy();
    let (reference, _) = reference_model(&ws);
    let crossing = [&reference.gesture, &reference.prosody]
        .map(|s| s.sweep.suggestion.crossing_m.expect("both rules named"));
    let knee = [&reference.gesture, &reference.prosody].map(|s| s.sweep.suggestion.m);
    assert_ne!(crossing, knee, "the rules disagree on this corpus");
    let mut h = analysing(Start::File(ws.clone()));
    settle(&mut h);
    let sweeps = |h: &mut Bench<'_>| {
        wb(h)
            .jobs
            .finished()
            .iter()
            .filter(|(n, _)| n.starts_with("Stage I sweeps"))
            .count()
    };
    assert_eq!(sweeps(&mut h), 1);
    let chosen = |h: &mut Bench<'_>| {
        let a = &wb(h).state.analysis;
        [a.gesture.as_ref(), a.prosody.as_ref()]
            .map(|r| r.map(|r| (r.sweep.suggested_m, r.sweep.chosen_m)))
    };
    assert_eq!(chosen(&mut h), knee.map(|m| Some((Some(m), m))));
    // The panel names the other rule's M where the two differ (the reference's answers, not the
    // panel's own), and only there.
    nav(&mut h, Panel::Patterns);
    let others = |label: &str, ms: [usize; 2]| -> Vec<String> {
        (0..2)
            .filter(|&i| knee[i] != crossing[i])
            .map(|i| format!("{label}: {}", ms[i]))
            .collect()
    };
    assert_shows_each(&h, &others("α–β crossing", crossing));
    assert!(h.query_by_label_contains("knee of α: ").is_none());
    wb(&mut h).state.ws.file.params.stage1.m_rule = headgesture::analysis::select::MRule::Crossing;
    settle(&mut h);
    assert_shows_each(&h, &others("knee of α", knee));
    assert!(h.query_by_label_contains("α–β crossing: ").is_none());
    assert!(
        wb(&mut h).jobs.errors().is_empty(),
        "{:?}",
        wb(&mut h).jobs.errors()
    );
    assert_eq!(sweeps(&mut h), 1, "no new sweep");
    assert_eq!(chosen(&mut h), crossing.map(|m| Some((Some(m), m))));
    assert!(
        wb(&mut h).state.analysis.joint.is_some(),
        "Stage II retrained"
    );
    // Saved beside the saved model until the changed rule is saved (then in its place).
    let folder = ws.parent().unwrap();
    let scratch = AnalysisModel::load(&folder.join("models/analysis.unsaved.json")).unwrap();
    save_as_the_workbench_does(&mut h);
    let saved = AnalysisModel::load(&folder.join("models/analysis.json")).unwrap();
    assert_eq!(saved, scratch);
    assert_eq!(
        saved.params.m_rule,
        headgesture::analysis::select::MRule::Crossing
    );
    assert_eq!(saved.gesture.sweep.suggestion.m, crossing[0]);
    assert_eq!(saved.prosody.sweep.suggestion.m, crossing[1]);
}

/// Saves the workspace as the workbench's Save does (a scratch model trained from what is saved
/// goes into place first).
fn save_as_the_workbench_does(h: &mut Bench<'_>) {
    let state = &mut wb(h).state;
    engine::prepare_save(state).unwrap();
    state.ws.save().unwrap();
}

/// A few frames, then until no job runs; no job may have failed.
fn settle_without_errors(h: &mut Bench<'_>) {
    h.run_steps(2);
    settle(h);
    let w = wb(h);
    assert!(w.jobs.errors().is_empty(), "{:?}", w.jobs.errors());
}

/// A swept gesture M other than the model's chosen one.
fn another_swept_gesture_m(model: &AnalysisModel) -> usize {
    let chosen = model.gesture.chosen.m;
    model
        .gesture
        .swept
        .iter()
        .map(|(m, _)| *m)
        .find(|&m| m != chosen)
        .expect("two gesture M swept")
}

/// The gesture M of the workbench's current model.
fn chosen_gesture_m(h: &mut Bench<'_>) -> usize {
    wb(h)
        .state
        .analysis
        .engine
        .model()
        .unwrap()
        .gesture
        .chosen
        .m
}

/// A retraining from unsaved edits leaves the saved workspace file and the model it records as they
/// were (the new model goes to the scratch file beside it), so after "Don't save" opening the workspace
/// again reuses the saved model instead of running the analysis again; "Save" moves the new model into
/// place and records it. (A GUI run-through found the saved model replaced, and a re-run on reopening.)
#[test]
fn a_retrain_from_unsaved_edits_keeps_the_saved_model() {
    use headgesture::app::workspace::{WorkspaceFile, scratch_model_file};
    if gpu_or_skip().is_none() {
        return;
    }
    let (_dir, ws, _) = analysed_workspace();
    let folder = ws.parent().unwrap().to_path_buf();
    let rel = WorkspaceFile::load(&ws)
        .unwrap()
        .models
        .analysis
        .expect("model recorded");
    let (file_before, model_before) = (
        std::fs::read(&ws).unwrap(),
        std::fs::read(folder.join(&rel)).unwrap(),
    );
    let saved = AnalysisModel::load(&folder.join(&rel)).unwrap();
    let mg = saved.gesture.chosen.m;
    let other = another_swept_gesture_m(&saved);
    let retrain = |h: &mut Bench<'_>| {
        wb(h).state.ws.file.params.stage1.gesture_m = Some(other);
        settle_without_errors(h);
        assert_eq!(chosen_gesture_m(h), other);
    };
    let mut h = reopened_and_reused(ws.clone());
    retrain(&mut h);
    let untouched = |after: &str| {
        assert_eq!(
            std::fs::read(&ws).unwrap(),
            file_before,
            "{after} wrote the saved workspace"
        );
        assert_eq!(
            std::fs::read(folder.join(&rel)).unwrap(),
            model_before,
            "{after} replaced the saved model"
        );
    };
    untouched("a retraining");
    let scratch = folder.join(scratch_model_file(&rel));
    let scratch_m = || AnalysisModel::load(&scratch).unwrap().gesture.chosen.m;
    let saved_m = || {
        AnalysisModel::load(&folder.join(&rel))
            .unwrap()
            .gesture
            .chosen
            .m
    };
    assert_eq!(scratch_m(), other);
    // "Save model and TextGrids" with the edits unsaved saves where the training did.
    nav(&mut h, Panel::Joint);
    h.run_steps(2);
    h.get_by_label("💾 Save model and TextGrids").click();
    settle_without_errors(&mut h);
    untouched("the export");
    assert!(!folder.join("models/analysis.replaced.json").exists());
    assert_eq!(scratch_m(), other);
    // "Don't save".
    wb(&mut h).state.ws.discard_autosave();
    drop(h);
    let mut h = reopened_and_reused(ws.clone());
    assert_eq!(chosen_gesture_m(&mut h), mg);
    // An edit the analysis does not read (a pattern's name) stays unsaved while M goes to another
    // value and back: the last training has the saved inputs, so its model goes where the saved
    // file records it (not to the scratch file), and "Don't save" would keep it.
    let saved_choice = WorkspaceFile::load(&ws).unwrap().params.stage1.gesture_m;
    wb(&mut h)
        .state
        .ws
        .file
        .labels
        .map_mut(headgesture::app::workspace::Stream::Gesture)
        .insert(0, "nod".into());
    retrain(&mut h);
    wb(&mut h).state.ws.file.params.stage1.gesture_m = saved_choice;
    settle_without_errors(&mut h);
    assert!(wb(&mut h).state.ws.is_dirty(), "the name is still unsaved");
    assert!(
        !folder.join("models/analysis.replaced.json").exists(),
        "going back to the saved settings set the saved model aside"
    );
    assert_eq!(
        WorkspaceFile::load(&ws).unwrap().models,
        WorkspaceFile::parse(std::str::from_utf8(&file_before).unwrap(), &ws)
            .unwrap()
            .models,
        "the saved record changed"
    );
    assert_eq!(chosen_gesture_m(&mut h), mg);
    assert_eq!(
        wb(&mut h).state.ws.file.models.analysis.as_deref(),
        Some(rel.as_str())
    );
    assert_eq!(saved_m(), mg);
    assert_eq!(
        WorkspaceFile::load(&ws).unwrap().models.analysis.as_deref(),
        Some(rel.as_str())
    );
    // The same edit, then "Save": the new model is moved into place and recorded.
    retrain(&mut h);
    save_as_the_workbench_does(&mut h);
    assert!(!scratch.exists(), "the scratch model is left");
    let file = WorkspaceFile::load(&ws).unwrap();
    assert_eq!(file.models.analysis.as_deref(), Some(rel.as_str()));
    assert_eq!(saved_m(), other);
    drop(h);
    let mut h = reopened_and_reused(ws);
    assert_eq!(chosen_gesture_m(&mut h), other);
}
