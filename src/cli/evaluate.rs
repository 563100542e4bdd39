//! `headgesture evaluate --model model.json --corpus corpus.json [--split test] [--trials 100] [--json]`:
//! Table 1 of §5.3 and the modern measures (`headgesture::analysis::evaluate`): ε_n, ε_m, ε_e as
//! [mean, std] over synthesis trials for Γgp, the IOHMM baseline, random segments and the mean pose.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use headgesture::analysis::AnalysisModel;
use headgesture::analysis::evaluate::{EvaluateParams, MethodScores, evaluate_corpus};
use headgesture::corpus::{Corpus, Split};
use headgesture::progress::Control;

use headgesture::synthesis::LabelDecoding;

use super::synthesize::parse_label_decoding;
use super::{TermProgress, cancel_flag, print_json};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The analysis model.
    #[arg(long)]
    pub model: PathBuf,
    /// The corpus whose stories are evaluated.
    #[arg(long)]
    pub corpus: PathBuf,
    /// Which split to evaluate on.
    #[arg(long, default_value = "test", value_parser = parse_split)]
    pub split: Split,
    /// Synthesis trials per method.
    #[arg(long, default_value_t = EvaluateParams::default().trials)]
    pub trials: usize,
    /// Base seed (trial t uses seed + t).
    #[arg(long, default_value_t = EvaluateParams::default().seed)]
    pub seed: u64,
    /// IOHMM states (default M·N of Γgp).
    #[arg(long)]
    pub iohmm_states: Option<usize>,
    /// Overrides the model's setting. How the gesture labels are read off Γgp: `viterbi` (the paper, eq. 19
    /// on the best state path), `posterior` (each frame's most probable label under Γp's state
    /// posteriors) or `sampled` (a path drawn from Γp's posterior, another every trial).
    #[arg(long, value_parser = parse_label_decoding)]
    pub label_decoding: Option<LabelDecoding>,
    /// Keep probabilities of the degraded-oracle rows: the oracle labels with each segment kept with this
    /// probability, otherwise relabelled (comma-separated; `none` for no rows).
    #[arg(long, default_value = "0.75,0.5,0.25", value_parser = parse_keep)]
    pub oracle_keep: Keep,
    /// Whose mean and spread normalise each test story's pitch and intensity: `own` (the story's own,
    /// as `synthesize` does, so a story's synthesis is what is scored) or `model` (the training
    /// speaker's pooled statistics, stored in the model).
    #[arg(long, value_parser = super::synthesize::parse_speech_stats, default_value = "own")]
    pub speech_stats: headgesture::synthesis::SpeechStats,
    /// Print the evaluation as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The `--oracle-keep` list.
#[derive(Debug, Clone)]
pub struct Keep(pub Vec<f64>);

fn parse_keep(s: &str) -> Result<Keep, String> {
    if s.trim() == "none" {
        return Ok(Keep(Vec::new()));
    }
    s.split(',')
        .map(|v| {
            let k: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("`{v}` is not a number"))?;
            if (0.0..=1.0).contains(&k) {
                Ok(k)
            } else {
                Err(format!("{k} is not a probability in [0, 1]"))
            }
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Keep)
}

fn parse_split(s: &str) -> Result<Split, String> {
    match s {
        "train" => Ok(Split::Train),
        "test" => Ok(Split::Test),
        _ => Err(format!("`{s}`: the split is `train` or `test`")),
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let start = Instant::now();
    let model = AnalysisModel::load(&args.model)?;
    let corpus =
        Corpus::load(&args.corpus).with_context(|| format!("loading {}", args.corpus.display()))?;
    let mut synthesis = model.params.synthesis.clone();
    if let Some(d) = args.label_decoding {
        synthesis.label_decoding = d;
    }
    let params = EvaluateParams {
        trials: args.trials,
        seed: args.seed,
        synthesis,
        iohmm_states: args.iohmm_states,
        oracle_keep: args.oracle_keep.0.clone(),
        speech_stats: args.speech_stats,
        ..EvaluateParams::default()
    };
    let bar = TermProgress::new();
    let sink = |p| bar.report(p);
    let ctl = Control::new(&sink, cancel_flag());
    let e = evaluate_corpus(&model, &corpus, args.split, &params, &ctl);
    bar.finish();
    let e = e?;
    for w in &e.warnings {
        eprintln!("warning: {w}");
    }
    if args.json {
        print_json(&e)
    } else {
        let row = |name: &str, m: &MethodScores| {
            eprintln!(
                "{name:>17}  eps_n {:.4} ± {:.4}   eps_m {:.4} ± {:.4}   eps_e {:.3} ± {:.3} deg",
                m.eps_n[0], m.eps_n[1], m.eps_m[0], m.eps_m[1], m.eps_e[0], m.eps_e[1]
            )
        };
        // The mean pose and the expected motions are one motion each: no spread over trials.
        let one = |name: &str, m: &MethodScores| {
            eprintln!(
                "{name:>17}  eps_n {:.4}            eps_m {:.4}            eps_e {:.3}         deg  (one motion)",
                m.eps_n[0], m.eps_m[0], m.eps_e[0]
            )
        };
        eprintln!(
            "{} frames of {:?} ({} trials, {:.1} s)",
            e.frames,
            e.stories,
            e.trials,
            start.elapsed().as_secs_f64()
        );
        row("gamma_gp", &e.gamma_gp);
        row("iohmm", &e.iohmm);
        row("random_segments", &e.random_segments);
        one("mean_pose", &e.mean_pose);
        row("oracle_labels", &e.oracle_labels);
        if let Some(x) = &e.gamma_gp_expected {
            one("gamma_gp_expected", x);
        }
        if let Some(x) = &e.iohmm_expected {
            one("iohmm_expected", x);
        }
        for d in &e.oracle_degraded {
            row(
                &format!("oracle {:.0}% agree", 100.0 * d.agreement[0]),
                &d.scores,
            );
        }
        eprintln!(
            "label agreement with the oracle: gamma_gp {:.3}, iohmm {:.3}, majority {:.3}",
            e.label_agreement.gamma_gp, e.label_agreement.iohmm, e.label_agreement.majority
        );
        let shares = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{:.2}", x))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let l = &e.label_shares;
        eprintln!(
            "label shares per pattern: gamma_gp [{}], iohmm [{}], test motion [{}], training [{}]",
            shares(&l.gamma_gp),
            shares(&l.iohmm),
            shares(&l.oracle),
            shares(&l.training)
        );
        Ok(())
    }
}
