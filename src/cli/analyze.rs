//! `headgesture analyze --corpus corpus.json --out model.json [--gesture-patterns auto|K]
//! [--prosody-patterns auto|K] [--joint-patterns auto|K] [--json]`: Stage I and II of §3 on a corpus
//! (`headgesture::analysis`). The JSON summary has the chosen M's, every α/β (and ε_n) curve with its
//! suggestion, and, for a corpus with planted truth, how well the structure was recovered.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use headgesture::analysis::{
    self, AnalysisError, AnalysisModel, AnalysisParams, Choices, MRange, PatternChoice,
    model::SweepSummary, recovery::Recovery,
};
use headgesture::corpus::Corpus;
use headgesture::progress::Control;

use super::{TermProgress, cancel_flag, outguard, print_json};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The corpus manifest (corpus.json); its `train` stories are analysed. Every story is read, the
    /// test stories too (their prosody is normalised with the training statistics), so a video story
    /// needs its tracked angles (`headgesture track --corpus`) whatever its split.
    #[arg(long)]
    pub corpus: PathBuf,
    /// Output model (JSON).
    #[arg(long)]
    pub out: PathBuf,
    /// Number of gesture patterns M of Λg: `auto` (the suggestion of `--m-rule`) or a number.
    #[arg(long, default_value = "auto")]
    pub gesture_patterns: PatternChoice,
    /// Number of prosody patterns M of Λp.
    #[arg(long, default_value = "auto")]
    pub prosody_patterns: PatternChoice,
    /// Number of joint patterns M of Γgp (auto: near the crossing, ≥ M of Λg, smallest held-out ε_n).
    #[arg(long, default_value = "auto")]
    pub joint_patterns: PatternChoice,
    // The defaults are the core's (`AnalysisParams::default()`), which a new workbench workspace
    // has too.
    /// Swept M range of Λg, e.g. 2..12.
    #[arg(long, default_value_t = AnalysisParams::default().gesture_range, value_parser = parse_range)]
    pub gesture_range: MRange,
    /// Swept M range of Λp.
    #[arg(long, default_value_t = AnalysisParams::default().prosody_range, value_parser = parse_range)]
    pub prosody_range: MRange,
    /// Swept M range of Γgp.
    #[arg(long, default_value_t = AnalysisParams::default().joint_range, value_parser = parse_range)]
    pub joint_range: MRange,
    /// How Stage I suggests M: `alpha_knee` (the knee of α by the L-method) or `crossing` (the first
    /// crossing of the min–max normalised α and β, §5.2). The JSON's suggestion names both results.
    #[arg(long, default_value = AnalysisParams::default().m_rule.name())]
    pub m_rule: headgesture::analysis::select::MRule,
    /// Seeded restarts of every HMM fit.
    #[arg(long, default_value_t = AnalysisParams::default().restarts)]
    pub restarts: usize,
    /// Base seed of every fit.
    #[arg(long, default_value_t = AnalysisParams::default().seed)]
    pub seed: u64,
    /// Stream weight κ_g of the gesture labels in training Γgp (eq. 18).
    #[arg(long, default_value_t = AnalysisParams::default().stream_weights[0], allow_negative_numbers = true)]
    pub kappa_gesture: f64,
    /// Stream weight κ_p of the prosody labels in Γgp (eq. 18).
    #[arg(long, default_value_t = AnalysisParams::default().stream_weights[1], allow_negative_numbers = true)]
    pub kappa_prosody: f64,
    /// Print the JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `A..B` or `A..=B` (inclusive either way).
pub fn parse_range(s: &str) -> Result<MRange, String> {
    let (a, b) = s
        .split_once("..=")
        .or_else(|| s.split_once(".."))
        .ok_or_else(|| format!("`{s}` is not a range like 2..12"))?;
    let a: usize = a
        .trim()
        .parse()
        .map_err(|_| format!("`{a}` is not a number"))?;
    let b: usize = b
        .trim()
        .parse()
        .map_err(|_| format!("`{b}` is not a number"))?;
    if a == 0 || a > b {
        return Err(format!("{a}..{b}: need 1 <= start <= end"));
    }
    Ok(MRange::new(a, b))
}

#[derive(serde::Serialize)]
struct StreamSummary<'a> {
    chosen_m: usize,
    chosen_by_user: bool,
    n_states: usize,
    sweep: &'a SweepSummary,
}

#[derive(serde::Serialize)]
struct Summary<'a> {
    corpus: PathBuf,
    out: PathBuf,
    training_stories: Vec<String>,
    gesture_rate_hz: f64,
    chosen: [usize; 3],
    gesture: StreamSummary<'a>,
    prosody: StreamSummary<'a>,
    joint: StreamSummary<'a>,
    eps_n_data: &'a str,
    recovery: Option<&'a Recovery>,
    /// What in the corpus analysed without error but deserves a look (also printed on stderr).
    warnings: &'a [String],
    timing_s: Timing,
    elapsed_s: f64,
}

/// Wall-clock seconds per step.
#[derive(serde::Serialize, Default)]
struct Timing {
    load: f64,
    stage1_sweep: f64,
    stage1_choose: f64,
    stage2_sweep: f64,
    stage2_choose: f64,
}

