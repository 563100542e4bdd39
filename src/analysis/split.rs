//! Warm starts for the Stage I sweeps (§3.1): the model of M + 1 patterns grown from the fitted model
//! of M by splitting one branch, then refined by Baum–Welch.
//!
//! Each M of a sweep is first fitted from scratch (seeded restarts, [`crate::hmm::HmmParams::sweep`]).
//! Independent fits of neighbouring M land in different local optima of the likelihood, so α(M) and
//! β(M) jump about from one M to the next (measured on the synthetic speaker, seed 1: the gesture fit
//! of M = 9 had a lower likelihood than that of M = 8, and β went 58.6, 28.9, 42.0, 44.6, 44.5, 33.3, …).
//! Growing M + 1 from M is the classic divisive route (bisecting k-means, HTK's mixture splitting): the
//! patterns already found are kept and one of them is divided, so the likelihood of the split model
//! starts at least where M's ended and the curves change by one pattern at a time.
//!
//! **A split of branch b.** The training stories are segmented by Viterbi under the model of M
//! (eqs. 11–13). Each segment of b is described by the means of its N equal chunks (standardised per
//! dimension over all frames) and those descriptors are divided into two groups by 2-means (seeded
//! deterministically by the farthest descriptor from the mean and the farthest from that one). Branch b
//! is duplicated as branch M; the segments of the second group move to it, keeping their Viterbi state
//! alignment, and the emissions and self-loops of both branches are re-estimated from their frames (the
//! other branches keep their fitted parameters); b's entry probability is shared in proportion to the
//! segment counts. Baum–Welch then runs with the sweep's tolerance and iteration cap.
//!
//! **Which branches.** The branches whose segment descriptors have the largest within-branch sum of
//! squared distances (the bisecting k-means criterion) are tried, at most `restarts` of them, in
//! parallel. The sweep keeps, for every M, whichever of the fresh fit and the split candidates has the
//! highest forward log-likelihood — the criterion EM maximises and the one restarts are judged by.

use rayon::prelude::*;

use super::AnalysisError;
use crate::hmm::{FitReport, ParallelGaussianHmm, Topology, Trainer};
use crate::progress::Control;

/// Baum–Welch settings of a refinement.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Refine {
    pub tolerance: f64,
    pub max_iterations: usize,
    pub seed: u64,
}

/// One Viterbi segment: (sequence, start, end, branch) and its per-frame state within the branch.
struct Seg {
    seq: usize,
    start: usize,
    end: usize,
    branch: usize,
}

fn segments<F: AsRef<[f64]>, S: AsRef<[F]>>(
    model: &ParallelGaussianHmm,
    seqs: &[S],
) -> Result<(Vec<Seg>, Vec<Vec<usize>>), AnalysisError> {
    let mut segs = Vec::new();
    let mut states = Vec::with_capacity(seqs.len());
    for (i, s) in seqs.iter().enumerate() {
        let d = model.decode(s.as_ref())?;
        segs.extend(d.segments.iter().map(|g| Seg {
            seq: i,
            start: g.start,
            end: g.end,
            branch: g.branch,
        }));
        states.push(d.states.iter().map(|r| r.state).collect());
    }
    Ok((segs, states))
}

