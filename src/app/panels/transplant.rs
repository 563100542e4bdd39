//! Transplant panel (the presenter's view): two rendered heads side by side under one play/pause/scrub,
//! with the speech in sync.
//!
//! - **Gesture transplant**: speaker A's head motion and speech animate head mesh A and a second mesh B
//!   (the built-in head in another skin, or a glTF/OBJ file).
//! - **Prosody transplant**: model A driven by speaker B's speech — the left head shows B's own motion,
//!   the right head the motion synthesized from B's speech by A's model (needs a trained model: the
//!   Synthesis panel).
//!
//! Full screen hides everything but the heads and the transport (Esc leaves it).

use std::path::PathBuf;
use std::sync::Arc;

use egui::RichText;

use crate::gesture::angles::HeadAngles;
use crate::render::egui_view;
use crate::render::{HeadView, MeshHandle};

use super::super::motion::{self, MotionExport, MotionFormat, MotionPane};

use super::super::theme;
use super::super::workbench::AppCtx;
use super::{
    Pick, empty, header, load_story_clip, no_corpus, pick_file, picked_story, save_file,
    story_picker,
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
    pub story: String,
    pub left: String,
    pub right: String,
}

pub struct TransplantPanel {
    pub mode: Mode,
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
}

impl Default for TransplantPanel {
    fn default() -> Self {
        Self {
            mode: Mode::Gesture,
            running: None,
            mesh_b: None,
            mesh_b_error: None,
            yaw_deg: 0.0,
            pending_video: None,
            video_size: motion::DEFAULT_VIDEO_SIZE,
            choose_file: false,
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

    /// What "Render video…" renders for the transplant `mode` of story `story_id`, as the panel shows it
    /// now: heads A and B (gesture) or the recorded and synthesized motion on head A (prosody), the
    /// camera yaw, the video size, the story's speech and the protected inputs.
    fn video_export(
        &self,
        cx: &AppCtx<'_>,
        mode: Mode,
        story_id: &str,
    ) -> Result<MotionExport, String> {
        let story = cx
            .state
            .session
            .index_of(story_id)
            .map(|i| &cx.state.session.stories[i])
            .ok_or_else(|| format!("story {story_id} is not loaded"))?;
        let recorded = story
            .angles
            .as_ref()
            .map(|a| Arc::new(a.angles.clone()))
            .ok_or_else(|| format!("story {story_id} has no head motion (track it first)"))?;
        let audio = story.audio_path.clone();
        let a = cx
            .heads
            .map(|h| h.a.clone())
            .unwrap_or_else(|| MeshHandle::new(crate::mesh::builtin::head()));
        let b = self
            .mesh_b
            .clone()
            .or_else(|| cx.heads.map(|h| h.b.clone()))
            .unwrap_or_else(|| MeshHandle::new(super::super::workbench::second_builtin_head()));
        let yaw_deg = self.yaw_deg;
        let pane = |angles: &Arc<HeadAngles>, mesh: &MeshHandle| MotionPane {
            angles: angles.clone(),
            mesh: mesh.clone(),
            yaw_deg,
        };
        let (panes, clock, what) = match mode {
            Mode::Gesture => (
                vec![pane(&recorded, &a), pane(&recorded, &b)],
                0,
                format!("the gesture transplant of {story_id}"),
            ),
            Mode::Prosody => {
                let synth =
                    super::synthesis::synthesized_for(cx.state, story_id).ok_or_else(|| {
                        format!(
                            "no motion synthesized from {story_id}'s speech: synthesize it in the \
                         Synthesis panel first"
                        )
                    })?;
                (
                    vec![pane(&recorded, &a), pane(&Arc::new(synth), &a)],
                    1,
                    format!("the prosody transplant of {story_id}"),
                )
            }
        };
        // The story's speech is among the loaded stories' files.
        let inputs = motion::protected_inputs(cx.state);
        Ok(MotionExport {
            what,
            format: MotionFormat::Video,
            panes,
            clock,
            audio: Some(audio),
            pane_size: self.video_size,
            inputs,
        })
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
                idx = story_picker(ui, cx).unwrap_or(0);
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
        let story = &cx.state.session.stories[idx];
        let story_id = story.id.clone();
        let Some(angles) = story.angles.clone() else {
            empty(
                ui,
                "No head motion for this story",
                "Track its video (Tracking panel) or pick another story.",
            );
            return;
        };
        let synthesized = super::synthesis::synthesized_for(cx.state, &story_id);
        if self.mode == Mode::Prosody && synthesized.is_none() {
            if cx.state.analysis.engine.model().is_none() {
                empty(
                    ui,
                    "Prosody transplant needs a trained model",
                    "Train Stages I and II (Patterns, Joint model); then synthesize from this story's \
                     speech, and this view plays the model's motion next to the speaker's own.",
                );
                return;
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
                        "The last synthesis is from {f}, which is no story of this corpus: the \
                         Synthesis panel plays it (there is no recorded motion to set beside it). \
                         To show another speaker's speech here, add their recording (speech and \
                         head motion) to the corpus as a test story (Import panel; it then counts \
                         in Table 1, and as a train story it would change the model), then \
                         synthesize from it."
                    ),
                    (None, None) => {
                        "Synthesize from this story's speech; this view then plays the \
                                     model's motion next to the speaker's own."
                            .into()
                    }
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
            return;
        }
        if !presenter {
            ui.horizontal(|ui| {
                let start = ui.add(
                    egui::Button::new(RichText::new("▶ Start transplant").strong())
                        .fill(theme::ACCENT.gamma_multiply(0.6)),
                );
                if start.clicked() {
                    let (left, right) = match self.mode {
                        Mode::Gesture => (
                            format!("{story_id} on head A"),
                            format!("{story_id} on head B"),
                        ),
                        Mode::Prosody => (
                            format!("{story_id}: recorded motion"),
                            format!("{story_id}: synthesized from its speech"),
                        ),
                    };
                    self.running = Some(Run {
                        mode: self.mode,
                        story: story_id.clone(),
                        left,
                        right,
                    });
                    load_story_clip(cx, idx, "transplant");
                    cx.player.seek(0.0);
                    cx.player.play();
                }
                if ui
                    .button(MotionFormat::Video.button(self.choose_file))
                    .on_hover_text(
                        "An MP4 of the two heads side by side with the story's speech, at the size chosen \
                         beside this button and the camera yaw set here, timed by the right head's motion in a \
                         prosody transplant; needs ffmpeg",
                    )
                    .clicked()
                {
                    let kind = match self.mode {
                        Mode::Gesture => "gesture",
                        Mode::Prosody => "prosody",
                    };
                    let name = format!("{story_id}.{kind}-transplant.mp4");
                    match self.video_export(cx, self.mode, &story_id) {
                        Ok(e) if self.choose_file => {
                            self.pending_video = Some(e);
                            save_file(
                                cx.jobs,
                                Pick::TransplantVideo,
                                &name,
                                &[("Video", MotionFormat::Video.extensions())],
                            );
                        }
                        Ok(e) => {
                            let exports = cx.state.ws.dir().join(motion::EXPORTS_DIR);
                            match motion::export_name(cx.jobs, &exports, &name) {
                                Ok(out) => motion::spawn(cx.jobs, e, out),
                                Err(e) => cx.jobs.report_error("Rendering the transplant video", e),
                            }
                        }
                        Err(e) => cx.jobs.report_error("Rendering the transplant video", e),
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
        load_story_clip(cx, idx, "transplant");
        cx.player.transport_ui(ui);
        let t = cx.player.position_s();
        let frame_of = |a: &crate::gesture::angles::HeadAngles| -> [f64; 3] {
            if a.is_empty() {
                return [0.0; 3];
            }
            let k = ((t * a.rate_hz).floor().max(0.0) as usize).min(a.len() - 1);
            a.deg[k]
        };
        let left_angles = frame_of(&angles.angles);
        let right_angles = match (self.mode, &synthesized) {
            (Mode::Prosody, Some(s)) => frame_of(s),
            _ => left_angles,
        };
        let Some(heads) = cx.heads else {
            empty(
                ui,
                "No 3D renderer",
                "The head views need the wgpu renderer (run the workbench window).",
            );
            return;
        };
        let mesh_b = self.mesh_b.clone().unwrap_or_else(|| heads.b.clone());
        let (left_mesh, right_mesh) = match self.mode {
            Mode::Gesture => (heads.a.clone(), mesh_b),
            Mode::Prosody => (heads.a.clone(), heads.a.clone()),
        };
        let captions = match &self.running {
            Some(r) if r.story == story_id && r.mode == self.mode => {
                (r.left.clone(), r.right.clone())
            }
            _ => match self.mode {
                Mode::Gesture => ("head A".to_owned(), "head B".to_owned()),
                Mode::Prosody => ("recorded".to_owned(), "synthesized".to_owned()),
            },
        };
        let yaw = self.yaw_deg;
        ui.add_space(6.0);
        let avail = ui.available_size();
        ui.horizontal(|ui| {
            let w = (avail.x - 12.0) / 2.0;
            let h = (avail.y - 28.0).max(120.0);
            for (i, (mesh, ang, caption)) in [
                (left_mesh, left_angles, &captions.0),
                (right_mesh, right_angles, &captions.1),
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
}
