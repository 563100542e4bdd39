//! Transplant panel (the presenter's view): two rendered heads side by side under one play/pause/scrub,
//! with the speech in sync.
//!
//! - **Gesture transplant**: speaker A's head motion and speech animate head mesh A and a second mesh B
//!   (the built-in head in another skin, or a glTF/OBJ file).
//! - **Prosody transplant**: model A driven by speaker B's speech — the left head shows B's own motion,
//!   the right head the motion synthesized from B's speech by A's model (needs a trained model: the
//!   Synthesis panel). B's speech is a story of the corpus, or a speech file that is no story (a WAV of
//!   another speaker, with no recorded motion): then the left head is held still at the synthesized
//!   motion's mean pose, so the two differ only by the movement the model adds.
//!
//! Full screen hides everything but the heads and the transport (Esc leaves it).

use std::path::PathBuf;
use std::sync::Arc;

use egui::RichText;

use crate::gesture::angles::HeadAngles;
use crate::render::egui_view;
use crate::render::{HeadView, MeshHandle};

use super::super::analysis::SynthesisResult;
use super::super::motion::{self, MotionExport, MotionFormat, MotionPane};
use super::super::playback::Clip;
use super::super::theme;
use super::super::workbench::AppCtx;
use super::{
    Pick, empty, header, no_corpus, pick_file, picked_story, save_file, story_clip, story_picker,
};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Gesture,
    Prosody,
}

/// A started transplant: what each head shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub mode: Mode,
    /// The story's id, or `file:<path>:<seed>` for a speech file's synthesis.
    pub story: String,
    pub left: String,
    pub right: String,
}

pub struct TransplantPanel {
    pub mode: Mode,
    /// The prosody transplant is driven by the last synthesis's speech file that is no story, not by
    /// a story's speech.
    pub speech_file: bool,
    pub running: Option<Run>,
    /// A loaded second mesh (replaces the built-in second skin).
    pub mesh_b: Option<crate::render::MeshHandle>,
    pub mesh_b_error: Option<String>,
    pub yaw_deg: f32,
    /// What "Render video…" captured when it was pressed, until its save dialog answers.
    pub pending_video: Option<MotionExport>,
    /// Size of one head's picture in a rendered video.
    pub video_size: [u32; 2],
    /// Save the video through a dialog; otherwise under a new name in the workspace's exports folder.
    pub choose_file: bool,
    /// The still head of the speech file's synthesis it was made for (built once, not every frame).
    still: Option<(Arc<HeadAngles>, Arc<HeadAngles>)>,
}

impl Default for TransplantPanel {
    fn default() -> Self {
        Self {
            mode: Mode::Gesture,
            speech_file: false,
            running: None,
            mesh_b: None,
            mesh_b_error: None,
            yaw_deg: 0.0,
            pending_video: None,
            video_size: motion::DEFAULT_VIDEO_SIZE,
            choose_file: false,
            still: None,
        }
    }
}

impl TransplantPanel {
    pub fn picked(&mut self, cx: &mut AppCtx<'_>, path: PathBuf) {
        match crate::mesh::load(&path, &crate::mesh::Placement::default()) {
            Ok(m) => {
                self.mesh_b = Some(crate::render::MeshHandle::new(m));
                self.mesh_b_error = None;
                cx.state.ws.file.second_mesh = Some(cx.state.ws.store_path(&path));
            }
            Err(e) => self.mesh_b_error = Some(e.to_string()),
        }
    }

    /// What "Render video…" renders of `shown`, as the panel shows it now: its two motions on their
    /// heads, the camera yaw, the video size, its speech and the protected inputs.
    fn video_export(&self, cx: &AppCtx<'_>, shown: &Shown) -> MotionExport {
        let yaw_deg = self.yaw_deg;
        let pane = |motion: &Motion, head: Head| MotionPane {
            angles: motion.shared(),
            mesh: self.mesh(cx, head),
            yaw_deg,
        };
        let mut inputs = vec![shown.audio_path.clone()];
        // A story's speech is among the loaded stories' files too.
        inputs.extend(motion::protected_inputs(cx.state));
        MotionExport {
            what: shown.what.clone(),
            format: MotionFormat::Video,
            panes: vec![
                pane(&shown.left, shown.left_head),
                pane(&shown.right, shown.right_head),
            ],
            clock: shown.clock,
            audio: Some(shown.audio_path.clone()),
            pane_size: self.video_size,
            inputs,
        }
    }

