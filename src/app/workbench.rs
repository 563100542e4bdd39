//! The workbench shell: [`Workbench`] is the `eframe::App`. Each frame it applies finished jobs (within a
//! time budget), runs queued [`Action`]s, handles shortcuts and the quit guard, and draws the top bar
//! (workspace menu, undo/redo), the panel list, the status bar (jobs with progress and cancel, errors,
//! sound) and the current panel.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use egui::{Align, Layout, RichText};

use crate::mesh::builtin;
use crate::render::MeshHandle;

use super::jobs::{Jobs, Waker, apply};
use super::panels::{self, Panels};
use super::playback::Player;
use super::session::{self, Session};
use super::workspace::{Workspace, WorkspaceError, WorkspaceFile};
use super::{demo, engine, theme};

/// Time the UI spends applying finished jobs per frame.
pub const DRAIN_BUDGET: Duration = Duration::from_millis(4);

/// The panels, in the order of the work.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Panel {
    Import,
    Tracking,
    Prosody,
    Patterns,
    Segments,
    Joint,
    Synthesis,
    Transplant,
}

impl Panel {
    pub const ALL: [Panel; 8] = [
        Panel::Import,
        Panel::Tracking,
        Panel::Prosody,
        Panel::Patterns,
        Panel::Segments,
        Panel::Joint,
        Panel::Synthesis,
        Panel::Transplant,
    ];

    pub fn title(self) -> &'static str {
        match self {
            Panel::Import => "Import",
            Panel::Tracking => "Tracking",
            Panel::Prosody => "Prosody",
            Panel::Patterns => "Patterns",
            Panel::Segments => "Segments",
            Panel::Joint => "Joint model",
            Panel::Synthesis => "Synthesis",
            Panel::Transplant => "Transplant",
        }
    }

    pub fn icon(self) -> &'static str {
        match self {
            Panel::Import => "📂",
            Panel::Tracking => "🎥",
            Panel::Prosody => "🔊",
            Panel::Patterns => "📈",
            Panel::Segments => "✂",
            Panel::Joint => "🔗",
            Panel::Synthesis => "✨",
            Panel::Transplant => "👥",
        }
    }

    /// The lower-case name used on the command line (`--panel joint`).
    pub fn key(self) -> &'static str {
        match self {
            Panel::Import => "import",
            Panel::Tracking => "tracking",
            Panel::Prosody => "prosody",
            Panel::Patterns => "patterns",
            Panel::Segments => "segments",
            Panel::Joint => "joint",
            Panel::Synthesis => "synthesis",
            Panel::Transplant => "transplant",
        }
    }

    pub fn subtitle(self) -> &'static str {
        match self {
            Panel::Import => "corpus, split, check",
            Panel::Tracking => "video to Euler angles (§2.1)",
            Panel::Prosody => "pitch, intensity (§2.2)",
            Panel::Patterns => "Stage I, α/β vs M (§3.1)",
            Panel::Segments => "annotate gesture labels",
            Panel::Joint => "Stage II, Γgp (§3.2)",
            Panel::Synthesis => "speech to head motion (§4)",
            Panel::Transplant => "two heads, one story",
        }
    }
}

/// How the workbench starts.
#[derive(Debug, Clone)]
pub enum Start {
    /// The built-in demo workspace (generated on first launch).
    Demo,
    /// A saved workspace file.
    File(PathBuf),
    /// A workspace document not read from disk (tests); `path` is where it would be saved.
    Document {
        file: Box<WorkspaceFile>,
        path: Option<PathBuf>,
    },
}

#[derive(Debug, Clone)]
pub struct Options {
    pub start: Start,
    /// Open a sound device for playback (off in tests and benchmarks).
    pub sound: bool,
    /// Write the autosave copy after this long with unsaved changes.
    pub autosave_after: Duration,
    /// Parameters of the demo speaker (smaller in tests).
    pub demo_params: Option<crate::corpus::synthetic::SynthParams>,
    /// The panel shown first (default: Prosody).
    pub panel: Option<Panel>,
    /// Written (empty) once the corpus is loaded and no job is pending: scripts wait for it.
    pub ready_file: Option<PathBuf>,
    /// Run the analysis (Stages I and II) by itself once the corpus is ready (off in tests that do not
    /// look at it).
    pub analyse: bool,
    /// The window clears to the central panel's colour ([`eframe::App::clear_color`]) instead of the
    /// central panel painting its background: the same picture with one full-window layer less to
    /// rasterise (about 44 ms a frame at 1600×1000 on lavapipe). Off where nothing clears to that colour
    /// (egui_kittest snapshots clear to transparent).
    pub background_by_clear_color: bool,
    /// Where the list of recent workspaces is kept ([`super::recent`]; `None`: in memory only, as in
    /// tests; the window keeps it in the user's data folder).
    pub recent_file: Option<PathBuf>,
}

/// The central panel's background.
pub const CENTRAL_FILL: egui::Color32 = egui::Color32::from_rgb(0x16, 0x18, 0x1c);

impl Default for Options {
    fn default() -> Self {
        Self {
            start: Start::Demo,
            sound: true,
            autosave_after: Duration::from_secs(20),
            demo_params: None,
            panel: None,
            ready_file: None,
            analyse: true,
            background_by_clear_color: false,
            recent_file: None,
        }
    }
}

/// Follow-up work queued by job results and panels, run by the workbench (which owns the job list).
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// (Re)load the corpus of the workspace.
    LoadCorpus,
    /// Compute the prosody stream of every loaded story.
    ProsodyAll,
    /// Open another workspace (after the unsaved-changes guard).
    Open(PathBuf),
    /// Open the demo workspace (generating it when missing).
    OpenDemo,
    /// Show a panel.
    Show(Panel),
    /// A file chosen in a dialog, for the given purpose.
    Picked(panels::Pick, PathBuf),
    /// Synthesize head motion from a speech file with the trained models.
    Synthesize(PathBuf),
    /// Evaluate the trained models on the test split (Table 1).
    Evaluate,
    /// Run the analysis stages again (after a failure or a cancel).
    RunAnalysis,
    /// Save the trained model (with the pattern names) and the training stories' TextGrids.
    Export,
    /// Track a video story into the corpus's `tracked/<story>.csv` (§2.1), as `track --corpus` does.
    Track(String),
}

