//! The eight panels, one file each, and what they share: the story picker, file dialogs (run as jobs so
//! the UI never waits on them), notices for empty views.

pub mod import;
pub mod joint;
pub mod new_corpus;
pub mod patterns;
pub mod prosody;
pub mod segments;
pub mod settings;
pub mod synthesis;
pub mod tracking;
pub mod transplant;

use std::path::PathBuf;

use egui::RichText;

use super::jobs::{Jobs, apply};
use super::theme;
use super::workbench::{Action, AppCtx, Panel, State};

/// Per-panel UI state.
#[derive(Default)]
pub struct Panels {
    pub import: import::ImportPanel,
    pub tracking: tracking::TrackingPanel,
    pub prosody: prosody::ProsodyPanel,
    pub patterns: patterns::PatternsPanel,
    pub segments: segments::SegmentsPanel,
    pub joint: joint::JointPanel,
    pub synthesis: synthesis::SynthesisPanel,
    pub transplant: transplant::TransplantPanel,
}

pub use super::analysis::AnalysisState;

/// What a chosen file is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pick {
    OpenWorkspace,
    SaveWorkspaceAs,
    /// "Save as…" in the unsaved-changes dialog: on success, the quit or switch goes ahead (the
    /// workbench handles it).
    SaveWorkspaceAsThenGo,
    Corpus,
    NewCorpus,
    ImportAudio,
    ImportLeft,
    ImportRight,
    ImportVideo,
    ImportAngles,
    SynthesisWav,
    /// The speech file of a prosody transplant (synthesized from at once).
    TransplantSpeech,
    SecondMesh,
    Cascade,
    /// The talking_heads folder of the Import panel's "Create a corpus" form.
    TalkingHeadsFolder,
    /// Where to write the manifest made from that folder.
    TalkingHeadsManifest,
    /// The (empty or new) folder a synthetic speaker is generated into.
    SynthFolder,
    /// Where to save the synthesized motion in a format (Synthesis panel).
    SynthesisExport(super::motion::MotionFormat),
    /// Where to save the video of the two heads (Transplant panel).
    TransplantVideo,
}

static NATIVE_DIALOGS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// Turns the native file dialogs on or off for this process. Off (the headless harness of the tests
/// and benchmarks), every dialog answers "cancelled" at once, so a test can press a button that opens
/// one and then give the answer itself as [`Action::Picked`].
pub fn set_native_dialogs(on: bool) {
    NATIVE_DIALOGS.store(on, std::sync::atomic::Ordering::Relaxed);
}

fn native_dialogs() -> bool {
    NATIVE_DIALOGS.load(std::sync::atomic::Ordering::Relaxed)
}

/// A dialog with `filters` (name, extensions) and, for a save dialog, a proposed file name.
fn dialog(filters: &[(String, Vec<String>)], file_name: Option<&str>) -> rfd::FileDialog {
    let mut d = rfd::FileDialog::new();
    if let Some(n) = file_name {
        d = d.set_file_name(n);
    }
    for (n, e) in filters {
        d = d.add_filter(n, e);
    }
    d
}

/// A dialog answered "no file" sooner than this was most likely never shown.
const NO_DIALOG: std::time::Duration = std::time::Duration::from_millis(250);

/// What a dialog asks for, so that a typed path can stand in for it (see [`PathPrompt`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DialogKind {
    /// An existing file.
    Open,
    /// An existing folder.
    ExistingFolder,
    /// A folder to make: new, or an empty one.
    NewFolder,
    /// A file to write that must not exist yet, with the proposed file name.
    NewFile(String),
    /// Where to write a file, possibly over an existing one, with the proposed file name.
    Save(String),
}

impl DialogKind {
    /// What the dialog for `purpose` asks for (`name`: a save dialog's proposed file name).
    pub fn of(purpose: Pick, name: Option<&str>) -> Self {
        let name = name.unwrap_or_default().to_owned();
        match purpose {
            Pick::TalkingHeadsFolder => Self::ExistingFolder,
            Pick::SynthFolder => Self::NewFolder,
            // `Manifest::create` refuses an existing file.
            Pick::NewCorpus => Self::NewFile(name),
            Pick::SaveWorkspaceAs
            | Pick::SaveWorkspaceAsThenGo
            | Pick::TalkingHeadsManifest
            | Pick::SynthesisExport(_)
            | Pick::TransplantVideo => Self::Save(name),
            Pick::OpenWorkspace
            | Pick::Corpus
            | Pick::ImportAudio
            | Pick::ImportLeft
            | Pick::ImportRight
            | Pick::ImportVideo
            | Pick::ImportAngles
            | Pick::SynthesisWav
            | Pick::TransplantSpeech
            | Pick::SecondMesh
            | Pick::Cascade => Self::Open,
        }
    }

