//! `headgesture gui [WORKSPACE.json]`: opens the workbench on a saved workspace (or, without one, on the
//! built-in demo workspace, as `headgesture` with no arguments does).

use std::path::PathBuf;

use anyhow::bail;
use clap::Args as ClapArgs;
use headgesture::app::{self, Panel, Start};

#[derive(ClapArgs)]
pub struct Args {
    /// A workspace file (JSON); without it, the built-in demo workspace.
    pub workspace: Option<PathBuf>,
    /// The panel to show first: import, tracking, prosody, patterns, segments, joint, synthesis, transplant.
    #[arg(long)]
    pub panel: Option<String>,
    /// Window size WIDTHxHEIGHT in points (default 1500x920).
    #[arg(long)]
    pub size: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let panel = match args.panel.as_deref() {
        None => None,
        Some(name) => match Panel::ALL
            .into_iter()
            .find(|p| p.key() == name.to_ascii_lowercase())
        {
            Some(p) => Some(p),
            None => bail!(
                "unknown panel `{name}`: use one of {}",
                Panel::ALL.map(|p| p.key()).join(", ")
            ),
        },
    };
    let size = match args.size.as_deref() {
        None => None,
        Some(s) => {
            let parsed = s
                .split_once('x')
                .and_then(|(w, h)| {
                    Some((w.trim().parse::<f32>().ok()?, h.trim().parse::<f32>().ok()?))
                })
                .filter(|(w, h)| *w >= 320.0 && *h >= 240.0);
            match parsed {
                Some((w, h)) => Some([w, h]),
                None => bail!("--size {s}: expected WIDTHxHEIGHT, at least 320x240"),
            }
        }
    };
    let start = match args.workspace {
        Some(p) => Start::File(p),
        None => Start::Demo,
    };
    app::run_with(start, panel, size)
}