    /// The speech file the prosody transplant shows: the last synthesis, when its speech is no story.
    fn file_synthesis(cx: &AppCtx<'_>) -> Option<SynthesisResult> {
        cx.state
            .analysis
            .synthesis
            .clone()
            .filter(|s| s.story.is_none())
    }

    /// Renders what "Render video…" captured into `path` (the save dialog's answer), as a job.
    pub fn export_to(&mut self, cx: &mut AppCtx<'_>, path: PathBuf) {
        match self.pending_video.take() {
            Some(e) => motion::spawn(cx.jobs, e, path),
            None => cx.jobs.report_error(
                "Rendering the transplant video",
                format!(
                    "nothing was waiting to be rendered into {}: press {} again",
                    path.display(),
                    MotionFormat::Video.button(true)
                ),
            ),
        }
    }

    /// A prosody transplant driven by a speech file that is no story.
    fn driven_by_file(&self) -> bool {
        self.mode == Mode::Prosody && self.speech_file
    }

    pub fn ui(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
        let presenter = *cx.presenter;
        if !presenter {
            header(
                ui,
                "Transplant",
                "two heads, one story: the same motion on another face, or another speaker's speech",
            );
        }
        if no_corpus(ui, cx) {
            return;
        }
        // A saved second mesh is loaded once.
        if self.mesh_b.is_none()
            && self.mesh_b_error.is_none()
            && let Some(p) = cx.state.ws.file.second_mesh.clone()
        {
            let path = cx.state.ws.resolve(&p);
            match crate::mesh::load(&path, &crate::mesh::Placement::default()) {
                Ok(m) => self.mesh_b = Some(crate::render::MeshHandle::new(m)),
                Err(e) => self.mesh_b_error = Some(e.to_string()),
            }
        }
        let mut idx = 0;
        if !presenter {
            ui.horizontal(|ui| {
                ui.selectable_value(&mut self.mode, Mode::Gesture, "Gesture transplant")
                    .on_hover_text("Speaker A's motion and speech on head A and head B");
                ui.selectable_value(&mut self.mode, Mode::Prosody, "Prosody transplant")
                    .on_hover_text("Model A driven by speaker B's speech");
                ui.separator();
                if self.mode == Mode::Prosody {
                    ui.selectable_value(&mut self.speech_file, false, "A story's speech")
                        .on_hover_text(
                            "The model's motion from a story's speech, beside that story's \
                             recorded motion",
                        );
                    ui.selectable_value(&mut self.speech_file, true, "A speech file")
                        .on_hover_text(
                            "The model's motion from speech that is no story of this corpus \
                             (another speaker's, say), beside a still head: such speech has no \
                             recorded motion",
                        );
                    ui.separator();
                }
                if self.driven_by_file() {
                    let name = Self::file_synthesis(cx)
                        .map(|s| super::super::workbench::short(&s.wav))
                        .unwrap_or_else(|| "no speech file synthesized yet".into());
                    ui.label(RichText::new(name).weak());
                    let trained = cx.state.analysis.engine.model().is_some();
                    if ui
                        .add_enabled(trained, egui::Button::new("Speech file…"))
                        .on_hover_text("Synthesizes head motion from a WAV with this model")
                        .on_disabled_hover_text(
                            "Train Stages I and II first (Patterns, Joint model)",
                        )
                        .clicked()
                    {
                        pick_file(cx.jobs, Pick::TransplantSpeech, &[("Speech", &["wav"])]);
                    }
                } else {
                    idx = story_picker(ui, cx).unwrap_or(0);
                }
                // Head B is the gesture transplant's second face; a prosody transplant shows both
                // motions on head A.
                if self.mode == Mode::Gesture {
                    ui.separator();
                    ui.label("Head B");
                    let name = self
                        .mesh_b
                        .as_ref()
                        .map(|m| m.mesh().name.clone())
                        .unwrap_or_else(|| "built-in head (second skin)".into());
                    ui.label(RichText::new(name).weak());
                    if ui.button("Load mesh…").clicked() {
                        pick_file(
                            cx.jobs,
                            Pick::SecondMesh,
                            &[("Head mesh", &["glb", "gltf", "obj"])],
                        );
                    }
                    if self.mesh_b.is_some() && ui.small_button("Built-in").clicked() {
                        self.mesh_b = None;
                        cx.state.ws.file.second_mesh = None;
                    }
                }
            });
            if let Some(e) = self
                .mesh_b_error
                .as_ref()
                .filter(|_| self.mode == Mode::Gesture)
            {
                ui.colored_label(theme::BAD, e);
            }
        } else {
            // Full screen shows the story the picker shows (not the last started one).
            idx = picked_story(cx).unwrap_or(0);
        }
        let shown = if self.driven_by_file() {
            self.file_shown(ui, cx)
        } else {
            self.story_shown(ui, cx, idx)
        };
        let Some(shown) = shown else {
            return;
        };
        if !presenter {
            ui.horizontal(|ui| {
                let start = ui.add(
                    egui::Button::new(RichText::new("▶ Start transplant").strong())
                        .fill(theme::ACCENT.gamma_multiply(0.6)),
                );
                if start.clicked() {
                    self.running = Some(Run {
                        mode: self.mode,
                        story: shown.id.clone(),
                        left: shown.run_captions.0.clone(),
                        right: shown.run_captions.1.clone(),
                    });
                    cx.player.load(shown.clip.clone());
                    cx.player.seek(0.0);
                    cx.player.play();
                }
                if ui
                    .button(MotionFormat::Video.button(self.choose_file))
                    .on_hover_text(
                        "An MP4 of the two heads side by side with the speech, at the size chosen \
                         beside this button and the camera yaw set here, timed by the right head's motion in a \
                         prosody transplant; needs ffmpeg",
                    )
                    .clicked()
                {
                    let e = self.video_export(cx, &shown);
                    if self.choose_file {
                        self.pending_video = Some(e);
                        save_file(
                            cx.jobs,
                            Pick::TransplantVideo,
                            &shown.video_name,
                            &[("Video", MotionFormat::Video.extensions())],
                        );
                    } else {
                        let exports = cx.state.ws.dir().join(motion::EXPORTS_DIR);
                        match motion::export_name(cx.jobs, &exports, &shown.video_name) {
                            Ok(out) => motion::spawn(cx.jobs, e, out),
                            Err(e) => cx.jobs.report_error("Rendering the transplant video", e),
                        }
                    }
                }
                motion::video_size_combo(ui, "transplant video size", &mut self.video_size);
                let exports = cx.state.ws.dir().join(motion::EXPORTS_DIR);
                motion::choose_file_checkbox(ui, &mut self.choose_file, &exports);
                if ui.button("⛶ Full screen").clicked() {
                    *cx.presenter = true;
                    ui.ctx()
                        .send_viewport_cmd(egui::ViewportCommand::Fullscreen(true));
                }
                ui.separator();
                ui.label("camera yaw");
                ui.add(egui::Slider::new(&mut self.yaw_deg, -60.0..=60.0).suffix("°"));
            });
        } else if ui.button("Leave full screen (Esc)").clicked() {
            *cx.presenter = false;
            ui.ctx()
                .send_viewport_cmd(egui::ViewportCommand::Fullscreen(false));
        }
        cx.player.load(shown.clip.clone());
        cx.player.transport_ui(ui);
        let t = cx.player.position_s();
        let frame_of = |a: &HeadAngles| -> [f64; 3] {
            if a.is_empty() {
                return [0.0; 3];
            }
            let k = ((t * a.rate_hz).floor().max(0.0) as usize).min(a.len() - 1);
            a.deg[k]
        };
        if cx.heads.is_none() {
            empty(
                ui,
                "No 3D renderer",
                "The head views need the wgpu renderer (run the workbench window).",
            );
            return;
        }
        let (left_mesh, right_mesh) = (
            self.mesh(cx, shown.left_head),
            self.mesh(cx, shown.right_head),
        );
        let captions = match &self.running {
            Some(r) if r.story == shown.id && r.mode == self.mode => {
                (r.left.clone(), r.right.clone())
            }
            _ => shown.captions.clone(),
        };
        let yaw = self.yaw_deg;
        ui.add_space(6.0);
        let avail = ui.available_size();
        ui.horizontal(|ui| {
            let w = (avail.x - 12.0) / 2.0;
            let h = (avail.y - 28.0).max(120.0);
            for (i, (mesh, ang, caption)) in [
                (left_mesh, frame_of(shown.left.angles()), &captions.0),
                (right_mesh, frame_of(shown.right.angles()), &captions.1),
            ]
            .into_iter()
            .enumerate()
            {
                ui.vertical(|ui| {
                    let (rect, _) = ui.allocate_exact_size(egui::vec2(w, h), egui::Sense::hover());
                    ui.painter()
                        .rect_filled(rect, 6.0, egui::Color32::from_rgb(0x20, 0x24, 0x2b));
                    let mut view = HeadView::new(mesh).with_angles(ang);
                    view.camera = view.camera.orbit(yaw, 0.0);
                    egui_view::paint(
                        ui.painter(),
                        egui::Id::unique(("transplant head", i)),
                        rect,
                        view,
                    );
                    ui.horizontal(|ui| {
                        ui.label(RichText::new(caption).strong());
                        ui.monospace(format!(
                            "θ {:+5.1}°  φ {:+5.1}°  ψ {:+5.1}°",
                            ang[0], ang[1], ang[2]
                        ));
                    });
                });
            }
        });
    }