/// Everything job results are applied to.
pub struct State {
    pub ws: Workspace,
    pub session: Session,
    pub actions: Vec<Action>,
    /// Set while the demo speaker is being generated.
    pub generating_demo: bool,
    /// Non-error messages for the status bar (most recent last).
    pub messages: Vec<String>,
    /// Errors found by job results (source, message), moved to the error list each frame.
    pub errors: Vec<(String, String)>,
    /// The analysis results (Stage I, II, synthesis) of this session.
    pub analysis: panels::AnalysisState,
    /// The recently used workspaces ("Open recent").
    pub recent: super::recent::Recent,
    /// Set once a file dialog could not open (this desktop offers no file chooser), so that the message
    /// saying so is said once; each dialog that cannot open asks for a typed path instead
    /// ([`panels::PathPrompt`]). With the native dialogs off (the headless harness) every dialog does
    /// so while it is set, as on such a desktop.
    pub no_file_chooser: bool,
    /// The typed-path dialog being shown, if any.
    pub path_prompt: Option<panels::PathPrompt>,
}

impl State {
    /// Puts a workspace just opened from its file or saved first in the recent list (not the demo,
    /// which has its own menu item); a list that cannot be read or saved goes to the error list.
    pub fn note_recent(&mut self, path: &std::path::Path) {
        if crate::fsutil::same_target(path, &demo::workspace_path()) {
            return;
        }
        if let Some(e) = self.recent.add(path) {
            self.errors.push(("Recent workspaces".into(), e));
        }
    }
}

/// The shared head meshes of the 3D views (present when the wgpu renderer is).
pub struct Heads {
    pub a: MeshHandle,
    pub b: MeshHandle,
}

/// What panels get each frame.
pub struct AppCtx<'a> {
    pub state: &'a mut State,
    pub jobs: &'a mut Jobs<State>,
    pub player: &'a mut Player,
    pub heads: Option<&'a Heads>,
    pub waker: &'a Waker,
    /// The story the panels show (chosen in any panel's story picker).
    pub story: &'a mut Option<String>,
    pub presenter: &'a mut bool,
}

/// The width of the panel list on the left, in points (the rest of the window is the panel's).
pub const PANEL_LIST_WIDTH: f32 = 196.0;

pub struct Workbench {
    pub state: State,
    pub jobs: Jobs<State>,
    pub panel: Panel,
    pub panels: Panels,
    pub player: Player,
    pub heads: Option<Heads>,
    pub story: Option<String>,
    /// Presenter mode: only the current panel, full screen.
    pub presenter: bool,
    waker: Waker,
    opts: Options,
    /// The unsaved-changes dialog is open; with `Some`, it was opened to switch workspace.
    guard: Option<Option<Action>>,
    /// "Save as…" of that dialog is choosing a file (an answer after the dialog was closed saves but
    /// does not go ahead).
    guard_save_as: bool,
    /// That "Save as…" wrote the workspace: go ahead with what the dialog guards.
    guard_saved: bool,
    allow_close: bool,
    recover: Option<WorkspaceFile>,
    show_errors: bool,
    /// The status line: the numbers of errors, messages and finished jobs it has seen, and the newest
    /// error (when it was reported, and its text) while nothing newer happened (an error would
    /// otherwise only change the counter).
    status_seen: (usize, usize, usize),
    status_error: Option<(Instant, String)>,
    last_prosody_params: Option<crate::prosody::ProsodyParams>,
    /// Durations of the last frames' UI code (seconds), for the benchmark.
    pub frame_times: Vec<f64>,
}

impl Workbench {
    /// Builds the workbench. `render_state`: the wgpu renderer, for the 3D head views (None: no heads).
    pub fn new(
        ctx: &egui::Context,
        render_state: Option<&egui_wgpu::RenderState>,
        opts: Options,
    ) -> Self {
        theme::apply(ctx);
        let heads = render_state.map(|rs| {
            crate::render::egui_view::install(
                rs,
                crate::render::egui_view::EguiTarget::from_render_state(rs),
            );
            Heads {
                a: MeshHandle::new(builtin::head()),
                b: MeshHandle::new(second_builtin_head()),
            }
        });
        let c2 = ctx.clone();
        let waker: Waker = Arc::new(move || c2.request_repaint());
        let (recent, recent_problem) = super::recent::Recent::load(opts.recent_file.clone());
        let mut wb = Self {
            state: State {
                ws: Workspace::new(WorkspaceFile::default(), None),
                session: Session::default(),
                actions: Vec::new(),
                generating_demo: false,
                messages: Vec::new(),
                errors: recent_problem
                    .map(|e| ("Recent workspaces".to_owned(), e))
                    .into_iter()
                    .collect(),
                analysis: panels::AnalysisState::default(),
                recent,
                no_file_chooser: false,
                path_prompt: None,
            },
            jobs: Jobs::new(waker.clone()),
            panel: opts.panel.unwrap_or(Panel::Prosody),
            panels: Panels::default(),
            player: Player::new(opts.sound),
            heads,
            story: None,
            presenter: false,
            waker,
            guard: None,
            guard_save_as: false,
            guard_saved: false,
            allow_close: false,
            recover: None,
            show_errors: false,
            status_seen: (0, 0, 0),
            status_error: None,
            last_prosody_params: None,
            frame_times: Vec::new(),
            opts: opts.clone(),
        };
        wb.start(opts.start);
        wb
    }

    /// Whether the window is closing (the unsaved-changes dialog, if any, let it).
    pub fn is_closing(&self) -> bool {
        self.allow_close
    }

    /// Whether the "Recover unsaved changes?" dialog is up (an autosave copy is offered).
    pub fn offers_recovery(&self) -> bool {
        self.recover.is_some()
    }

    fn start(&mut self, start: Start) {
        self.player.unload();
        self.story = None;
        self.state.session = Session {
            generation: self.state.session.generation + 1,
            ..Session::default()
        };
        self.state.analysis = panels::AnalysisState::default();
        // The panels' own fields (a speech path typed in, a chosen mesh, a selection) belong to the
        // workspace they were filled in: none carries over into the next one.
        self.panels = Panels::default();
        self.recover = None;
        match start {
            Start::Demo => {
                let path = demo::workspace_path();
                if demo::exists(&path) {
                    self.open_file(path);
                } else {
                    self.generate_demo(path);
                }
            }
            Start::File(path) => self.open_file(path),
            Start::Document { file, path } => {
                self.state.ws = Workspace::new(*file, path);
                self.state.actions.push(Action::LoadCorpus);
            }
        }
    }

    fn open_file(&mut self, path: PathBuf) {
        match Workspace::open(&path) {
            Ok(ws) => {
                self.state.ws = ws;
                self.state.note_recent(&path);
                self.offer_recovery();
                self.state.actions.push(Action::LoadCorpus);
            }
            // No file yet: a new workspace that will be saved there.
            Err(WorkspaceError::File(e)) if e.source.kind() == std::io::ErrorKind::NotFound => {
                self.state.ws = Workspace::new(WorkspaceFile::default(), Some(path));
                self.panel = Panel::Import;
            }
            // A file that cannot be read is never written over: an empty document stands in for
            // it, its autosave copy is offered, and only "Save as" writes.
            Err(e) => {
                self.jobs.report_error(
                    "Opening the workspace",
                    format!(
                        "{e}. The file is left as it is: this window shows an empty workspace, \
                         which only \"Save as…\" in the Workspace menu writes"
                    ),
                );
                self.state.ws = Workspace::unreadable(&path, &e);
                self.offer_recovery();
                self.panel = Panel::Import;
            }
        }
    }

