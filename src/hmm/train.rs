//! Fitting a parallel HMM (§3.1 Stage I, §3.2 Stage II): initialisation that finds real structure,
//! segmental k-means, Baum–Welch, re-seeding and seeded restarts.
//!
//! One restart:
//! 1. **Random segmentation**: each sequence is cut into segments of N..3N frames (seeded).
//! 2. **Segment clustering**: each segment is described by the means of its N equal chunks (per-frame
//!    descriptors standardised over the data: the features for Λ, one-hot labels for Γ), and the
//!    descriptors are clustered into M groups by k-means++ (seeded) and Lloyd iterations; segment l of
//!    cluster m assigns its n-th chunk to state s_{m,n}.
//!    The hard M-step of this assignment (emissions, self-loops, π) is the starting model.
//! 3. Optional **segmental k-means** (Viterbi training, `init_iterations` rounds, default 0): hard
//!    M-step, Viterbi re-segmentation, until the path stops changing. A branch left without segments is
//!    re-seeded from the worst-fitting segment (lowest best-path score per frame) of a branch that has at
//!    least two. Measured on synthetic pattern data it tends to lock branches into degenerate durations
//!    (a state kept for one frame gets self-loop → 0, which EM cannot undo), so it is off by default:
//!    Baum–Welch straight from step 2 recovered the generating model in every seed tried.
//! 4. **Baum–Welch** until the gain per frame falls below the tolerance or the iteration cap. A branch
//!    whose expected occupancy falls below N frames is re-seeded the same way (at most 2M times).
//!
//! `restarts` such runs use independent seeds (ChaCha8, stream r of the base seed) and run in parallel
//! (rayon); the run with the best final forward log-likelihood is kept (ties: lowest restart index).

use std::sync::atomic::{AtomicU64, Ordering};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::emission::private::EmissionModel;
use super::error::HmmError;
use super::model::{FitReport, ParallelHmm, Reseed, Trainer};
use super::topology::{SequenceEnd, Topology, TransitionCounts};
use crate::progress::Control;

/// Hyper-parameters shared by the Gaussian and discrete fits (validated).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct CommonConfig {
    pub n_branches: usize,
    pub n_states: usize,
    pub end: SequenceEnd,
    pub restarts: usize,
    pub max_iterations: usize,
    pub tolerance: f64,
    pub init_iterations: usize,
    pub transition_floor: f64,
    pub seed: u64,
}

/// A hard state assignment of one sequence.
#[derive(Clone, Debug, PartialEq)]
struct HardPath {
    states: Vec<u32>,
    starts: Vec<bool>,
}

impl HardPath {
    /// Assigns frames `a..b` to branch m, chunk n → state m·N + n.
    fn assign(&mut self, a: usize, b: usize, m: usize, n: usize) {
        let len = b - a;
        for k in a..b {
            let chunk = ((k - a) * n / len).min(n - 1);
            self.states[k] = (m * n + chunk) as u32;
            self.starts[k] = k == a;
        }
    }
}

/// Fits with `cfg.restarts` seeded restarts in parallel and keeps the best.
pub(crate) fn fit<E: EmissionModel>(
    cfg: &CommonConfig,
    template: &E,
    data: &[E::Prepared],
    ctl: &Control,
) -> Result<ParallelHmm<E>, HmmError> {
    let done = AtomicU64::new(0);
    let total = cfg.restarts as u64;
    ctl.report("fitting parallel HMM", 0, total);
    let results: Vec<Result<ParallelHmm<E>, HmmError>> = (0..cfg.restarts)
        .into_par_iter()
        .map(|r| {
            let out = fit_restart(cfg, template, data, r, ctl);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            ctl.report("fitting parallel HMM", d, total);
            out
        })
        .collect();
    best_of(results)
}

/// Keeps the model with the best log-likelihood; fills in the restart summary.
pub(crate) fn best_of<E>(
    results: Vec<Result<ParallelHmm<E>, HmmError>>,
) -> Result<ParallelHmm<E>, HmmError> {
    let mut models = Vec::with_capacity(results.len());
    for r in results {
        models.push(r?);
    }
    let lls: Vec<f64> = models
        .iter()
        .map(|m| {
            m.report
                .as_ref()
                .map_or(f64::NEG_INFINITY, |r| r.log_likelihood)
        })
        .collect();
    let mut best = 0;
    for (i, ll) in lls.iter().enumerate() {
        if *ll > lls[best] {
            best = i;
        }
    }
    let mut model = models.swap_remove(best);
    if let Some(rep) = model.report.as_mut() {
        rep.restart_log_likelihoods = lls;
        rep.best_restart = best;
    }
    Ok(model)
}