    /// Head A, or head B (this panel's loaded mesh, else the built-in second skin); built afresh only
    /// without the renderer's heads (a video rendered from a window with none).
    fn mesh(&self, cx: &AppCtx<'_>, head: Head) -> MeshHandle {
        match head {
            Head::A => cx
                .heads
                .map(|h| h.a.clone())
                .unwrap_or_else(|| MeshHandle::new(crate::mesh::builtin::head())),
            Head::B => self
                .mesh_b
                .clone()
                .or_else(|| cx.heads.map(|h| h.b.clone()))
                .unwrap_or_else(|| MeshHandle::new(super::super::workbench::second_builtin_head())),
        }
    }

    /// What a transplant of story `idx` shows (gesture, or prosody from the story's speech), or a
    /// notice of what is missing (None).
    fn story_shown(&self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>, idx: usize) -> Option<Shown> {
        let story = &cx.state.session.stories[idx];
        let story_id = story.id.clone();
        let Some(angles) = story.angles.clone() else {
            empty(
                ui,
                "No head motion for this story",
                "Track its video (Tracking panel) or pick another story.",
            );
            return None;
        };
        let clip = story_clip(story, "transplant");
        let audio_path = story.audio_path.clone();
        if self.mode == Mode::Gesture {
            return Some(Shown {
                id: story_id.clone(),
                clip,
                left: Motion::Story(angles.clone()),
                right: Motion::Story(angles),
                left_head: Head::A,
                right_head: Head::B,
                audio_path,
                captions: ("head A".into(), "head B".into()),
                run_captions: (
                    format!("{story_id} on head A"),
                    format!("{story_id} on head B"),
                ),
                what: format!("the gesture transplant of {story_id}"),
                video_name: format!("{story_id}.gesture-transplant.mp4"),
                clock: 0,
            });
        }
        let synthesis = cx
            .state
            .analysis
            .synthesis
            .as_ref()
            .filter(|s| s.story.as_deref() == Some(story_id.as_str()));
        if let Some(s) = synthesis {
            return Some(Shown {
                id: story_id.clone(),
                clip,
                left: Motion::Story(angles),
                right: Motion::Series(s.synthesized.clone()),
                left_head: Head::A,
                right_head: Head::A,
                audio_path,
                captions: ("recorded".into(), "synthesized".into()),
                run_captions: (
                    format!("{story_id}: recorded motion"),
                    format!("{story_id}: synthesized from its speech"),
                ),
                what: format!("the prosody transplant of {story_id}"),
                video_name: format!("{story_id}.prosody-transplant.mp4"),
                clock: 1,
            });
        }
        if cx.state.analysis.engine.model().is_none() {
            empty(
                ui,
                "Prosody transplant needs a trained model",
                "Train Stages I and II (Patterns, Joint model); then synthesize from this story's \
                 speech, and this view plays the model's motion next to the speaker's own.",
            );
            return None;
        }
        // A model, but no synthesis from this story's speech (perhaps one from another story's,
        // or from a speech file that is no story: the Synthesis panel keeps one synthesis).
        let last = cx.state.analysis.synthesis.as_ref();
        let other = last.and_then(|s| s.story.clone());
        let outside = last
            .filter(|s| s.story.is_none())
            .map(|s| super::super::workbench::short(&s.wav));
        empty(
            ui,
            &format!("No synthesis from {story_id}'s speech yet"),
            &match (other, outside) {
                (Some(o), _) => format!(
                    "The last synthesis is from {o}'s speech: pick {o} above, or synthesize from \
                     {story_id}'s speech here."
                ),
                (None, Some(f)) => format!(
                    "The last synthesis is from {f}, which is no story of this corpus: choose \
                     \"A speech file\" above to play it beside a still head, or synthesize from \
                     {story_id}'s speech here."
                ),
                (None, None) => "Synthesize from this story's speech; this view then plays the \
                                 model's motion next to the speaker's own."
                    .into(),
            },
        );
        if ui
            .button(format!("Synthesize from {story_id}'s speech"))
            .clicked()
        {
            cx.state
                .actions
                .push(super::super::workbench::Action::Synthesize(
                    story.audio_path.clone(),
                ));
        }
        None
    }