    /// Offers the workspace's autosave copy for recovery; one that cannot be read is set aside (the
    /// next autosave would replace it) and reported.
    fn offer_recovery(&mut self) {
        self.recover = self.state.ws.recoverable();
        match self.state.ws.set_aside_unreadable_autosave() {
            Ok(None) => {}
            Ok(Some((aside, why))) => self.jobs.report_error(
                "Recovering unsaved changes",
                format!(
                    "The autosave copy cannot be read: {why}. It is kept as {}, where the next \
                     autosave does not replace it",
                    aside.display()
                ),
            ),
            Err(e) => self.jobs.report_error(
                "Recovering unsaved changes",
                format!("The autosave copy cannot be read, nor moved aside: {e}"),
            ),
        }
    }

    fn generate_demo(&mut self, path: PathBuf) {
        // The generation writes (or keeps) the workspace file: the stand-in meanwhile saves nothing.
        self.state.ws = Workspace::placeholder(&path, "the demo's generation writes this file");
        self.state.generating_demo = true;
        let params = self
            .opts
            .demo_params
            .clone()
            .unwrap_or_else(demo::synth_params);
        let name = format!(
            "Generating the demo speaker ({} stories × {:.0} s{})",
            params.stories,
            params.story_seconds,
            if params.video { ", stereo video" } else { "" }
        );
        self.jobs.spawn("demo", name, move |ctl| {
            let file = demo::generate(&path, &params, ctl)?;
            Ok(apply(move |s: &mut State| {
                s.generating_demo = false;
                s.ws = Workspace::new(file, Some(path));
                s.actions.push(Action::LoadCorpus);
                Ok(())
            }))
        });
    }

    /// The panels and what they get, borrowed apart.
    pub fn panels_and_ctx(&mut self) -> (&mut Panels, AppCtx<'_>) {
        (
            &mut self.panels,
            AppCtx {
                state: &mut self.state,
                jobs: &mut self.jobs,
                player: &mut self.player,
                heads: self.heads.as_ref(),
                waker: &self.waker,
                story: &mut self.story,
                presenter: &mut self.presenter,
            },
        )
    }

    /// Runs queued actions (they may start jobs).
    fn run_actions(&mut self) {
        for (source, message) in std::mem::take(&mut self.state.errors) {
            self.jobs.report_error(source, message);
        }
        let actions = std::mem::take(&mut self.state.actions);
        for a in actions {
            match a {
                Action::LoadCorpus => self.load_corpus(),
                Action::ProsodyAll => self.prosody_all(),
                Action::Open(p) => self.switch(Action::Open(p)),
                Action::OpenDemo => self.switch(Action::OpenDemo),
                Action::Show(p) => self.panel = p,
                Action::Picked(panels::Pick::SaveWorkspaceAsThenGo, path) => {
                    let asked = std::mem::take(&mut self.guard_save_as);
                    // Not over the workspace the switch is about to open (nor where it will be
                    // made, for a demo not generated yet): the switch would then open this one's
                    // edits in its place, and its own content would be gone.
                    let next = match self.guard.as_ref() {
                        Some(Some(Action::Open(p))) => Some(p.clone()),
                        Some(Some(Action::OpenDemo)) => Some(demo::workspace_path()),
                        _ => None,
                    };
                    if asked && next.is_some_and(|next| crate::fsutil::same_target(&path, &next)) {
                        self.jobs.report_error(
                            "Saving the workspace",
                            format!(
                                "{}: it is the workspace about to be opened; choose another file \
                                 (nothing was written)",
                                path.display()
                            ),
                        );
                        self.show_errors = true;
                    } else if panels::save_workspace_as(&mut self.state, &mut self.jobs, &path) {
                        self.guard_saved = asked && self.guard.is_some();
                    } else {
                        // The dialog stays (a save as over a file the workspace reads, or one
                        // that cannot be written), and the error list says why.
                        self.show_errors = true;
                    }
                }
                Action::Picked(purpose, path) => {
                    let (panels, mut cx) = self.panels_and_ctx();
                    panels::picked(panels, &mut cx, purpose, path);
                }
                Action::Synthesize(wav) => self.synthesize(wav),
                Action::Evaluate => self.evaluate(),
                Action::RunAnalysis => engine::rerun(&mut self.state),
                Action::Export => engine::export(&mut self.state, &mut self.jobs),
                Action::Track(id) => self.track(id),
            }
        }
        self.analyse();
        // Prosody parameters edited (and the edit settled): recompute.
        let p = &self.state.ws.file.params.prosody;
        if self.last_prosody_params.as_ref() != Some(p)
            && !self.state.session.stories.is_empty()
            && !self.state.ws.history.is_editing(Instant::now())
        {
            self.prosody_all();
        }
    }

    /// Starts whatever analysis is due: Stage I once every story has angles and prosody, a retrain when
    /// the chosen M changed, Stage II once both streams are labelled.
    fn analyse(&mut self) {
        if self.opts.analyse {
            engine::tick(&mut self.state, &mut self.jobs);
        }
    }

    /// Tracks one video story in the background (progress and Cancel in the status bar); the corpus is
    /// reloaded when it is done, and the story's angles are then the tracked ones.
    fn track(&mut self, id: String) {
        #[cfg(feature = "vision")]
        {
            let Some(corpus_path) = self.state.ws.corpus_path() else {
                return;
            };
            let name = format!("Tracking {id}");
            // A workspace's cascade path is relative to the workspace's folder.
            let mut settings = self.state.ws.file.params.tracking.clone();
            if let Some(c) = &settings.cascade {
                settings.cascade = Some(self.state.ws.resolve(&c.to_string_lossy()));
            }
            let params = crate::vision::TrackerParams::with_settings(&settings);
            self.jobs.spawn("tracking", name, move |ctl| {
                let corpus = crate::corpus::Corpus::load(&corpus_path)?;
                let story = corpus
                    .manifest
                    .stories
                    .iter()
                    .find(|s| s.id == id)
                    .ok_or_else(|| anyhow::anyhow!("{}: no story `{id}`", corpus_path.display()))?;
                let out = crate::vision::corpus::track_story(&corpus, story, params, ctl)?
                    .ok_or_else(|| anyhow::anyhow!("story `{id}` has no video to track"))?;
                let summary = format!(
                    "tracked {id}: {} frames, {} lost, {:.0} frames/s",
                    out.summary.frames, out.summary.lost_frames, out.summary.fps
                );
                Ok(apply(move |s: &mut State| {
                    // The tracked file replaces whatever the workspace pointed this story at.
                    s.ws.file.tracked.remove(&id);
                    s.messages.push(summary);
                    s.actions.push(Action::LoadCorpus);
                    Ok(())
                }))
            });
        }
        #[cfg(not(feature = "vision"))]
        self.jobs.report_error(
            "Tracking",
            format!("story `{id}`: this build has no tracker (built without the `vision` feature)"),
        );
    }

