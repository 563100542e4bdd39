//! `headgesture bench <target> [--json]`: speed benchmarks printing medians as JSON (speed goals are
//! checked here and in `benches/`, never in timed unit tests). Each target adds a variant below.

use clap::{Args, Subcommand};

#[path = "bench_hmm.rs"]
pub mod bench_hmm;

#[derive(Subcommand)]
pub enum BenchTarget {
    /// Offscreen head rendering: frames per second at 640x480 (render + read back), median of runs.
    #[cfg(feature = "gui")]
    Render(super::render::BenchArgs),
    /// Pitch tracker: seconds of CPU per minute of audio on the Keele and Praat reference files.
    Pitch(super::bench_pitch::Args),
    /// HMM engine: ms per Baum–Welch iteration and per Viterbi pass at the paper's sizes, single-threaded.
    Hmm(HmmArgs),
    /// The workbench driven headless with a 7-minute story: median frame time per panel.
    #[cfg(feature = "gui")]
    Gui(super::gui::BenchArgs),
}

#[derive(Args)]
pub struct HmmArgs {
    /// Print machine-readable JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Timed runs per measurement (the median is reported).
    #[arg(long, default_value_t = 9, value_parser = super::parse_count)]
    pub runs: usize,
    /// Only this size: gesture, prosody or discrete.
    #[arg(long)]
    pub size: Option<String>,
}

pub fn run(target: BenchTarget) -> anyhow::Result<()> {
    match target {
        #[cfg(feature = "gui")]
        BenchTarget::Render(args) => super::render::bench(args),
        BenchTarget::Pitch(args) => super::bench_pitch::run(args),
        BenchTarget::Hmm(args) => run_hmm(args),
        #[cfg(feature = "gui")]
        BenchTarget::Gui(args) => super::gui::bench(args),
    }
}

fn run_hmm(args: HmmArgs) -> anyhow::Result<()> {
    let cases: Vec<_> = bench_hmm::CASES
        .iter()
        .filter(|c| args.size.as_deref().is_none_or(|s| s == c.name))
        .collect();
    if cases.is_empty() {
        anyhow::bail!(
            "unknown size {:?}: use gesture, prosody or discrete",
            args.size.unwrap_or_default()
        );
    }
    let runs = args.runs;
    // Single-threaded by construction: the EM step and Viterbi pass of one model run on this thread.
    let mut results = Vec::new();
    let simd = headgesture::hmm::simd_backend();
    eprintln!("bench hmm: vector backend {simd} (HEADGESTURE_SIMD=avx2|portable caps it)");
    for spec in cases {
        eprintln!("bench hmm: {} ...", spec.id());
        let r = bench_hmm::run_case(spec, runs)?;
        if !args.json {
            println!(
                "{:<28} EM iteration {:>6.2} ms (CPU {:>6.2}; cut short {:>6.2})   Viterbi {:>6.2} ms (CPU {:>6.2})   log-likelihood {:.6} (reference {:.6}, rel. diff {:.1e})",
                r.id,
                r.em_iteration.median_ms,
                r.em_iteration.median_cpu_ms,
                r.em_iteration_cut.median_cpu_ms,
                r.viterbi.median_ms,
                r.viterbi.median_cpu_ms,
                r.log_likelihood,
                r.reference_log_likelihood,
                r.relative_difference
            );
        }
        results.push(r);
    }
    if args.json {
        super::print_json(&serde_json::json!({
            "target": "hmm",
            "threads": 1,
            "simd": simd,
            "runs": runs,
            "statistic": "median",
            "cases": results,
        }))?;
    }
    Ok(())
}

/// Median of a non-empty list of timings (sorted copy).
pub fn median(xs: &[f64]) -> f64 {
    let mut v = xs.to_vec();
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}