    /// Whether `path` (already resolved) will do, with what to say about it under the field: why not,
    /// or the full path (and that a file will be replaced).
    pub fn check(&self, path: &std::path::Path) -> (bool, String) {
        let shown = path.display();
        let parent_ok = path
            .parent()
            .is_none_or(|p| p.as_os_str().is_empty() || p.is_dir());
        match self {
            Self::Open if path.is_dir() => (false, format!("{shown} is a folder, not a file")),
            Self::Open if !path.is_file() => (false, format!("no such file: {shown}")),
            Self::ExistingFolder if path.is_file() => {
                (false, format!("{shown} is a file, not a folder"))
            }
            Self::ExistingFolder if !path.is_dir() => (false, format!("no such folder: {shown}")),
            // As the generation itself will refuse it.
            Self::NewFolder => match crate::corpus::synthetic::target_refusal(path) {
                Ok(Some(why)) => (false, format!("{shown}: {why}")),
                Err(e) => (false, format!("cannot list {shown}: {e}")),
                Ok(None) => (true, shown.to_string()),
            },
            Self::NewFile(_) | Self::Save(_) if path.is_dir() => {
                (false, format!("{shown} is a folder; add a file name"))
            }
            Self::NewFile(_) | Self::Save(_) if !parent_ok => (
                false,
                format!(
                    "no such folder: {}",
                    path.parent().unwrap_or(path).display()
                ),
            ),
            Self::NewFile(_) if path.exists() => {
                (false, format!("{shown} exists; choose a new name"))
            }
            Self::Save(_) if path.exists() => {
                (true, format!("{shown} exists and will be replaced"))
            }
            _ => (true, shown.to_string()),
        }
    }
}

/// A path typed in the workbench instead of chosen in a native dialog: on a desktop that offers no
/// file chooser (a bare X session; the dialog library then answers "no file" at once), every dialog
/// opens this instead. The typed path arrives as [`Action::Picked`], as a chosen one would.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathPrompt {
    pub purpose: Pick,
    pub kind: DialogKind,
    /// What the user is typing; a relative path is taken in the workspace's folder.
    pub text: String,
    /// Until the field has been given the keyboard focus, once, when the prompt opens.
    pub focus: bool,
    /// This prompt's own, so that a new prompt is a new modal, shown on top of those before it.
    pub serial: u64,
}