    fn synthesize(&mut self, wav: PathBuf) {
        engine::synthesize(&mut self.state, &mut self.jobs, &wav);
    }

    fn evaluate(&mut self) {
        engine::evaluate(&mut self.state, &mut self.jobs);
    }

    /// Opens another workspace, asking about unsaved changes first.
    fn switch(&mut self, action: Action) {
        if self.state.ws.is_dirty() && self.state.ws.path.is_some() {
            self.guard = Some(Some(action));
            // A Save-as still choosing a file belonged to the dialog this one replaces.
            self.guard_save_as = false;
            return;
        }
        self.do_switch(action);
    }

    fn do_switch(&mut self, action: Action) {
        self.jobs.cancel_all();
        match action {
            Action::Open(p) => self.start(Start::File(p)),
            Action::OpenDemo => self.start(Start::Demo),
            _ => {}
        }
    }

    fn load_corpus(&mut self) {
        let Some(corpus) = self.state.ws.corpus_path() else {
            self.state.session = Session {
                generation: self.state.session.generation + 1,
                ..Session::default()
            };
            return;
        };
        let file = self.state.ws.file.clone();
        let dir = self.state.ws.dir();
        let generation = self.state.session.generation + 1;
        self.state.session.generation = generation;
        let name = format!("Loading the corpus {}", short(&corpus));
        self.jobs.spawn("load", name, move |ctl| {
            let mut session = session::load(&corpus, &file, &dir, ctl)?;
            session.generation = generation;
            Ok(apply(move |s: &mut State| {
                if s.session.generation != generation {
                    return Ok(());
                }
                if let Some(r) = session.report.as_ref().filter(|r| !r.ok) {
                    s.errors.push(("Checking the corpus".into(), r.to_string()));
                    if session.stories.is_empty() {
                        s.actions.push(Action::Show(Panel::Import));
                    }
                }
                s.session = session;
                s.analysis = panels::AnalysisState::default();
                s.actions.push(Action::ProsodyAll);
                Ok(())
            }))
        });
    }

    fn prosody_all(&mut self) {
        let params = self.state.ws.file.params.prosody.clone();
        self.last_prosody_params = Some(params.clone());
        let generation = self.state.session.generation;
        for story in &self.state.session.stories {
            let audio = story.audio.clone();
            let id = story.id.clone();
            let params = params.clone();
            self.jobs.spawn(
                &format!("prosody:{id}"),
                format!("Prosody of {id}"),
                move |ctl| {
                    let f = Arc::new(session::story_prosody(&audio, &params, ctl)?);
                    Ok(apply(move |s: &mut State| {
                        if s.session.generation != generation {
                            return Ok(());
                        }
                        if let Some(st) = s.session.story_mut(&id) {
                            st.prosody = Some(f);
                        }
                        Ok(())
                    }))
                },
            );
        }
    }

    /// Draws one frame of the whole window.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        let t0 = Instant::now();
        let ctx = ui.ctx().clone();
        self.jobs.drain(&mut self.state, DRAIN_BUDGET);
        self.state.messages.extend(self.jobs.take_stopped());
        self.end_failed_demo();
        self.run_actions();
        self.shortcuts(&ctx);
        self.close_guard(&ctx);
        if let Some(e) = self.state.ws.tick(Instant::now(), self.opts.autosave_after) {
            self.jobs.report_error("Autosave", e);
        }
        self.player.tick(&ctx);