/// Standardised chunk-mean descriptor of a segment (N chunks × D dims).
fn descriptor<F: AsRef<[f64]>>(x: &[F], seg: &Seg, n: usize, scale: &[f64]) -> Vec<f64> {
    let d = scale.len();
    let mut v = vec![0.0; n * d];
    let mut count = vec![0.0; n];
    let len = seg.end - seg.start;
    for k in seg.start..seg.end {
        let c = ((k - seg.start) * n / len).min(n - 1);
        count[c] += 1.0;
        for (j, x) in x[k].as_ref().iter().enumerate() {
            v[c * d + j] += x * scale[j];
        }
    }
    for c in 0..n {
        if count[c] > 0.0 {
            v[c * d..(c + 1) * d]
                .iter_mut()
                .for_each(|e| *e /= count[c]);
        }
    }
    v
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

fn centroid(points: &[&Vec<f64>]) -> Vec<f64> {
    let mut c = vec![0.0; points.first().map_or(0, |p| p.len())];
    for p in points {
        c.iter_mut().zip(p.iter()).for_each(|(c, v)| *c += v);
    }
    let n = points.len().max(1) as f64;
    c.iter_mut().for_each(|e| *e /= n);
    c
}

/// 2-means of `points` (deterministic seeding); None when a group would be empty.
fn two_means(points: &[&Vec<f64>]) -> Option<Vec<bool>> {
    if points.len() < 2 {
        return None;
    }
    let mean = centroid(points);
    let far = |from: &[f64]| {
        (0..points.len()).max_by(|&a, &b| dist2(points[a], from).total_cmp(&dist2(points[b], from)))
    };
    let a = far(&mean)?;
    let b = far(points[a])?;
    let mut centres = [points[a].clone(), points[b].clone()];
    let mut second = vec![false; points.len()];
    for _ in 0..50 {
        let next: Vec<bool> = points
            .iter()
            .map(|p| dist2(p, &centres[1]) < dist2(p, &centres[0]))
            .collect();
        let groups: [Vec<&Vec<f64>>; 2] = [false, true].map(|g| {
            points
                .iter()
                .zip(&next)
                .filter(|(_, s)| **s == g)
                .map(|(p, _)| *p)
                .collect()
        });
        if groups.iter().any(|g| g.is_empty()) {
            return None;
        }
        centres = [centroid(&groups[0]), centroid(&groups[1])];
        let done = next == second;
        second = next;
        if done {
            break;
        }
    }
    Some(second)
}

/// The initial models of M + 1 branches: splits of the branches of `model` with the largest
/// within-branch descriptor spread, at most `max_candidates` of them (module docs).
pub(crate) fn split_inits<F: AsRef<[f64]>, S: AsRef<[F]>>(
    model: &ParallelGaussianHmm,
    seqs: &[S],
    max_candidates: usize,
) -> Result<Vec<ParallelGaussianHmm>, AnalysisError> {
    let (m_n, n_n) = (model.n_branches(), model.n_states());
    let dim = model.emissions().dim();
    let (segs, states) = segments(model, seqs)?;
    // Standardise descriptor dimensions over all frames.
    let (mut sum, mut sq, mut count) = (vec![0.0; dim], vec![0.0; dim], 0.0);
    for s in seqs {
        for f in s.as_ref() {
            for (j, v) in f.as_ref().iter().enumerate() {
                sum[j] += v;
                sq[j] += v * v;
            }
            count += 1.0;
        }
    }
    let scale: Vec<f64> = (0..dim)
        .map(|j| {
            let var = sq[j] / count - (sum[j] / count).powi(2);
            if var > 1e-12 { 1.0 / var.sqrt() } else { 0.0 }
        })
        .collect();
    let desc: Vec<Vec<f64>> = segs
        .iter()
        .map(|g| descriptor(seqs[g.seq].as_ref(), g, n_n, &scale))
        .collect();
    let members =
        |b: usize| -> Vec<usize> { (0..segs.len()).filter(|&l| segs[l].branch == b).collect() };
    let mut spread: Vec<(usize, f64)> = (0..m_n)
        .map(|b| {
            let pts: Vec<&Vec<f64>> = members(b).iter().map(|&l| &desc[l]).collect();
            let c = centroid(&pts);
            (b, pts.iter().map(|p| dist2(p, &c)).sum::<f64>())
        })
        .collect();
    spread.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut out = Vec::new();
    for &(b, _) in spread.iter() {
        if out.len() == max_candidates {
            break;
        }
        let idx = members(b);
        let pts: Vec<&Vec<f64>> = idx.iter().map(|&l| &desc[l]).collect();
        let Some(second) = two_means(&pts) else {
            continue;
        };
        let moved: Vec<&Seg> = idx
            .iter()
            .zip(&second)
            .filter(|(_, s)| **s)
            .map(|(&l, _)| &segs[l])
            .collect();
        let kept: Vec<&Seg> = idx
            .iter()
            .zip(&second)
            .filter(|(_, s)| !**s)
            .map(|(&l, _)| &segs[l])
            .collect();
        out.push(grown(model, seqs, &states, b, &kept, &moved)?);
    }
    Ok(out)
}

/// Hard re-estimate of one branch's states from the given segments (Viterbi state alignment kept).
/// Returns (means, variances, self-loops) per state; states without frames keep `fallback`'s values.
#[allow(clippy::type_complexity)]
fn hard_branch<F: AsRef<[f64]>, S: AsRef<[F]>>(
    model: &ParallelGaussianHmm,
    seqs: &[S],
    states: &[Vec<usize>],
    b: usize,
    segs: &[&Seg],
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<f64>) {
    let (n_n, dim) = (model.n_states(), model.emissions().dim());
    let em = model.emissions();
    let floor = em.variance_floor();
    let mut sum = vec![vec![0.0; dim]; n_n];
    let mut sq = vec![vec![0.0; dim]; n_n];
    let mut occ = vec![0.0f64; n_n];
    let mut stay = vec![0.0f64; n_n];
    for g in segs {
        let x = seqs[g.seq].as_ref();
        for k in g.start..g.end {
            let n = states[g.seq][k];
            occ[n] += 1.0;
            if k + 1 < g.end && states[g.seq][k + 1] == n {
                stay[n] += 1.0;
            }
            for (j, v) in x[k].as_ref().iter().enumerate() {
                sum[n][j] += v;
                sq[n][j] += v * v;
            }
        }
    }
    let mut means = Vec::with_capacity(n_n);
    let mut vars = Vec::with_capacity(n_n);
    let mut loops = Vec::with_capacity(n_n);
    for n in 0..n_n {
        let s = b * n_n + n;
        if occ[n] < 1.0 {
            means.push(em.mean(s).to_vec());
            vars.push(em.variance(s).to_vec());
            loops.push(model.topology().self_loop(b, n));
            continue;
        }
        let mu: Vec<f64> = sum[n].iter().map(|v| v / occ[n]).collect();
        let var: Vec<f64> = (0..dim)
            .map(|j| (sq[n][j] / occ[n] - mu[j] * mu[j]).max(floor[j]))
            .collect();
        means.push(mu);
        vars.push(var);
        loops.push((stay[n] / occ[n]).clamp(0.01, 0.99));
    }
    (means, vars, loops)
}

fn grown<F: AsRef<[f64]>, S: AsRef<[F]>>(
    model: &ParallelGaussianHmm,
    seqs: &[S],
    states: &[Vec<usize>],
    b: usize,
    kept: &[&Seg],
    moved: &[&Seg],
) -> Result<ParallelGaussianHmm, AnalysisError> {
    let (m_n, n_n) = (model.n_branches(), model.n_states());
    let em = model.emissions();
    let topo = model.topology();
    let mut means: Vec<Vec<f64>> = (0..m_n * n_n).map(|s| em.mean(s).to_vec()).collect();
    let mut vars: Vec<Vec<f64>> = (0..m_n * n_n).map(|s| em.variance(s).to_vec()).collect();
    let mut loops = topo.self_loops().to_vec();
    let (km, kv, kl) = hard_branch(model, seqs, states, b, kept);
    let (mm, mv, ml) = hard_branch(model, seqs, states, b, moved);
    for n in 0..n_n {
        means[b * n_n + n] = km[n].clone();
        vars[b * n_n + n] = kv[n].clone();
        loops[b * n_n + n] = kl[n];
    }
    means.extend(mm);
    vars.extend(mv);
    loops.extend(ml);
    let mut entries = topo.entries().to_vec();
    let share = moved.len() as f64 / (kept.len() + moved.len()) as f64;
    let pb = entries[b];
    entries[b] = pb * (1.0 - share);
    entries.push(pb * share);
    let mut emissions = crate::hmm::GaussianEmissions::new(means, vars)?;
    emissions.set_variance_floor(em.variance_floor().to_vec())?;
    let topology = Topology::new(m_n + 1, n_n, loops, entries, topo.end())?;
    let mut grown = ParallelGaussianHmm::new(topology, emissions)?;
    grown.transition_floor = model.transition_floor;
    Ok(grown)
}

/// Baum–Welch from `init` until the gain per frame falls below the tolerance or the iteration cap.
pub(crate) fn refine<F: AsRef<[f64]> + Sync, S: AsRef<[F]> + Sync>(
    init: ParallelGaussianHmm,
    seqs: &[S],
    settings: Refine,
    ctl: &Control,
) -> Result<ParallelGaussianHmm, AnalysisError> {
    let mut trainer = Trainer::new(init, seqs)?;
    let frames = trainer.frames() as f64;
    let mut history = Vec::new();
    let mut prev = f64::NEG_INFINITY;
    let mut converged = false;
    let mut iterations = 0;
    loop {
        ctl.check()?;
        if iterations == settings.max_iterations {
            history.push(trainer.log_likelihood()?);
            break;
        }
        let ll = trainer.em_step()?;
        history.push(ll);
        if ll - prev < settings.tolerance * frames {
            converged = true;
            break;
        }
        prev = ll;
        iterations += 1;
    }
    // The last em_step updated the model after scoring it; score the final model.
    let log_likelihood = if converged {
        trainer.log_likelihood()?
    } else {
        *history.last().unwrap_or(&f64::NEG_INFINITY)
    };
    let mut model = trainer.into_model();
    model.report = Some(FitReport {
        log_likelihood,
        history,
        iterations,
        converged,
        reseeds: Vec::new(),
        restart_log_likelihoods: Vec::new(),
        best_restart: 0,
        seed: settings.seed,
    });
    Ok(model)
}

/// The best (highest log-likelihood) refined split of `model`, or None when no branch can be split.
pub(crate) fn best_split<F: AsRef<[f64]> + Sync, S: AsRef<[F]> + Sync>(
    model: &ParallelGaussianHmm,
    seqs: &[S],
    max_candidates: usize,
    settings: Refine,
    ctl: &Control,
) -> Result<Option<ParallelGaussianHmm>, AnalysisError> {
    let inits = split_inits(model, seqs, max_candidates)?;
    let fits: Vec<ParallelGaussianHmm> = inits
        .into_par_iter()
        .map(|init| refine(init, seqs, settings, ctl))
        .collect::<Result<_, _>>()?;
    Ok(fits
        .into_iter()
        .fold(None, |best: Option<ParallelGaussianHmm>, f| {
            let ll = |h: &ParallelGaussianHmm| {
                h.report().map_or(f64::NEG_INFINITY, |r| r.log_likelihood)
            };
            match best {
                Some(b) if ll(&b) >= ll(&f) => Some(b),
                _ => Some(f),
            }
        }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::recovery::adjusted_rand_index;
    use crate::hmm::{GaussianEmissions, SequenceEnd};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Three patterns of N = 3 states in 2-D: two rise along x to different heights of y, one falls.
    fn planted() -> ParallelGaussianHmm {
        let means = vec![
            vec![0.0, 0.0],
            vec![2.0, 0.0],
            vec![4.0, 0.0],
            vec![0.0, 3.0],
            vec![2.0, 3.0],
            vec![4.0, 3.0],
            vec![4.0, -3.0],
            vec![2.0, -3.0],
            vec![0.0, -3.0],
        ];
        let vars = vec![vec![0.3, 0.3]; 9];
        let topo = Topology::new(
            3,
            3,
            vec![0.8; 9],
            vec![0.4, 0.3, 0.3],
            SequenceEnd::Complete,
        )
        .unwrap();
        ParallelGaussianHmm::new(topo, GaussianEmissions::new(means, vars).unwrap()).unwrap()
    }

    #[test]
    fn two_means_separates_two_clouds() {
        let pts: Vec<Vec<f64>> = [0.0, 0.1, 0.2, 5.0, 5.1, 5.3]
            .iter()
            .map(|&x| vec![x, -x])
            .collect();
        let refs: Vec<&Vec<f64>> = pts.iter().collect();
        let g = two_means(&refs).unwrap();
        assert_eq!(g[0], g[1]);
        assert_eq!(g[1], g[2]);
        assert_eq!(g[3], g[4]);
        assert_eq!(g[4], g[5]);
        assert_ne!(g[0], g[3]);
        // One point cannot be split.
        assert!(two_means(&refs[..1]).is_none());
    }

    #[test]
    fn splitting_a_two_pattern_fit_recovers_the_third_pattern() {
        let truth = planted();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let sample = truth.sample(150, &mut rng).unwrap();
        let seqs = vec![sample.observations.clone()];
        let labels: Vec<i64> = sample.states.iter().map(|s| s.branch as i64).collect();
        let ctl = Control::none();
        let two = ParallelGaussianHmm::params(2, 3)
            .restarts(2)
            .seed(1)
            .fit(&seqs, &ctl)
            .unwrap();
        let ll2 = two.report().unwrap().log_likelihood;
        let settings = Refine {
            tolerance: 1e-5,
            max_iterations: 100,
            seed: 0,
        };
        let three = best_split(&two, &seqs, 2, settings, &ctl).unwrap().unwrap();
        assert_eq!(three.n_branches(), 3);
        let ll3 = three.report().unwrap().log_likelihood;
        // The report's likelihood is that of the returned model.
        assert!((three.log_likelihood(&seqs).unwrap() - ll3).abs() < 1e-6 * ll3.abs());
        assert!(ll3 > ll2 + 100.0, "split {ll3} vs two patterns {ll2}");
        let found: Vec<i64> = three
            .decode(&seqs[0])
            .unwrap()
            .labels
            .iter()
            .map(|&b| b as i64)
            .collect();
        let ari = adjusted_rand_index(&labels, &found);
        assert!(ari > 0.95, "ARI {ari}");
    }
}