/// Set when a dialog could not open: the later ones do not try again (a dialog that fails slowly,
/// after a D-Bus timeout say, would otherwise leave the user with nothing).
static NO_FILE_CHOOSER: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
static PROMPTS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Runs `show` (a blocking native dialog, for a save dialog with the `proposed` file name) on a worker
/// thread; its choice arrives as [`Action::Picked`] for `purpose`, and nothing happens when it is
/// cancelled. With the native dialogs off, `show` is not called and the dialog counts as cancelled.
/// When no dialog could open, the workbench asks for the path as text instead ([`PathPrompt`], of the
/// purpose's [`DialogKind`]); with the native dialogs off it does so when [`State::no_file_chooser`] is
/// set, as on such a desktop.
fn dialog_job(
    jobs: &mut Jobs<State>,
    purpose: Pick,
    proposed: Option<&str>,
    name: &str,
    show: impl FnOnce() -> Option<PathBuf> + Send + 'static,
) {
    let kind = DialogKind::of(purpose, proposed);
    jobs.spawn("dialog", name, move |_| {
        let shown = std::time::Instant::now();
        let native = native_dialogs();
        let known_missing = NO_FILE_CHOOSER.load(std::sync::atomic::Ordering::Relaxed);
        let chosen = if native && !known_missing {
            show()
        } else {
            None
        };
        // No one closes a dialog this fast: most likely none could open (on Linux the file chooser
        // comes from the desktop portal, or zenity, and a bare X session has neither), and the
        // dialog library says only "no file", as for a cancel.
        let none_opened =
            native && chosen.is_none() && (known_missing || shown.elapsed() < NO_DIALOG);
        if none_opened {
            NO_FILE_CHOOSER.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(apply(move |s: &mut State| {
            if let Some(p) = chosen {
                s.actions.push(Action::Picked(purpose, p));
            } else if none_opened || (!native && s.no_file_chooser) {
                // (A native dialog that was shown and cancelled asks nothing more.)
                if !s.no_file_chooser {
                    s.messages.push(
                        "No file dialog opened: this desktop offers no file chooser (on Linux, \
                         xdg-desktop-portal with its GTK or KDE backend, or zenity). Type the path \
                         instead; the workbench asks so from now on."
                            .into(),
                    );
                    s.no_file_chooser = true;
                }
                let text = match &kind {
                    DialogKind::Save(name) | DialogKind::NewFile(name) => name.clone(),
                    _ => String::new(),
                };
                s.path_prompt = Some(PathPrompt {
                    purpose,
                    kind,
                    text,
                    focus: true,
                    serial: PROMPTS.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
                });
            }
            Ok(())
        }))
    });
}

fn owned_filters(filters: &[(&str, &[&str])]) -> Vec<(String, Vec<String>)> {
    filters
        .iter()
        .map(|(n, e)| (n.to_string(), e.iter().map(|x| x.to_string()).collect()))
        .collect()
}

/// Shows a file-open dialog on a worker thread; the choice arrives as [`Action::Picked`].
pub fn pick_file(jobs: &mut Jobs<State>, purpose: Pick, filters: &[(&str, &[&str])]) {
    let filters = owned_filters(filters);
    dialog_job(jobs, purpose, None, "Choosing a file", move || {
        dialog(&filters, None).pick_file()
    });
}

/// Shows a folder dialog on a worker thread; the choice arrives as [`Action::Picked`].
pub fn pick_folder(jobs: &mut Jobs<State>, purpose: Pick) {
    dialog_job(jobs, purpose, None, "Choosing a folder", move || {
        dialog(&[], None).pick_folder()
    });
}

/// Shows a file-save dialog on a worker thread (`filters` as for [`pick_file`]; none for any file).
pub fn save_file(
    jobs: &mut Jobs<State>,
    purpose: Pick,
    default_name: &str,
    filters: &[(&str, &[&str])],
) {
    let (name, filters) = (default_name.to_owned(), owned_filters(filters));
    dialog_job(
        jobs,
        purpose,
        Some(default_name),
        "Choosing a file",
        move || dialog(&filters, Some(&name)).save_file(),
    );
}

/// "Save as…" to `path`: true when the workspace was written; otherwise the error is in the list.
pub fn save_workspace_as(
    state: &mut State,
    jobs: &mut Jobs<State>,
    path: &std::path::Path,
) -> bool {
    match state.ws.save_as(path) {
        Ok(saved) => {
            state.note_recent(&saved.path);
            state.messages.push(match &saved.model {
                None => format!("Saved {}", saved.path.display()),
                Some(Ok(model)) => format!(
                    "Saved {}, with a copy of its trained model ({})",
                    saved.path.display(),
                    model.display()
                ),
                Some(Err(e)) => format!("Saved {}; {e}", saved.path.display()),
            });
            true
        }
        Err(e) => {
            jobs.report_error("Saving the workspace", e.to_string());
            false
        }
    }
}

/// Routes a chosen file to whoever asked for it.
pub fn picked(panels: &mut Panels, cx: &mut AppCtx<'_>, purpose: Pick, path: PathBuf) {
    match purpose {
        Pick::OpenWorkspace => cx.state.actions.push(Action::Open(path)),
        // (The unsaved-changes dialog's answer is handled by the workbench, which goes on after it.)
        Pick::SaveWorkspaceAs | Pick::SaveWorkspaceAsThenGo => {
            save_workspace_as(cx.state, cx.jobs, &path);
        }
        Pick::Corpus
        | Pick::NewCorpus
        | Pick::ImportAudio
        | Pick::ImportLeft
        | Pick::ImportRight
        | Pick::ImportVideo
        | Pick::ImportAngles => panels.import.picked(cx, purpose, path),
        Pick::TalkingHeadsFolder | Pick::TalkingHeadsManifest | Pick::SynthFolder => {
            panels.import.create.picked(cx, purpose, path)
        }
        Pick::SynthesisWav => panels.synthesis.picked(cx, path),
        // Synthesized from at once; the Synthesis panel shows the same speech file, and its synthesis
        // is what the transplant plays. A story's own speech is shown as that story's prosody
        // transplant, beside its recording.
        Pick::TransplantSpeech => {
            let story = cx
                .state
                .session
                .stories
                .iter()
                .find(|s| super::engine::same_file(&s.audio_path, &path))
                .map(|s| s.id.clone());
            panels.transplant.speech_file = story.is_none();
            if story.is_some() {
                *cx.story = story;
            }
            panels.synthesis.picked(cx, path.clone());
            cx.state.actions.push(Action::Synthesize(path));
        }
        Pick::SecondMesh => panels.transplant.picked(cx, path),
        Pick::Cascade => panels.tracking.picked(cx, path),
        Pick::SynthesisExport(format) => panels.synthesis.export_to(cx, format, path),
        Pick::TransplantVideo => panels.transplant.export_to(cx, path),
    }
}

/// Draws the current panel.
pub fn show(panels: &mut Panels, panel: Panel, ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
    let preparing = cx.state.generating_demo
        || (cx.state.session.stories.is_empty() && cx.jobs.is_busy("load"));
    if preparing && panel != Panel::Import {
        waiting(ui, cx);
        return;
    }
    match panel {
        Panel::Import => panels.import.ui(ui, cx),
        Panel::Tracking => panels.tracking.ui(ui, cx),
        Panel::Prosody => panels.prosody.ui(ui, cx),
        Panel::Patterns => panels.patterns.ui(ui, cx),
        Panel::Segments => panels.segments.ui(ui, cx),
        Panel::Joint => panels.joint.ui(ui, cx),
        Panel::Synthesis => panels.synthesis.ui(ui, cx),
        Panel::Transplant => panels.transplant.ui(ui, cx),
    }
}

/// The first-launch screen while the demo speaker is generated and loaded.
fn waiting(ui: &mut egui::Ui, cx: &mut AppCtx<'_>) {
    ui.vertical_centered(|ui| {
        ui.add_space(ui.available_height() * 0.25);
        ui.heading(if cx.state.generating_demo {
            "Preparing the demo workspace"
        } else {
            "Loading the corpus"
        });
        ui.add_space(6.0);
        ui.label(
            "A synthetic speaker with planted head-gesture and prosody patterns is being generated in \
             your data folder; the panels fill as soon as it is ready.",
        );
        ui.add_space(12.0);
        for st in cx.jobs.status() {
            let frac = st.progress.as_ref().map(|p| p.fraction()).unwrap_or(0.0);
            ui.label(RichText::new(&st.name).strong());
            if let Some(p) = &st.progress {
                ui.weak(&p.stage);
            }
            ui.add(
                egui::ProgressBar::new(frac)
                    .desired_width(420.0)
                    .show_percentage(),
            );
            ui.add_space(6.0);
        }
    });
}

/// A combo box choosing the story the panels show; returns the chosen story's index.
pub fn story_picker(ui: &mut egui::Ui, cx: &mut AppCtx<'_>) -> Option<usize> {
    let idx = picked_story(cx)?;
    let mut chosen = idx;
    ui.label("Story");
    egui::ComboBox::from_id_salt("story picker")
        .selected_text(story_label(cx.state, idx))
        .width(180.0)
        .show_ui(ui, |ui| {
            for i in 0..cx.state.session.stories.len() {
                ui.selectable_value(&mut chosen, i, story_label(cx.state, i));
            }
        });
    *cx.story = Some(cx.state.session.stories[chosen].id.clone());
    Some(chosen)
}

/// The index of the story [`story_picker`] shows (the first when none was picked; None without stories).
pub fn picked_story(cx: &AppCtx<'_>) -> Option<usize> {
    let stories = &cx.state.session.stories;
    if stories.is_empty() {
        return None;
    }
    Some(
        cx.story
            .as_deref()
            .and_then(|id| stories.iter().position(|s| s.id == id))
            .unwrap_or(0),
    )
}

fn story_label(state: &State, i: usize) -> String {
    let s = &state.session.stories[i];
    let split = state.session.split_of(&state.ws.file, &s.id);
    format!(
        "{} ({}, {})",
        s.id,
        match split {
            crate::corpus::Split::Train => "train",
            crate::corpus::Split::Test => "test",
        },
        super::playback::clock(s.duration_s())
    )
}

/// True (after saying so) when no story is loaded.
pub fn no_corpus(ui: &mut egui::Ui, cx: &AppCtx<'_>) -> bool {
    let none = cx.state.session.stories.is_empty();
    if none {
        empty(
            ui,
            "No corpus loaded",
            "Open or build a corpus in the Import panel.",
        );
    }
    none
}

/// Loads story `idx` (all of it, with its speech) into the transport under `key_prefix:<story>`.
pub fn load_story_clip(cx: &mut AppCtx<'_>, idx: usize, key_prefix: &str) {
    let clip = story_clip(&cx.state.session.stories[idx], key_prefix);
    cx.player.load(clip);
}

/// All of `story`, with its speech, as a transport clip keyed `key_prefix:<story>`.
pub fn story_clip(story: &super::session::StoryData, key_prefix: &str) -> super::playback::Clip {
    super::playback::Clip {
        key: format!("{key_prefix}:{}", story.id),
        audio: Some(story.audio.clone()),
        start_s: 0.0,
        end_s: story.duration_s(),
    }
}

/// A panel's title row.
pub fn header(ui: &mut egui::Ui, title: &str, subtitle: &str) {
    ui.horizontal(|ui| {
        ui.heading(title);
        ui.add_space(8.0);
        ui.label(RichText::new(subtitle).weak());
    });
    ui.add_space(4.0);
}

/// A notice box for an empty or not-yet-computed view.
pub fn empty(ui: &mut egui::Ui, title: &str, body: &str) {
    theme::card(ui, |ui| {
        ui.set_width(ui.available_width());
        ui.label(RichText::new(title).strong());
        ui.label(RichText::new(body).weak());
    });
}

/// The message of the most recent failed job whose name starts with `prefix`, for a panel to show why it
/// is empty.
pub fn last_error(jobs: &Jobs<State>, prefix: &str) -> Option<String> {
    jobs.errors()
        .iter()
        .rev()
        .find(|e| e.job.starts_with(prefix))
        .map(|e| format!("{} failed: {}", e.job, e.message))
}

#[cfg(test)]
mod tests {
    use super::{DialogKind, Pick};

    #[test]
    fn a_typed_path_is_checked_for_what_its_dialog_asks() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.json");
        std::fs::write(&file, "{}").unwrap();
        let empty = dir.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        let full = dir.path().join("full");
        std::fs::create_dir(&full).unwrap();
        std::fs::write(full.join("x"), "").unwrap();
        let new = dir.path().join("new.json");
        let orphan = dir.path().join("no/such/b.json");
        let ok = |kind: &DialogKind, p: &std::path::Path| kind.check(p).0;
        let says = |kind: &DialogKind, p: &std::path::Path, text: &str| {
            let (_, note) = kind.check(p);
            assert!(note.contains(text), "{kind:?} {}: {note:?}", p.display());
        };

        let open = DialogKind::of(Pick::OpenWorkspace, None);
        assert_eq!(open, DialogKind::Open);
        assert!(ok(&open, &file));
        assert!(!ok(&open, &new));
        says(&open, &new, "no such file");
        assert!(!ok(&open, &empty));
        says(&open, &empty, "is a folder, not a file");

        let existing = DialogKind::of(Pick::TalkingHeadsFolder, None);
        assert!(ok(&existing, &full) && ok(&existing, &empty));
        assert!(!ok(&existing, &dir.path().join("gone")));
        assert!(!ok(&existing, &file));

        let fresh = DialogKind::of(Pick::SynthFolder, None);
        assert!(ok(&fresh, &empty) && ok(&fresh, &dir.path().join("gone")));
        assert!(!ok(&fresh, &full));
        says(&fresh, &full, "not empty");
        assert!(!ok(&fresh, &file));
        // A link to an empty folder, which the generation refuses too.
        #[cfg(unix)]
        {
            let link = dir.path().join("link");
            std::os::unix::fs::symlink(&empty, &link).unwrap();
            assert!(!ok(&fresh, &link));
            says(&fresh, &link, "symbolic link");
            assert!(ok(&existing, &link), "a talking_heads folder may be a link");
        }

        let create = DialogKind::of(Pick::NewCorpus, Some("corpus.json"));
        assert_eq!(create, DialogKind::NewFile("corpus.json".into()));
        assert!(ok(&create, &new));
        assert!(!ok(&create, &file));
        says(&create, &file, "choose a new name");
        assert!(!ok(&create, &orphan));
        says(&create, &orphan, "no such folder");

        let save = DialogKind::of(Pick::SaveWorkspaceAs, Some("workspace.json"));
        assert!(ok(&save, &new));
        assert!(ok(&save, &file));
        says(&save, &file, "will be replaced");
        assert!(!ok(&save, &empty));
        says(&save, &empty, "add a file name");
        assert!(!ok(&save, &orphan));
    }
}