        if !self.presenter {
            egui::Panel::top("top bar")
                .frame(
                    egui::Frame::new()
                        .fill(egui::Color32::from_rgb(0x11, 0x13, 0x16))
                        .inner_margin(egui::Margin::symmetric(10, 6)),
                )
                .show(ui, |ui| self.top_bar(ui));
            egui::Panel::bottom("status bar")
                .frame(
                    egui::Frame::new()
                        .fill(egui::Color32::from_rgb(0x11, 0x13, 0x16))
                        .inner_margin(egui::Margin::symmetric(10, 4)),
                )
                .show(ui, |ui| self.status_bar(ui));
            egui::Panel::left("panel list")
                .resizable(false)
                .exact_size(PANEL_LIST_WIDTH)
                .frame(
                    egui::Frame::new()
                        .fill(egui::Color32::from_rgb(0x13, 0x15, 0x19))
                        .inner_margin(egui::Margin::symmetric(8, 10)),
                )
                .show(ui, |ui| self.panel_list(ui));
        }
        egui::CentralPanel::default()
            .frame(
                egui::Frame::central_panel(ui.style())
                    .fill(if self.opts.background_by_clear_color {
                        egui::Color32::TRANSPARENT
                    } else {
                        CENTRAL_FILL
                    })
                    .inner_margin(egui::Margin::same(14)),
            )
            .show(ui, |ui| {
                let panel = self.panel;
                let (panels, mut cx) = self.panels_and_ctx();
                panels::show(panels, panel, ui, &mut cx);
            });
        self.dialogs(&ctx);
        if self.jobs.pending() > 0 {
            // Keep elapsed times and progress moving even between reports.
            ctx.request_repaint_after(Duration::from_millis(500));
        }
        if let Some(f) = &self.opts.ready_file
            && self.is_ready()
        {
            if let Err(e) = std::fs::write(f, b"ready\n") {
                self.jobs
                    .report_error("Writing the ready file", e.to_string());
            }
            self.opts.ready_file = None;
        }
        self.frame_times.push(t0.elapsed().as_secs_f64());
        if self.frame_times.len() > 600 {
            self.frame_times.drain(..300);
        }
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        use egui::{Key, KeyboardShortcut, Modifiers};
        let save = KeyboardShortcut::new(Modifiers::COMMAND, Key::S);
        let undo = KeyboardShortcut::new(Modifiers::COMMAND, Key::Z);
        let redo = KeyboardShortcut::new(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z);
        let typing = ctx.egui_wants_keyboard_input();
        let (s, r, u, space, esc) = ctx.input_mut(|i| {
            (
                i.consume_shortcut(&save),
                i.consume_shortcut(&redo),
                i.consume_shortcut(&undo),
                !typing && i.key_pressed(Key::Space),
                i.key_pressed(Key::Escape),
            )
        });
        if s {
            self.save();
        }
        if r {
            self.state.ws.redo();
        } else if u && !typing {
            self.state.ws.undo();
        }
        if space {
            self.player.toggle();
        }
        if esc && self.presenter {
            self.set_presenter(ctx, false);
        }
    }

    pub fn set_presenter(&mut self, ctx: &egui::Context, on: bool) {
        self.presenter = on;
        ctx.send_viewport_cmd(egui::ViewportCommand::Fullscreen(on));
    }

    /// The "Open recent" submenu: the recent workspaces (a missing one greyed out), then "Clear".
    fn recent_menu(&mut self, ui: &mut egui::Ui) {
        let (entries, problem) = self.state.recent.refreshed();
        if let Some(e) = problem {
            self.jobs.report_error("Recent workspaces", e);
        }
        if entries.is_empty() {
            ui.weak("No workspace opened or saved yet");
        }
        for (p, there) in entries {
            let folder = p
                .parent()
                .and_then(|d| d.file_name())
                .map(|d| format!("  ({})", d.to_string_lossy()))
                .unwrap_or_default();
            let label = format!("{}{folder}", short(&p));
            let r = ui
                .add_enabled(there, egui::Button::new(label))
                .on_hover_text(p.display().to_string())
                .on_disabled_hover_text(format!("{} is not there (moved or deleted)", p.display()));
            if r.clicked() {
                self.state.actions.push(Action::Open(p));
                ui.close();
            }
        }
        ui.separator();
        if ui
            .add_enabled(
                !self.state.recent.entries().is_empty(),
                egui::Button::new("Clear the list"),
            )
            .clicked()
        {
            if let Err(e) = self.state.recent.clear() {
                self.jobs.report_error("Recent workspaces", e);
            }
            ui.close();
        }
    }

    /// Saves the workspace; false (with the error in the list) when it was not saved.
    fn save(&mut self) -> bool {
        if let Err(e) = engine::prepare_save(&mut self.state) {
            self.jobs
                .report_error("Saving the workspace", format!("{e:#}"));
            return false;
        }
        let saved = self.state.ws.save();
        let notes = self.state.ws.take_notes();
        self.state.messages.extend(notes);
        match saved {
            Ok(p) => {
                self.state.note_recent(&p);
                self.state.messages.push(format!("Saved {}", p.display()));
                true
            }
            Err(e) => {
                self.jobs
                    .report_error("Saving the workspace", e.to_string());
                false
            }
        }
    }

    fn close_guard(&mut self, ctx: &egui::Context) {
        if ctx.input(|i| i.viewport().close_requested()) {
            if self.state.ws.is_dirty() && self.state.ws.path.is_some() && !self.allow_close {
                ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
                if self.guard != Some(None) {
                    self.guard = Some(None);
                    self.guard_save_as = false;
                }
            } else {
                self.jobs.cancel_all();
            }
        }
    }

    /// The unsaved-changes dialog is answered: quit, or do the switch it held back.
    fn go_ahead(&mut self, ctx: &egui::Context, after: Option<Action>) {
        self.guard = None;
        self.guard_save_as = false;
        match after {
            Some(action) => self.do_switch(action),
            None => {
                self.allow_close = true;
                self.jobs.cancel_all();
                ctx.send_viewport_cmd(egui::ViewportCommand::Close);
            }
        }
    }

    /// The typed-path dialog that stands in for a file dialog on a desktop without a file chooser: a
    /// path relative to the workspace's folder is taken there, and it arrives as [`Action::Picked`].
    fn path_prompt(&mut self, ctx: &egui::Context) {
        let Some(prompt) = self.state.path_prompt.as_mut() else {
            return;
        };
        let dir = self.state.ws.dir();
        let dir = std::path::absolute(&dir).unwrap_or(dir);
        let (what, button) = match &prompt.kind {
            panels::DialogKind::Open => ("the file to open", "Open"),
            panels::DialogKind::ExistingFolder => ("the folder", "Choose"),
            panels::DialogKind::NewFolder => ("a new or empty folder", "Choose"),
            panels::DialogKind::NewFile(_) => ("the new file", "Create"),
            panels::DialogKind::Save(_) => ("where to save", "Save"),
        };
        let mut choice = None;
        let modal =
            egui::Modal::new(egui::Id::unique(("typed path", prompt.serial))).show(ctx, |ui| {
                ui.set_width(520.0);
                ui.heading("Type a path");
                ui.label(format!(
                "This desktop offers no file chooser: type {what}. A relative path is taken in {}; \
                 ~ is your home folder.",
                dir.display()
            ));
                let edit = ui
                    .horizontal(|ui| {
                        let label = ui.label("Path");
                        ui.add(
                            egui::TextEdit::singleline(&mut prompt.text)
                                .desired_width(f32::INFINITY),
                        )
                        .labelled_by(label.id)
                    })
                    .inner;
                let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                // Checked after the field, so that what is pressed goes with the text as it is now.
                let typed = prompt.text.trim();
                let path = (!typed.is_empty()).then(|| dir.join(expand_home(typed)));
                let (ok, note) = match &path {
                    Some(p) => prompt.kind.check(p),
                    None => (false, String::new()),
                };
                if std::mem::take(&mut prompt.focus) || (enter && !ok) {
                    edit.request_focus();
                }
                if ok || note.is_empty() {
                    ui.weak(&note);
                } else {
                    ui.colored_label(theme::BAD, &note);
                }
                ui.add_space(6.0);
                ui.horizontal(|ui| {
                    if ui.add_enabled(ok, egui::Button::new(button)).clicked() || (ok && enter) {
                        choice = path.map(Some);
                    }
                    if ui.button("Cancel").clicked() {
                        choice = Some(None);
                    }
                });
            });
        // Escape cancels, as in the native dialogs; a click beside the dialog does not (it would
        // lose what was typed).
        if choice.is_none() && modal.should_close() && !modal.backdrop_response.clicked() {
            choice = Some(None);
        }
        match choice {
            Some(Some(path)) => {
                if let Some(prompt) = self.state.path_prompt.take() {
                    self.state
                        .actions
                        .push(Action::Picked(prompt.purpose, path));
                }
            }
            Some(None) => self.state.path_prompt = None,
            None => {}
        }
    }

    fn dialogs(&mut self, ctx: &egui::Context) {
        if std::mem::take(&mut self.guard_saved)
            && let Some(after) = self.guard.clone()
        {
            self.go_ahead(ctx, after);
        }
        if let Some(after) = self.guard.clone() {
            let name = self
                .state
                .ws
                .path
                .as_deref()
                .map(short)
                .unwrap_or_else(|| "the workspace".into());
            let mut choice = None;
            egui::Modal::new(egui::Id::unique("unsaved changes")).show(ctx, |ui| {
                ui.set_width(380.0);
                ui.heading("Unsaved changes");
                ui.label(format!(
                    "{name} has changes that are not saved. Save them before {}?",
                    if after.is_some() {
                        "opening another workspace"
                    } else {
                        "quitting"
                    }
                ));
                if let Some(why) = self.state.ws.protected() {
                    ui.colored_label(
                        theme::BAD,
                        format!(
                            "Save cannot write it: {why}. Use \"Save as…\" to write it to another \
                             file, or {} without saving.",
                            if after.is_some() { "go on" } else { "quit" }
                        ),
                    );
                }
                ui.add_space(8.0);
                ui.horizontal(|ui| {
                    if ui.button("Save").clicked() {
                        choice = Some(0);
                    }
                    if ui.button("Save as…").clicked() {
                        choice = Some(3);
                    }
                    if ui.button("Don't save").clicked() {
                        choice = Some(1);
                    }
                    if ui.button("Cancel").clicked() {
                        choice = Some(2);
                    }
                });
            });
            match choice {
                Some(c @ (0 | 1)) => {
                    let proceed = if c == 0 {
                        self.save()
                    } else {
                        self.state.ws.discard_autosave();
                        true
                    };
                    if !proceed {
                        // Not saved: neither quit nor switch. The dialog stays, and the error
                        // list says why.
                        self.show_errors = true;
                    } else {
                        self.go_ahead(ctx, after);
                    }
                }
                // The dialog stays while the file is chosen; a successful save goes ahead.
                Some(3) => {
                    self.guard_save_as = true;
                    panels::save_file(
                        &mut self.jobs,
                        panels::Pick::SaveWorkspaceAsThenGo,
                        "workspace.json",
                        &[("Workspace", &["json"])],
                    );
                }
                Some(_) => {
                    self.guard = None;
                    self.guard_save_as = false;
                }
                None => {}
            }
        }
        if let Some(copy) = self.recover.clone() {
            let mut choice = None;
            egui::Modal::new(egui::Id::unique("recover autosave")).show(ctx, |ui| {
                ui.set_width(400.0);
                ui.heading("Recover unsaved changes?");
                ui.label(
                    "This workspace has an autosaved copy with changes that were never saved \
                     (the workbench closed without saving).",
                );
                ui.horizontal(|ui| {
                    if ui.button("Recover").clicked() {
                        choice = Some(true);
                    }
                    if ui.button("Discard").clicked() {
                        choice = Some(false);
                    }
                });
            });
            match choice {
                Some(true) => {
                    self.state.ws.file = copy;
                    self.recover = None;
                    self.state.actions.push(Action::LoadCorpus);
                }
                Some(false) => {
                    self.state.ws.discard_autosave();
                    self.recover = None;
                }
                None => {}
            }
        }
        self.path_prompt(ctx);
        if self.show_errors {
            let mut open = true;
            let mut dismiss = None;
            let mut clear = false;
            egui::Window::new("Errors")
                .open(&mut open)
                .default_width(560.0)
                .collapsible(false)
                .show(ctx, |ui| {
                    if self.jobs.errors().is_empty() {
                        ui.weak("No errors.");
                    }
                    egui::ScrollArea::vertical()
                        .max_height(360.0)
                        .show(ui, |ui| {
                            for (i, e) in self.jobs.errors().iter().enumerate() {
                                ui.horizontal_top(|ui| {
                                    ui.colored_label(theme::BAD, "•");
                                    ui.vertical(|ui| {
                                        ui.label(RichText::new(&e.job).strong());
                                        ui.label(&e.message);
                                        ui.weak(format!(
                                            "{:.0} s ago",
                                            e.at.elapsed().as_secs_f64()
                                        ));
                                    });
                                    ui.with_layout(Layout::right_to_left(Align::Min), |ui| {
                                        if ui.small_button("Dismiss").clicked() {
                                            dismiss = Some(i);
                                        }
                                    });
                                });
                                ui.separator();
                            }
                        });
                    if !self.jobs.errors().is_empty() && ui.button("Clear all").clicked() {
                        clear = true;
                    }
                });
            if let Some(i) = dismiss {
                self.jobs.dismiss_error(i);
            }
            if clear {
                self.jobs.clear_errors();
            }
            self.show_errors = open;
        }
    }

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        let s = &self.state.session;
        let summary = (!s.stories.is_empty()).then(|| {
            let speaker = s
                .manifest
                .as_ref()
                .and_then(|m| m.speaker.clone())
                .unwrap_or_else(|| "speaker".into());
            format!(
                "{speaker} · {} stories · {}",
                s.stories.len(),
                super::playback::clock(s.total_duration_s())
            )
        });
        let (can_undo, can_redo) = (
            self.state.ws.history.can_undo(),
            self.state.ws.history.can_redo(),
        );
        let (mut undo, mut redo) = (false, false);
        egui::Sides::new().show(
            ui,
            |ui| {
                ui.label(
                    RichText::new("headgesture")
                        .strong()
                        .size(16.0)
                        .color(theme::ACCENT),
                );
                ui.add_space(6.0);
                egui::MenuBar::new().ui(ui, |ui| {
                    ui.menu_button("Workspace", |ui| {
                        if ui.button("Open…").clicked() {
                            panels::pick_file(
                                &mut self.jobs,
                                panels::Pick::OpenWorkspace,
                                &[("Workspace", &["json"])],
                            );
                            ui.close();
                        }
                        if ui.button("Open the demo").clicked() {
                            self.state.actions.push(Action::OpenDemo);
                            ui.close();
                        }
                        ui.menu_button("Open recent", |ui| self.recent_menu(ui));
                        ui.separator();
                        if ui
                            .add(egui::Button::new("Save").shortcut_text("Ctrl+S"))
                            .clicked()
                        {
                            self.save();
                            ui.close();
                        }
                        if ui.button("Save as…").clicked() {
                            panels::save_file(
                                &mut self.jobs,
                                panels::Pick::SaveWorkspaceAs,
                                "workspace.json",
                                &[("Workspace", &["json"])],
                            );
                            ui.close();
                        }
                        ui.separator();
                        if ui.button("Quit").clicked() {
                            ui.ctx().send_viewport_cmd(egui::ViewportCommand::Close);
                            ui.close();
                        }
                    });
                    ui.menu_button("Edit", |ui| {
                        let h = &self.state.ws.history;
                        let (cu, cr) = (h.can_undo(), h.can_redo());
                        if ui
                            .add_enabled(cu, egui::Button::new("Undo").shortcut_text("Ctrl+Z"))
                            .clicked()
                        {
                            self.state.ws.undo();
                            ui.close();
                        }
                        if ui
                            .add_enabled(
                                cr,
                                egui::Button::new("Redo").shortcut_text("Ctrl+Shift+Z"),
                            )
                            .clicked()
                        {
                            self.state.ws.redo();
                            ui.close();
                        }
                    });
                    ui.menu_button("View", |ui| {
                        if ui.button("Presenter mode (full screen)").clicked() {
                            let ctx = ui.ctx().clone();
                            self.set_presenter(&ctx, true);
                            ui.close();
                        }
                        if ui.button("Errors").clicked() {
                            self.show_errors = true;
                            ui.close();
                        }
                    });
                });
                ui.separator();
                let name = match &self.state.ws.path {
                    Some(p) => short(p),
                    None => "unsaved workspace".into(),
                };
                let dirty = if self.state.ws.is_dirty() { " •" } else { "" };
                ui.label(
                    RichText::new(format!("{name}{dirty}")).color(egui::Color32::from_gray(200)),
                )
                .on_hover_text(
                    self.state
                        .ws
                        .path
                        .as_deref()
                        .map(|p| p.display().to_string())
                        .unwrap_or_default(),
                );
            },
            |ui| {
                if let Some(summary) = &summary {
                    ui.weak(summary);
                }
                if ui
                    .add_enabled(can_redo, egui::Button::new("↪").frame(false))
                    .on_hover_text("Redo parameter edit (Ctrl+Shift+Z)")
                    .clicked()
                {
                    redo = true;
                }
                if ui
                    .add_enabled(can_undo, egui::Button::new("↩").frame(false))
                    .on_hover_text("Undo parameter edit (Ctrl+Z)")
                    .clicked()
                {
                    undo = true;
                }
            },
        );
        if undo {
            self.state.ws.undo();
        }
        if redo {
            self.state.ws.redo();
        }
    }

    fn panel_list(&mut self, ui: &mut egui::Ui) {
        ui.add_space(2.0);
        for p in Panel::ALL {
            if nav_item(ui, p, self.panel == p).clicked() {
                self.panel = p;
            }
        }
        ui.with_layout(Layout::bottom_up(Align::Min), |ui| {
            ui.weak("Sargin et al., TPAMI 2008");
            ui.separator();
            let s = &self.state.session;
            let prosody = s.stories.iter().filter(|x| x.prosody.is_some()).count();
            let angles = s.stories.iter().filter(|x| x.angles.is_some()).count();
            let n = s.stories.len();
            if n > 0 {
                ui.weak(format!("angles {angles}/{n} · prosody {prosody}/{n}"));
            }
        });
    }

    fn status_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let status = self.jobs.status();
            // Every frame, jobs or not, so that the error shown is the newest event's.
            self.update_status_line();
            if status.is_empty() {
                match self.status_text() {
                    (true, e) => {
                        ui.colored_label(theme::BAD, "⚠");
                        ui.colored_label(theme::BAD, e).on_hover_text(
                            "the newest error; the error list on the right has them all",
                        );
                    }
                    (false, m) => {
                        ui.colored_label(theme::GOOD, "•");
                        ui.weak(m);
                    }
                }
            }
            let mut cancel = Vec::new();
            // The newest jobs first; at most three shown in full. Each job's text gets a fixed share
            // of the bar, cut short (whole on hover), so that no Cancel moves while a text before it
            // changes length with its stage and counts.
            let shown = status.len().min(3);
            let text_width = if shown == 0 {
                0.0
            } else {
                ((ui.available_width() - 140.0) / shown as f32 - 270.0).max(80.0)
            };
            for st in status.iter().rev().take(3) {
                ui.spinner();
                let frac = st.progress.as_ref().map(|p| p.fraction()).unwrap_or(0.0);
                let stage = st
                    .progress
                    .as_ref()
                    .map(|p| format!(" — {} ({}/{})", p.stage, p.done, p.total))
                    .unwrap_or_default();
                let bar = ui.add(
                    egui::ProgressBar::new(frac)
                        .desired_width(150.0)
                        .show_percentage(),
                );
                // The track, so that what is left shows (its fill is close to the status bar's).
                ui.painter().rect_stroke(
                    bar.rect,
                    bar.rect.height() / 2.0,
                    egui::Stroke::new(1.0, egui::Color32::from_gray(0x55)),
                    egui::StrokeKind::Inside,
                );
                // The Cancel before the text (after it, it moved with every progress report).
                if st.cancelling {
                    ui.weak("cancelling…");
                } else if ui.small_button("Cancel").clicked() {
                    cancel.push(st.id);
                }
                let text = format!("{}{stage}", st.name);
                let hover = format!("{text}\n{:.0} s", st.elapsed.as_secs_f64());
                ui.allocate_ui_with_layout(
                    egui::vec2(text_width, ui.spacing().interact_size.y),
                    Layout::left_to_right(Align::Center),
                    |ui| {
                        ui.set_width(text_width);
                        ui.add(egui::Label::new(text).truncate())
                            .on_hover_text(hover);
                    },
                );
                ui.separator();
            }
            if status.len() > 3 {
                ui.weak(format!("+{} more", status.len() - 3));
            }
            for id in cancel {
                self.jobs.cancel(id);
            }
            ui.with_layout(Layout::right_to_left(Align::Center), |ui| {
                let n = self.jobs.errors().len();
                let label = if n == 0 {
                    RichText::new("No errors").weak()
                } else {
                    RichText::new(format!("⚠ {n} error{}", if n == 1 { "" } else { "s" }))
                        .color(theme::BAD)
                };
                if ui.add(egui::Button::new(label).frame(false)).clicked() {
                    self.show_errors = !self.show_errors;
                }
                if let Some(n) = self.player.sound_notice() {
                    ui.colored_label(ui.visuals().warn_fg_color, "🔇")
                        .on_hover_text(n.to_owned());
                }
            });
        });
    }

    /// What the status line shows when no job runs: the newest error until something newer happens (a
    /// message, or a job that finishes without an error) or it is dismissed, else the newest message.
    fn update_status_line(&mut self) {
        let seen = (
            self.jobs.errors().len(),
            self.state.messages.len(),
            self.jobs.finished().len(),
        );
        if seen.0 > self.status_seen.0 {
            self.status_error = self.jobs.errors().last().map(|e| {
                // One line: a message may hold a tool's output.
                let line = format!("{}: {}", e.job, e.message).replace(['\n', '\r'], " ");
                let line = match line.char_indices().nth(160) {
                    Some((cut, _)) => format!("{}…", &line[..cut]),
                    None => line,
                };
                (e.at, line)
            });
        } else if seen.1 != self.status_seen.1 || seen.2 != self.status_seen.2 {
            // A message (or a new document's messages), or a job that finished without an error.
            self.status_error = None;
        } else if seen.0 < self.status_seen.0
            && let Some((at, _)) = &self.status_error
            && !self.jobs.errors().iter().any(|e| e.at == *at)
        {
            // That error was dismissed (an older one's dismissal keeps it).
            self.status_error = None;
        }
        self.status_seen = seen;
    }

    /// What the status line shows when no job runs: whether it is an error, and its text.
    fn status_text(&mut self) -> (bool, String) {
        self.update_status_line();
        match &self.status_error {
            Some((_, e)) => (true, e.clone()),
            None => (
                false,
                self.state
                    .messages
                    .last()
                    .cloned()
                    .unwrap_or_else(|| "Ready".into()),
            ),
        }
    }

    /// The status line's text when no job runs, an error marked "⚠ " (tests).
    pub fn status_line(&mut self) -> String {
        match self.status_text() {
            (true, e) => format!("⚠ {e}"),
            (false, m) => m,
        }
    }

    /// Applies finished jobs and runs the actions they queued, without drawing (tests, benchmarks).
    pub fn pump(&mut self) {
        self.jobs.drain(&mut self.state, Duration::from_secs(1));
        self.state.messages.extend(self.jobs.take_stopped());
        self.end_failed_demo();
        self.run_actions();
    }

    /// A demo generation that failed (its error is in the list) leaves no job behind: the panels stop
    /// waiting for it.
    fn end_failed_demo(&mut self) {
        if self.state.generating_demo && !self.jobs.is_busy("demo") {
            self.state.generating_demo = false;
        }
    }

    /// Pumps until [`Workbench::is_ready`] (or `timeout`); true when ready.
    pub fn settle(&mut self, timeout: Duration) -> bool {
        let t0 = Instant::now();
        loop {
            self.pump();
            if self.is_ready() {
                return true;
            }
            if t0.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// True once a corpus is loaded and no job is running or waiting.
    pub fn is_ready(&self) -> bool {
        self.jobs.pending() == 0
            && !self.state.generating_demo
            && !self.state.session.stories.is_empty()
    }

    /// Median of the recorded UI frame times (seconds).
    pub fn median_frame_s(&self) -> f64 {
        median(&self.frame_times)
    }
}

impl eframe::App for Workbench {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        Workbench::ui(self, ui);
    }

    fn clear_color(&self, _visuals: &egui::Visuals) -> [f32; 4] {
        CENTRAL_FILL.to_normalized_gamma_f32()
    }

    fn on_exit(&mut self) {
        self.jobs.cancel_all();
    }
}