/// One restart: initialisation, segmental k-means, Baum–Welch.
pub(crate) fn fit_restart<E: EmissionModel>(
    cfg: &CommonConfig,
    template: &E,
    data: &[E::Prepared],
    restart: usize,
    ctl: &Control,
) -> Result<ParallelHmm<E>, HmmError> {
    let (m_n, n_n) = (cfg.n_branches, cfg.n_states);
    let s_n = m_n * n_n;
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(restart as u64);
    let topology = Topology::uniform(m_n, n_n, 0.5, cfg.end)?;
    let model = ParallelHmm {
        topology,
        emissions: template.clone(),
        transition_floor: cfg.transition_floor,
        report: None,
    };
    let mut trainer = Trainer::from_prepared(model, data.to_vec());
    let frames = trainer.frames();
    let mut reseeds = Vec::new();

    // 1–2: random segmentation, segment clustering.
    let mut paths = initial_paths(template, data, m_n, n_n, &mut rng);
    hard_update(&mut trainer, &paths, 0..s_n);

    // 3: segmental k-means.
    for _ in 0..cfg.init_iterations {
        ctl.check()?;
        let (mut new_paths, seg_scores) = viterbi_paths(&mut trainer)?;
        let dead = reseed_hard(&mut new_paths, &seg_scores, m_n, n_n);
        reseeds.extend(dead.into_iter().map(|branch| Reseed {
            iteration: None,
            branch,
        }));
        if new_paths == paths {
            break;
        }
        paths = new_paths;
        hard_update(&mut trainer, &paths, 0..s_n);
    }

    // 4: Baum–Welch.
    let mut history = Vec::new();
    let mut converged = false;
    let mut iterations = 0;
    let mut prev = f64::NEG_INFINITY;
    let max_reseeds = 2 * m_n;
    let mut bw_reseeds = 0;
    loop {
        ctl.check()?;
        let (ll, counts, stats) = trainer.expectations()?;
        history.push(ll);
        if (ll - prev) < cfg.tolerance * frames as f64 {
            converged = true;
            break;
        }
        if iterations == cfg.max_iterations {
            break;
        }
        prev = ll;
        {
            let model = trainer.model_mut();
            model.emissions.m_step(&stats, 0..s_n, false);
            let floor = model.transition_floor;
            model.topology.m_step(&counts, floor);
        }
        iterations += 1;
        if bw_reseeds < max_reseeds {
            let dead: Vec<usize> = (0..m_n)
                .filter(|&m| {
                    counts.occupancy[m * n_n..(m + 1) * n_n].iter().sum::<f64>() < n_n as f64
                })
                .collect();
            for m in dead {
                if reseed_soft(&mut trainer, m)? {
                    reseeds.push(Reseed {
                        iteration: Some(history.len() - 1),
                        branch: m,
                    });
                    bw_reseeds += 1;
                    prev = f64::NEG_INFINITY;
                }
            }
        }
    }
    let log_likelihood = *history.last().unwrap_or(&f64::NEG_INFINITY);
    let mut model = trainer.into_model();
    model.report = Some(FitReport {
        log_likelihood,
        history,
        iterations,
        converged,
        reseeds,
        restart_log_likelihoods: Vec::new(),
        best_restart: restart,
        seed: cfg.seed,
    });
    Ok(model)
}

