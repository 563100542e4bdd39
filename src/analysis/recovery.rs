//! How well the analysis recovers planted structure, for corpora with ground truth (the synthetic
//! speaker, [`crate::corpus::synthetic`]): the adjusted Rand index (Hubert & Arabie 1985) between the
//! frame labels found by Stage I / II and the planted labels, and the suggested against the planted
//! pattern counts.
//!
//! The planted gesture stream has idle frames (label −1, the rest motion between gestures). They are
//! not a planted pattern, and idle gaps are shorter than the N = 10 frames a Λg segment needs, so the
//! headline `gesture_ari` is computed over the frames inside planted gestures; `gesture_ari_all_frames`
//! counts idle as a class of its own. Prosody is compared at 100 Hz, where both streams live; the joint
//! stream over the frames inside planted joint events.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::data::StoryData;
use super::stage1::{Stage1Sweep, StoryLabels, StreamSweep};
use crate::corpus::synthetic::{PlantedTruth, StoryTruth, TruthError};

/// Adjusted Rand index of two labelings of the same items (1 = identical partitions, ≈ 0 = chance).
/// Two single-cluster labelings give 1. Labels may be any integers.
pub fn adjusted_rand_index(a: &[i64], b: &[i64]) -> f64 {
    use std::collections::HashMap;
    let n = a.len().min(b.len());
    if n < 2 {
        return 1.0;
    }
    let mut table: HashMap<(i64, i64), u64> = HashMap::new();
    let mut rows: HashMap<i64, u64> = HashMap::new();
    let mut cols: HashMap<i64, u64> = HashMap::new();
    for k in 0..n {
        *table.entry((a[k], b[k])).or_default() += 1;
        *rows.entry(a[k]).or_default() += 1;
        *cols.entry(b[k]).or_default() += 1;
    }
    let c2 = |x: u64| (x as f64) * (x as f64 - 1.0) / 2.0;
    let index: f64 = table.values().map(|&v| c2(v)).sum();
    let sa: f64 = rows.values().map(|&v| c2(v)).sum();
    let sb: f64 = cols.values().map(|&v| c2(v)).sum();
    let expected = sa * sb / c2(n as u64);
    let max = 0.5 * (sa + sb);
    if (max - expected).abs() < 1e-12 {
        return 1.0;
    }
    (index - expected) / (max - expected)
}

/// Recovery of the planted structure (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recovery {
    /// Planted counts: gesture, prosody, joint.
    pub planted: [usize; 3],
    /// The chosen M's: gesture, prosody, joint.
    pub chosen: [usize; 3],
    /// ARI of ℓ^g over frames inside planted gestures.
    pub gesture_ari: f64,
    /// ARI of ℓ^g over all frames, idle as a class.
    pub gesture_ari_all_frames: f64,
    /// ARI of ℓ^p (100 Hz) over all frames.
    pub prosody_ari: f64,
    /// ARI of the Γgp branch labels over frames inside planted joint events.
    pub joint_ari: f64,
    /// (M, gesture ARI) for every M of the Stage I gesture sweep.
    #[serde(default)]
    pub gesture_ari_by_m: Vec<(usize, f64)>,
    /// (M, prosody ARI) for every M of the Stage I prosody sweep.
    #[serde(default)]
    pub prosody_ari_by_m: Vec<(usize, f64)>,
    pub frames: usize,
    pub stories: Vec<String>,
}

fn to_i64(v: &[usize]) -> Vec<i64> {
    v.iter().map(|&x| x as i64).collect()
}

/// Compares labels of the training stories with their planted truth. None when a story has no truth
/// folder.
pub fn recovery(
    stories: &[&StoryData],
    labels: &[StoryLabels],
    chosen: [usize; 3],
    sweep: Option<&Stage1Sweep>,
) -> Option<Result<Recovery, TruthError>> {
    let dirs: Vec<&Path> = stories
        .iter()
        .map(|s| s.truth_dir.as_deref())
        .collect::<Option<Vec<_>>>()?;
    let planted_path = dirs.first()?.parent()?.join("planted.json");
    if !planted_path.exists() {
        return None;
    }
    Some(compute(
        &planted_path,
        &dirs,
        stories,
        labels,
        chosen,
        sweep,
    ))
}