/// One entry of the panel list: icon, title and a one-line subtitle; an accent bar marks the current one.
fn nav_item(ui: &mut egui::Ui, p: Panel, selected: bool) -> egui::Response {
    let size = egui::vec2(ui.available_width(), 44.0);
    let (rect, resp) = ui.allocate_exact_size(size, egui::Sense::click());
    resp.widget_info(|| {
        egui::WidgetInfo::selected(egui::accesskit::Role::Button, true, selected, p.title())
    });
    let painter = ui.painter();
    let hovered = resp.hovered();
    if selected || hovered {
        let fill = if selected {
            egui::Color32::from_rgb(0x24, 0x2b, 0x36)
        } else {
            egui::Color32::from_rgb(0x1d, 0x21, 0x28)
        };
        painter.rect_filled(rect, 5.0, fill);
    }
    if selected {
        let bar = egui::Rect::from_min_size(
            rect.left_top() + egui::vec2(0.0, 8.0),
            egui::vec2(3.0, rect.height() - 16.0),
        );
        painter.rect_filled(bar, 1.5, theme::ACCENT);
    }
    let (icon, title) = if selected {
        (theme::ACCENT, egui::Color32::WHITE)
    } else {
        (egui::Color32::from_gray(150), egui::Color32::from_gray(210))
    };
    let texts = [
        (
            egui::vec2(16.0, 22.0),
            egui::Align2::CENTER_CENTER,
            p.icon(),
            17.0,
            icon,
        ),
        (
            egui::vec2(34.0, 7.0),
            egui::Align2::LEFT_TOP,
            p.title(),
            14.5,
            title,
        ),
        (
            egui::vec2(34.0, 26.0),
            egui::Align2::LEFT_TOP,
            p.subtitle(),
            11.0,
            egui::Color32::from_gray(125),
        ),
    ];
    for (offset, align, text, size, color) in texts {
        painter.text(
            rect.left_top() + offset,
            align,
            text,
            egui::FontId::proportional(size),
            color,
        );
    }
    resp.on_hover_cursor(egui::CursorIcon::PointingHand)
}