/// [`analysis::analyze`] step by step, timing each step.
fn run_steps(
    corpus: &Corpus,
    params: &AnalysisParams,
    choices: Choices,
    ctl: &Control,
    timing: &mut Timing,
) -> Result<AnalysisModel, AnalysisError> {
    let mut t = Instant::now();
    let mut lap = || {
        let s = t.elapsed().as_secs_f64();
        t = Instant::now();
        s
    };
    let data = analysis::load_corpus_data(corpus, &params.prosody, ctl)?;
    timing.load = lap();
    let sweep1 = analysis::stage1_sweep(&data, params, ctl)?;
    timing.stage1_sweep = lap();
    let s1 = analysis::stage1_choose(
        &data,
        &sweep1,
        choices.gesture,
        choices.prosody,
        params,
        ctl,
    )?;
    timing.stage1_choose = lap();
    let sweep2 = analysis::stage2_sweep(&data, &s1, params, ctl)?;
    timing.stage2_sweep = lap();
    let s2 = analysis::stage2_choose(&s1, &sweep2, choices.joint, params, ctl)?;
    let model = AnalysisModel::assemble(&data, params, &sweep1, &s1, &sweep2, &s2)?;
    timing.stage2_choose = lap();
    Ok(model)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let start = Instant::now();
    outguard::refuse_overwriting(&args.out, "--out", &[("--corpus", &args.corpus)])?;
    let corpus =
        Corpus::load(&args.corpus).with_context(|| format!("loading {}", args.corpus.display()))?;
    outguard::refuse_overwriting_any(
        &args.out,
        "--out",
        &outguard::corpus_inputs(&corpus, "--corpus", true),
    )?;
    outguard::refuse_other_format(&args.out, "--out", "a model (JSON)", &["json"])?;
    let params = AnalysisParams {
        gesture_range: args.gesture_range,
        prosody_range: args.prosody_range,
        joint_range: args.joint_range,
        restarts: args.restarts,
        seed: args.seed,
        stream_weights: [args.kappa_gesture, args.kappa_prosody],
        m_rule: args.m_rule,
        ..AnalysisParams::default()
    };
    for (name, k) in [
        ("--kappa-gesture", args.kappa_gesture),
        ("--kappa-prosody", args.kappa_prosody),
    ] {
        let max = headgesture::analysis::stage1::MAX_STREAM_WEIGHT;
        if !(k.is_finite() && k > 0.0 && k <= max) {
            anyhow::bail!("{name} {k}: a stream weight must be above 0 and at most {max}");
        }
    }
    let choices = Choices {
        gesture: args.gesture_patterns,
        prosody: args.prosody_patterns,
        joint: args.joint_patterns,
    };
    let bar = TermProgress::new();
    let sink = |p| bar.report(p);
    let ctl = Control::new(&sink, cancel_flag());
    let mut timing = Timing::default();
    let model = run_steps(&corpus, &params, choices, &ctl, &mut timing);
    bar.finish();
    let model = model?;
    model.save(&args.out)?;
    let summary = Summary {
        corpus: args.corpus.clone(),
        out: args.out.clone(),
        training_stories: model
            .training_stories
            .iter()
            .map(|s| s.id.clone())
            .collect(),
        gesture_rate_hz: model.gesture_rate_hz,
        chosen: model.pattern_counts(),
        gesture: StreamSummary {
            chosen_m: model.gesture.chosen.m,
            chosen_by_user: model.gesture.chosen.chosen_by_user,
            n_states: model.gesture.sweep.n_states,
            sweep: &model.gesture.sweep,
        },
        prosody: StreamSummary {
            chosen_m: model.prosody.chosen.m,
            chosen_by_user: model.prosody.chosen.chosen_by_user,
            n_states: model.prosody.sweep.n_states,
            sweep: &model.prosody.sweep,
        },
        joint: StreamSummary {
            chosen_m: model.joint.m,
            chosen_by_user: model.joint.chosen_by_user,
            n_states: model.joint.sweep.n_states,
            sweep: &model.joint.sweep,
        },
        eps_n_data: &model.joint.eps_n_data,
        recovery: model.recovery.as_ref(),
        warnings: &model.warnings,
        timing_s: timing,
        elapsed_s: start.elapsed().as_secs_f64(),
    };
    for w in summary.warnings {
        eprintln!("warning: {w}");
    }
    if args.json {
        print_json(&summary)
    } else {
        let [g, p, j] = summary.chosen;
        eprintln!(
            "wrote {}: M = {g} gesture, {p} prosody, {j} joint patterns ({:.1} s)",
            args.out.display(),
            summary.elapsed_s
        );
        for (name, s) in [
            ("gesture", &summary.gesture),
            ("prosody", &summary.prosody),
            ("joint", &summary.joint),
        ] {
            eprintln!(
                "  {name}: suggested M = {} ({})",
                s.sweep.suggestion.m, s.sweep.suggestion.rule
            );
        }
        if let Some(r) = summary.recovery {
            eprintln!(
                "  planted {:?}: gesture ARI {:.3}, prosody ARI {:.3}, joint ARI {:.3}",
                r.planted, r.gesture_ari, r.prosody_ari, r.joint_ari
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse() {
        assert_eq!(parse_range("2..12").unwrap(), MRange::new(2, 12));
        assert_eq!(parse_range("3..=5").unwrap(), MRange::new(3, 5));
        assert!(parse_range("0..3").is_err());
        assert!(parse_range("5..3").is_err());
        assert!(parse_range("x").is_err());
    }
}
