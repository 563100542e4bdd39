//! The `headgesture` binary: the workbench (no arguments) and one CLI subcommand per computation.

mod cli;

use clap::{CommandFactory, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "headgesture",
    version,
    about = "Prosody-driven head-gesture analysis and animation (Sargin et al., TPAMI 2008)",
    long_about = "With no subcommand, opens the workbench on the built-in demo workspace.\n\
                  Every computation is also a subcommand; add --json for machine-readable output."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Pitch contour (Praat's "To Pitch (ac)") of a WAV file as `time_s,f0_hz`.
    Pitch(cli::pitch::Args),
    /// Prosody features f^p = [V, dV, I] at 100 Hz (§2.2) of a WAV file.
    Prosody(cli::prosody::Args),
    /// Speed benchmarks (medians, JSON).
    #[command(subcommand)]
    Bench(cli::bench::BenchTarget),
    /// Render an angle series to a video clip of the head (offscreen; ffmpeg muxes the speech).
    #[cfg(feature = "gui")]
    Render(cli::render::Args),
    /// Export an angle series (BVH skeleton animation, animated glTF head) or a model's labels of a story
    /// (Praat TextGrid).
    #[command(subcommand)]
    Export(cli::export::ExportTarget),
    /// Corpora: check a manifest, import talking-head clips, generate the synthetic speaker.
    #[command(subcommand)]
    Corpus(cli::corpus::CorpusCommand),
    /// Open the workbench on a workspace file (without one: the built-in demo workspace).
    #[cfg(feature = "gui")]
    Gui(cli::gui::Args),
    /// Head tracking (§2.1): stereo or monocular video to Euler angles.
    #[cfg(feature = "vision")]
    Track(Box<cli::track::Args>),
    /// Stage I and II analysis of a corpus (§3): gesture, prosody and joint patterns, saved as a model.
    Analyze(cli::analyze::Args),
    /// Prosody-driven head motion for a speech WAV with a model (§4).
    Synthesize(cli::synthesize::Args),
    /// Objective evaluation of a model on a corpus split (§5.3, Table 1).
    Evaluate(cli::evaluate::Args),
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("Error: {}", error_text(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each cause only when the text before does not already say
/// it (our file errors carry their I/O cause in the message, and anyhow would print it again).
fn error_text(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

fn run() -> anyhow::Result<()> {
    // `--opt -1e-3` and `--rect -5,0,10,10` reach the option (and its range check), see negatives.rs.
    let cli = Cli::parse_from(cli::negatives::join(&Cli::command(), std::env::args_os()));
    match cli.command {
        None => no_subcommand(),
        Some(Command::Pitch(args)) => cli::pitch::run(args),
        Some(Command::Prosody(args)) => cli::prosody::run(args),
        Some(Command::Bench(target)) => cli::bench::run(target),
        #[cfg(feature = "gui")]
        Some(Command::Render(args)) => cli::render::run(args),
        Some(Command::Export(target)) => cli::export::run(target),
        Some(Command::Corpus(cmd)) => cli::corpus::run(cmd),
        #[cfg(feature = "gui")]
        Some(Command::Gui(args)) => cli::gui::run(args),
        #[cfg(feature = "vision")]
        Some(Command::Track(args)) => cli::track::run(*args),
        Some(Command::Analyze(args)) => cli::analyze::run(args),
        Some(Command::Synthesize(args)) => cli::synthesize::run(args),
        Some(Command::Evaluate(args)) => cli::evaluate::run(args),
    }
}

/// No subcommand: the workbench on the built-in demo workspace.
#[cfg(feature = "gui")]
fn no_subcommand() -> anyhow::Result<()> {
    cli::gui::run(cli::gui::Args {
        workspace: None,
        panel: None,
        size: None,
    })
}

/// No subcommand in a build without the workbench: say how to get it.
#[cfg(not(feature = "gui"))]
fn no_subcommand() -> anyhow::Result<()> {
    eprintln!(
        "headgesture: this build has no workbench (it was built without the `gui` feature).\n\
         Build it with the default features (`cargo build --release`) to open the workbench, or run\n\
         `headgesture --help` for the command-line interface, which does everything the workbench does."
    );
    Ok(())
}