/// The file name (or the path when it has none).
pub fn short(p: &std::path::Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The second head of the transplant view (head B): the built-in head with another skin and hair colour.
pub fn second_builtin_head() -> crate::mesh::Mesh {
    let mut b = builtin::head();
    recolor_second_head(&mut b);
    b
}

/// Renames `m` and gives it the second skin and hair colour.
fn recolor_second_head(m: &mut crate::mesh::Mesh) {
    m.name = "built-in head (second skin)".into();
    for c in &mut m.colors {
        // Hair (dark) becomes lighter brown-blond; skin becomes darker.
        let lum = 0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2];
        if lum < 0.08 {
            *c = [0.35, 0.22, 0.09];
        } else {
            *c = [c[0] * 0.62, c[1] * 0.55, c[2] * 0.5];
        }
    }
}

/// `~` or `~/…` as the home folder (`$HOME`); any other path as it is.
fn expand_home(typed: &str) -> PathBuf {
    match (typed.strip_prefix('~'), std::env::var_os("HOME")) {
        (Some(rest), Some(home)) if rest.is_empty() || rest.starts_with('/') => {
            PathBuf::from(home).join(rest.trim_start_matches('/'))
        }
        _ => PathBuf::from(typed),
    }
}

#[cfg(test)]
mod tests {
    use super::expand_home;
    use std::path::PathBuf;

    #[test]
    fn a_typed_tilde_is_the_home_folder_and_nothing_else_changes() {
        let Some(home) = std::env::var_os("HOME").map(PathBuf::from) else {
            eprintln!("skipping: HOME is not set");
            return;
        };
        assert_eq!(expand_home("~"), home);
        assert_eq!(expand_home("~/"), home);
        assert_eq!(expand_home("~/a/b.json"), home.join("a/b.json"));
        // Another user's home, a tilde inside a name, relative and absolute paths: as typed.
        for typed in ["~other/x.json", "a~/b", "a/b.json", "/abs/x.json", "./~"] {
            assert_eq!(expand_home(typed), PathBuf::from(typed), "{typed}");
        }
    }
}