/// Steps 1–2: random segments, clustered by chunk-mean descriptors.
fn initial_paths<E: EmissionModel>(
    template: &E,
    data: &[E::Prepared],
    m_n: usize,
    n_n: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<HardPath> {
    let f_n = template.descriptor_dim();
    let desc: Vec<Vec<f64>> = data.iter().map(|p| template.descriptors(p)).collect();
    // Standardise descriptor dimensions over all frames.
    let mut mean = vec![0.0; f_n];
    let mut sq = vec![0.0; f_n];
    let mut count = 0.0;
    for d in &desc {
        for row in d.chunks(f_n) {
            for j in 0..f_n {
                mean[j] += row[j];
                sq[j] += row[j] * row[j];
            }
            count += 1.0;
        }
    }
    let scale: Vec<f64> = (0..f_n)
        .map(|j| {
            let m = mean[j] / count;
            let v = sq[j] / count - m * m;
            if v > 1e-12 { 1.0 / v.sqrt() } else { 0.0 }
        })
        .collect();
    let mut segs: Vec<(usize, usize, usize)> = Vec::new(); // (seq, start, end)
    for (i, p) in data.iter().enumerate() {
        let t = E::frames(p);
        let mut a = 0;
        while a < t {
            let len = rng.random_range(n_n..=3 * n_n);
            let mut b = (a + len).min(t);
            if t - b < n_n {
                b = t;
            }
            segs.push((i, a, b));
            a = b;
        }
    }
    let p_dim = n_n * f_n;
    let mut points = vec![0.0; segs.len() * p_dim];
    for (l, &(i, a, b)) in segs.iter().enumerate() {
        let len = b - a;
        let pt = &mut points[l * p_dim..(l + 1) * p_dim];
        let mut counts = vec![0.0; n_n];
        for k in a..b {
            let chunk = ((k - a) * n_n / len).min(n_n - 1);
            counts[chunk] += 1.0;
            for j in 0..f_n {
                pt[chunk * f_n + j] += desc[i][k * f_n + j] * scale[j];
            }
        }
        for (chunk, c) in counts.iter().enumerate() {
            if *c > 0.0 {
                for j in 0..f_n {
                    pt[chunk * f_n + j] /= c;
                }
            }
        }
    }
    let labels = kmeans(&points, p_dim, m_n, rng, 30);
    let mut paths: Vec<HardPath> = data
        .iter()
        .map(|p| HardPath {
            states: vec![0; E::frames(p)],
            starts: vec![false; E::frames(p)],
        })
        .collect();
    for (&(i, a, b), &m) in segs.iter().zip(&labels) {
        paths[i].assign(a, b, m, n_n);
    }
    paths
}

/// k-means++ seeding and Lloyd iterations; returns one cluster per point.
fn kmeans(
    points: &[f64],
    dim: usize,
    k: usize,
    rng: &mut ChaCha8Rng,
    iterations: usize,
) -> Vec<usize> {
    let n = points.len() / dim.max(1);
    if n == 0 {
        return Vec::new();
    }
    let pt = |i: usize| &points[i * dim..(i + 1) * dim];
    let dist = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let mut centres: Vec<Vec<f64>> = Vec::with_capacity(k);
    centres.push(pt(rng.random_range(0..n)).to_vec());
    let mut d2: Vec<f64> = (0..n).map(|i| dist(pt(i), &centres[0])).collect();
    while centres.len() < k {
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 {
            let mut u = rng.random::<f64>() * total;
            let mut chosen = n - 1;
            for (i, d) in d2.iter().enumerate() {
                if u < *d {
                    chosen = i;
                    break;
                }
                u -= d;
            }
            chosen
        } else {
            rng.random_range(0..n)
        };
        centres.push(pt(pick).to_vec());
        let c = centres.last().map(|c| c.as_slice()).unwrap_or(&[]);
        for (i, d) in d2.iter_mut().enumerate() {
            *d = d.min(dist(pt(i), c));
        }
    }
    let mut labels = vec![0usize; n];
    for _ in 0..iterations {
        let mut changed = false;
        for (i, label) in labels.iter_mut().enumerate() {
            let mut best = 0;
            let mut bd = f64::INFINITY;
            for (c, centre) in centres.iter().enumerate() {
                let d = dist(pt(i), centre);
                if d < bd {
                    bd = d;
                    best = c;
                }
            }
            if *label != best {
                *label = best;
                changed = true;
            }
        }
        let mut sums = vec![vec![0.0; dim]; k];
        let mut counts = vec![0usize; k];
        for i in 0..n {
            counts[labels[i]] += 1;
            for (s, v) in sums[labels[i]].iter_mut().zip(pt(i)) {
                *s += v;
            }
        }
        for c in 0..k {
            if counts[c] > 0 {
                centres[c] = sums[c].iter().map(|s| s / counts[c] as f64).collect();
            } else if n >= k {
                // Empty cluster: move it to the point farthest from its centre.
                let far = (0..n)
                    .max_by(|&a, &b| {
                        dist(pt(a), &centres[labels[a]])
                            .total_cmp(&dist(pt(b), &centres[labels[b]]))
                    })
                    .unwrap_or(0);
                centres[c] = pt(far).to_vec();
                labels[far] = c;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    labels
}

/// Hard M-step of the states in `states` (emissions) and of all transitions from the given paths.
fn hard_update<E: EmissionModel>(
    trainer: &mut Trainer<E>,
    paths: &[HardPath],
    states: std::ops::Range<usize>,
) {
    let (model, data, _) = trainer.parts();
    let s_n = model.topology.total_states();
    let mut counts = TransitionCounts::new(s_n);
    let mut stats = model.emissions.new_stats();
    for (p, path) in data.iter().zip(paths) {
        add_hard_counts(&mut counts, path);
        model
            .emissions
            .add_hard(&mut stats, p, 0..path.states.len(), &path.states);
    }
    model.emissions.m_step(&stats, states, true);
    let floor = model.transition_floor;
    model.topology.m_step(&counts, floor);
}

fn add_hard_counts(counts: &mut TransitionCounts, path: &HardPath) {
    let t = path.states.len();
    for k in 0..t {
        let s = path.states[k] as usize;
        counts.occupancy[s] += 1.0;
        if k + 1 < t && !path.starts[k + 1] && path.states[k + 1] as usize == s {
            counts.self_count[s] += 1.0;
        }
    }
    if let Some(&s) = path.states.last() {
        counts.last[s as usize] += 1.0;
    }
}

/// Per-segment (sequence, start, end, branch, score per frame) of a Viterbi segmentation.
type SegScore = (usize, usize, usize, usize, f64);

/// Viterbi paths of all sequences and the per-frame best-path score of each segment under its branch.
fn viterbi_paths<E: EmissionModel>(
    trainer: &mut Trainer<E>,
) -> Result<(Vec<HardPath>, Vec<SegScore>), HmmError> {
    let (model, data, ws) = trainer.parts();
    let mut paths = Vec::with_capacity(data.len());
    let mut scores = Vec::new();
    for (i, p) in data.iter().enumerate() {
        let t = E::frames(p);
        model.viterbi_prepared(p, i, ws)?;
        let path = HardPath {
            states: ws.path[..t].to_vec(),
            starts: ws.starts[..t].to_vec(),
        };
        let segments = model.segments_from_ws(ws, t);
        let own = model.segment_scores(p, t, &segments, true);
        for (seg, sc) in segments.iter().zip(own) {
            scores.push((i, seg.start, seg.end, seg.branch, sc[0] / seg.len() as f64));
        }
        paths.push(path);
    }
    Ok((paths, scores))
}

/// Picks, for every branch without segments, the worst-fitting segment of a branch with ≥ 2 segments and
/// relabels it. Returns the re-seeded branches.
fn reseed_hard(paths: &mut [HardPath], scores: &[SegScore], m_n: usize, n_n: usize) -> Vec<usize> {
    let mut per_branch = vec![0usize; m_n];
    for s in scores {
        per_branch[s.3] += 1;
    }
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[a].4.total_cmp(&scores[b].4));
    let mut used = vec![false; scores.len()];
    let mut reseeded = Vec::new();
    for m in 0..m_n {
        if per_branch[m] > 0 {
            continue;
        }
        if let Some(&l) = order.iter().find(|&&l| {
            !used[l] && per_branch[scores[l].3] >= 2 && scores[l].2 - scores[l].1 >= n_n
        }) {
            let (i, a, b, from, _) = scores[l];
            used[l] = true;
            per_branch[from] -= 1;
            per_branch[m] += 1;
            paths[i].assign(a, b, m, n_n);
            reseeded.push(m);
        }
    }
    reseeded
}

/// Re-seeds branch m of the current model from the worst-fitting Viterbi segment of another branch with
/// at least two segments. Returns false if there is no such segment.
fn reseed_soft<E: EmissionModel>(trainer: &mut Trainer<E>, m: usize) -> Result<bool, HmmError> {
    let (m_n, n_n) = (trainer.model().n_branches(), trainer.model().n_states());
    let (mut paths, scores) = viterbi_paths(trainer)?;
    let mut per_branch = vec![0usize; m_n];
    for s in &scores {
        per_branch[s.3] += 1;
    }
    let Some(&(i, a, b, _, _)) = scores
        .iter()
        .filter(|s| s.3 != m && per_branch[s.3] >= 2 && s.2 - s.1 >= n_n)
        .min_by(|x, y| x.4.total_cmp(&y.4))
    else {
        return Ok(false);
    };
    paths[i].assign(a, b, m, n_n);
    let (model, data, _) = trainer.parts();
    let mut stats = model.emissions.new_stats();
    let states = &paths[i].states[a..b];
    model.emissions.add_hard(&mut stats, &data[i], a..b, states);
    model.emissions.m_step(&stats, m * n_n..(m + 1) * n_n, true);
    let floor = model.transition_floor;
    let per_state = (b - a) as f64 / n_n as f64;
    let stay = (1.0 - 1.0 / per_state).clamp(floor.max(1e-3), 1.0 - floor.max(1e-3));
    let mut loops = model.topology.self_loops().to_vec();
    loops[m * n_n..(m + 1) * n_n]
        .iter_mut()
        .for_each(|v| *v = stay);
    let mut topo = Topology::new(
        m_n,
        n_n,
        loops,
        model.topology.entries().to_vec(),
        model.topology.end(),
    )?;
    topo.set_entry(m, 1.0 / m_n as f64);
    model.topology = topo;
    Ok(true)
}