    /// What a prosody transplant from a speech file that is no story shows: the still head beside
    /// the model's motion, or a notice of what is missing (None).
    fn file_shown(&mut self, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) -> Option<Shown> {
        if cx.jobs.is_busy(super::super::engine::SYNTHESIS) {
            let name = cx
                .state
                .ws
                .file
                .synthesis_wav
                .as_ref()
                .map(|w| super::super::workbench::short(&cx.state.ws.resolve(w)))
                .unwrap_or_else(|| "the speech".into());
            empty(
                ui,
                &format!("Synthesizing from {name}…"),
                "This view plays the model's motion from that speech once it is ready (the \
                 status bar shows the progress).",
            );
            return None;
        }
        let Some(s) = Self::file_synthesis(cx) else {
            if cx.state.analysis.engine.model().is_none() {
                empty(
                    ui,
                    "Prosody transplant needs a trained model",
                    "Train Stages I and II (Patterns, Joint model); then pick a speech file, and this \
                     view plays the model's motion from it.",
                );
            } else if let Some(o) = cx
                .state
                .analysis
                .synthesis
                .as_ref()
                .and_then(|s| s.story.clone())
            {
                empty(
                    ui,
                    "The last synthesis is from a story's speech",
                    &format!(
                        "It is {o}'s speech: choose \"A story's speech\" above to play the model's \
                         motion from it beside the story's own, or pick a speech file that is no \
                         story."
                    ),
                );
            } else {
                empty(
                    ui,
                    "No synthesis from a speech file yet",
                    "Pick a WAV (Speech file… above, or the Synthesis panel): the model synthesizes \
                     head motion from it, and this view plays that motion with the speech, beside a \
                     still head, since such speech has no recorded motion.",
                );
            }
            return None;
        };
        let name = super::super::workbench::short(&s.wav);
        let still = match &self.still {
            Some((made_for, still)) if Arc::ptr_eq(made_for, &s.synthesized) => still.clone(),
            _ => {
                let still = Arc::new(still_head(&s.synthesized));
                self.still = Some((s.synthesized.clone(), still.clone()));
                still
            }
        };
        Some(Shown {
            id: format!("file:{}:{}", s.wav.display(), s.seed),
            clip: Clip {
                key: format!("transplant:file:{}:{}", s.wav.display(), s.seed),
                audio: Some(s.audio.clone()),
                start_s: 0.0,
                end_s: s.audio.duration_s(),
            },
            left: Motion::Series(still),
            right: Motion::Series(s.synthesized.clone()),
            left_head: Head::A,
            right_head: Head::A,
            audio_path: s.wav.clone(),
            captions: ("still head".into(), "synthesized".into()),
            run_captions: (
                format!("{name}: no recorded motion (still head)"),
                format!("{name}: synthesized by this model"),
            ),
            what: format!("the prosody transplant of {name}"),
            video_name: format!(
                "{}.prosody-transplant.mp4",
                s.wav
                    .file_stem()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "speech".into())
            ),
            clock: 1,
        })
    }
}