/// ARI of every swept model's Viterbi labels against the planted labels (gesture: frames inside
/// planted gestures; prosody: all 10 ms frames).
fn ari_by_m(
    stories: &[&StoryData],
    truths: &[StoryTruth],
    sweep: &StreamSweep,
    gesture: bool,
) -> Vec<(usize, f64)> {
    sweep
        .swept()
        .into_iter()
        .filter_map(|m| {
            let h = sweep.model(m)?;
            let (mut t, mut f) = (Vec::new(), Vec::new());
            for (s, truth) in stories.iter().zip(truths) {
                if gesture {
                    let d = h.decode(&s.gesture).ok()?;
                    for (k, &l) in d.labels.iter().enumerate() {
                        if let Some(&g) = truth.gesture.get(k).filter(|g| **g >= 0) {
                            t.push(g as i64);
                            f.push(l as i64);
                        }
                    }
                } else {
                    let d = h.decode(&s.prosody.frames()).ok()?;
                    let n = d.labels.len().min(truth.prosody_100hz.len());
                    t.extend(truth.prosody_100hz[..n].iter().map(|&x| x as i64));
                    f.extend(to_i64(&d.labels[..n]));
                }
            }
            Some((m, adjusted_rand_index(&t, &f)))
        })
        .collect()
}

fn compute(
    planted_path: &Path,
    dirs: &[&Path],
    stories: &[&StoryData],
    labels: &[StoryLabels],
    chosen: [usize; 3],
    sweep: Option<&Stage1Sweep>,
) -> Result<Recovery, TruthError> {
    let planted = PlantedTruth::load(planted_path)?;
    let truths: Vec<StoryTruth> = dirs
        .iter()
        .map(|d| StoryTruth::load(d))
        .collect::<Result<_, _>>()?;
    let (mut g_t, mut g_f) = (Vec::new(), Vec::new());
    let (mut ga_t, mut ga_f) = (Vec::new(), Vec::new());
    let (mut p_t, mut p_f) = (Vec::new(), Vec::new());
    let (mut j_t, mut j_f) = (Vec::new(), Vec::new());
    let mut frames = 0;
    for (truth, l) in truths.iter().zip(labels) {
        let n = truth.gesture.len().min(l.gesture.len());
        frames += n;
        for k in 0..n {
            let t = truth.gesture[k] as i64;
            ga_t.push(t);
            ga_f.push(l.gesture[k] as i64);
            if t >= 0 {
                g_t.push(t);
                g_f.push(l.gesture[k] as i64);
            }
            let j = truth.joint.get(k).copied().unwrap_or(-1) as i64;
            if j >= 0 && k < l.joint.len() {
                j_t.push(j);
                j_f.push(l.joint[k] as i64);
            }
        }
        let np = truth.prosody_100hz.len().min(l.prosody_100hz.len());
        p_t.extend(truth.prosody_100hz[..np].iter().map(|&x| x as i64));
        p_f.extend(to_i64(&l.prosody_100hz[..np]));
    }
    Ok(Recovery {
        planted: [
            planted.counts.gesture_patterns,
            planted.counts.prosody_patterns,
            planted.counts.joint_patterns,
        ],
        chosen,
        gesture_ari: adjusted_rand_index(&g_t, &g_f),
        gesture_ari_all_frames: adjusted_rand_index(&ga_t, &ga_f),
        prosody_ari: adjusted_rand_index(&p_t, &p_f),
        joint_ari: adjusted_rand_index(&j_t, &j_f),
        gesture_ari_by_m: sweep
            .map_or_else(Vec::new, |s| ari_by_m(stories, &truths, &s.gesture, true)),
        prosody_ari_by_m: sweep
            .map_or_else(Vec::new, |s| ari_by_m(stories, &truths, &s.prosody, false)),
        frames,
        stories: stories.iter().map(|s| s.id.clone()).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ari_by_hand() {
        // a = [0,0,1,1], b = [0,0,1,2]: table {(0,0):2, (1,1):1, (1,2):1} → index = 1;
        // rows 2,2 → sa = 2; cols 2,1,1 → sb = 1; C(4,2) = 6; expected = 2/6; max = 1.5.
        // ARI = (1 − 1/3) / (1.5 − 1/3) = (2/3)/(7/6) = 4/7.
        let ari = adjusted_rand_index(&[0, 0, 1, 1], &[0, 0, 1, 2]);
        assert!((ari - 4.0 / 7.0).abs() < 1e-12, "{ari}");
        // Relabelling does not matter.
        assert!((adjusted_rand_index(&[0, 0, 1, 1], &[5, 5, 3, 3]) - 1.0).abs() < 1e-12);
        // a = [0,1,0,1], b = [0,0,1,1]: index 0, sa = sb = 2, expected 4/6, max 2 → (0−2/3)/(2−2/3) = −0.5.
        let ari = adjusted_rand_index(&[0, 1, 0, 1], &[0, 0, 1, 1]);
        assert!((ari + 0.5).abs() < 1e-12, "{ari}");
    }
}