/// What the two heads of a transplant show, whichever its source.
struct Shown {
    /// The story's id, or `file:<path>:<seed>` for a speech file's synthesis.
    id: String,
    /// The transport's clip (the speech).
    clip: Clip,
    left: Motion,
    right: Motion,
    left_head: Head,
    right_head: Head,
    /// The speech muxed into a rendered video.
    audio_path: PathBuf,
    /// The heads' captions before a start, and once started.
    captions: (String, String),
    run_captions: (String, String),
    /// For the status bar: "the gesture transplant of story1".
    what: String,
    /// The rendered video's proposed file name.
    video_name: String,
    /// Which pane's motion times a rendered video.
    clock: usize,
}

/// Which of the two head meshes a pane shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Head {
    A,
    B,
}

/// A pane's motion: a story's recorded angles (shared with the session, copied only into a rendered
/// video) or a series of the panel's own.
enum Motion {
    Story(Arc<crate::app::session::AnglesData>),
    Series(Arc<HeadAngles>),
}

impl Motion {
    fn angles(&self) -> &HeadAngles {
        match self {
            Motion::Story(a) => &a.angles,
            Motion::Series(a) => a,
        }
    }

    fn shared(&self) -> Arc<HeadAngles> {
        match self {
            Motion::Story(a) => Arc::new(a.angles.clone()),
            Motion::Series(a) => a.clone(),
        }
    }
}

/// A head held at `motion`'s mean pose for as long as `motion` lasts, at its rate: the reference beside
/// motion synthesized from speech that has no recorded motion. The mean is the shown motion's own (not
/// Table 1's mean pose, the training motion's), so the two heads differ only by the movement.
fn still_head(motion: &HeadAngles) -> HeadAngles {
    let n = motion.len().max(1) as f64;
    let mut mean = [0.0; 3];
    for f in &motion.deg {
        for (m, x) in mean.iter_mut().zip(f) {
            *m += x / n;
        }
    }
    HeadAngles {
        rate_hz: motion.rate_hz,
        deg: vec![mean; motion.len()],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_still_head_holds_the_mean_pose_for_the_whole_motion() {
        let motion = HeadAngles {
            rate_hz: 30.0,
            deg: vec![[1.0, -2.0, 4.0], [3.0, 2.0, 0.0], [5.0, 3.0, -1.0]],
        };
        let still = still_head(&motion);
        assert_eq!(still.rate_hz, 30.0);
        assert_eq!(still.deg, vec![[3.0, 1.0, 1.0]; 3]);
        let none = still_head(&HeadAngles {
            rate_hz: 25.0,
            deg: vec![],
        });
        assert!(none.deg.is_empty());
    }
}
