//! Model-order selection (§3.1, §5.2): the suggested number of patterns M from the fitness curves α(M)
//! (eq. 14) and β(M) (eq. 15) of a sweep.
//!
//! Stage I has two rules ([`MRule`], [`suggest_stage1`]); the suggestion names both results.
//!
//! **The α-knee rule** (Stage I's default). §3.1 wants M where "α reaches a certain value" (saturates)
//! while β is high enough. The knee of α(M) is found by the L-method (Salvador & Chan, "Determining
//! the number of clusters/segments in hierarchical clustering/segmentation algorithms", ICTAI 2004),
//! without its iterative narrowing of the range: for each split c of the swept M (at least two
//! points on each side), a least-squares line is fitted to α over M_1..M_c and another over
//! M_{c+1}..M_n; the split with the smallest size-weighted RMSE,
//! (c − 1)/(n − 1)·RMSE_left + (n − c)/(n − 1)·RMSE_right, gives the knee M_c (ties: the smaller). It
//! needs five swept values and an α that is not flat, and falls back to the crossing rule otherwise.
//! It reads α only: β is the curve that EM noise moves (its value at one M differs by up to 3.4 nats
//! per frame between analysis seeds on the synthetic speaker, more than its whole range over M on
//! some seeds), and the crossing follows its dips.
//! Measured on 48 synthetic analyses (12 speakers with planted [3, 3], [4, 4] and [5, 5] patterns × 4
//! analysis seeds), the knee is within ±1 of the planted count for 46 gesture and 41 prosody sweeps,
//! the crossing for 31 and 27, and the mean adjusted Rand index of the labels at the suggested M is
//! 0.89 / 0.73 against 0.79 / 0.72. On 13 speakers not used to choose the rule (default speakers of
//! seeds 7–12, [3, 3] and [4, 4] speakers of seeds 4–6, a [3, 5] speaker; analysis seed 0), the knee
//! was within ±1 for 13 gesture and 9 prosody sweeps, the crossing for 10 and 6 (ARI 0.86 / 0.68
//! against 0.78 / 0.66). On six fully coupled speakers (`corpus synth --coupling 1`, seeds 1–6) the
//! two tie (gesture 5 of 6, prosody 4 of 6), and the crossing's gesture labels match better (ARI
//! 0.90 against 0.84; prosody 0.63 against 0.66): the knee there stops at 4 of the 5 gestures.
//!
//! **The crossing rule.** §5.2 picks M "in the vicinity where α and β curves (normalized with their
//! minimum and maximum values) intersect". Here each curve is min–max normalised over the swept range,
//! α̃ = (α − min α)/(max α − min α) and likewise β̃, and d(M) = α̃(M) − β̃(M) is examined over the swept M
//! in increasing order. α grows with M and β falls, so d starts negative and ends positive; the **first**
//! change from d < 0 to d ≥ 0 is the crossing (the first one: later re-crossings of noisy curves only add
//! patterns). The suggestion is the first swept M at or past it: the first M, after one with d < 0, at
//! which the normalised fit α̃ has caught up with the normalised separation β̃ (d(M) ≥ 0). (When d ≥ 0
//! already at the smallest swept M, that start does not count as the crossing.) For display, the crossing point
//! between swept values M_i and M_{i+1} is found by linear interpolation, M* = M_i + d_i / (d_i − d_{i+1})
//! (M* = M_i when d_i = 0).
//!
//! *Why the first M past the crossing rather than the swept M nearest to M\*:* on the synthetic speaker
//! (planted 5 gesture patterns, seeds 1–6, `corpus synth --no-video`), the gesture crossing fell at
//! M* = 3.2–4.6 while the Stage I labels match the planted patterns best at M = 5 in every seed (ARI
//! 0.92–0.98, against 0.63–0.91 at M = 4 and 0.63–0.74 at M = 3). Rounding to the nearest swept M
//! suggested 3 for two of the six seeds; the first M with α̃ ≥ β̃ suggests 4 or 5 for all six. The
//! interpolated M* sits between grid points of a noisy curve, so it is not evidence that the smaller
//! neighbour fits; d(M) ≥ 0 is evidence measured at M itself.
//!
//! **Fallbacks**, each named in [`Suggestion::rule`]:
//! - no crossing (d keeps one sign over the whole range, e.g. β never falls below α): the M of closest
//!   approach, argmin |d(M)| — the swept value nearest to where the curves would meet;
//! - fewer than two swept values, or a flat curve (max = min, nothing to normalise): the smallest swept M.
//!
//! **Stage II** (§5.2.3) adds two conditions: M_Γgp ≥ M_Λg ("all the gesture patterns need to be generated
//! for some temporal prosody label pattern") and a minimum of ε_n (Fig. 10). [`suggest_joint`] takes the
//! crossing suggestion raised to at least M_Λg, and, when ε_n is known, the M with the smallest ε_n among
//! the swept M ≥ M_Λg within ±1 of it (the paper's "near the intersection … and ε_n has a minimum").

use serde::{Deserialize, Serialize};

/// One point of a model-order sweep as the user sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// M, the number of patterns.
    pub m: usize,
    /// α(M) (eq. 14), nats per frame.
    pub alpha: f64,
    /// β(M) (eq. 15), nats per frame.
    pub beta: f64,
    /// α min–max normalised over the sweep.
    pub alpha_norm: f64,
    /// β min–max normalised over the sweep.
    pub beta_norm: f64,
    /// Forward log-likelihood of the fit, all training frames.
    pub log_likelihood: f64,
    /// Number of Viterbi segments on the training data.
    pub segments: usize,
    /// ε_n (eq. 20) of synthesis on held-out training data (Stage II only; see `stage2`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eps_n: Option<f64>,
}

/// The suggested M and how it was found.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Suggestion {
    pub m: usize,
    /// The interpolated crossing point M* of the normalised curves, when they cross.
    pub crossing: Option<f64>,
    /// Which rule produced `m` (see the module docs), in words.
    pub rule: String,
    /// Stage I: what the crossing rule suggests ([`suggest`]), whichever rule gave `m`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crossing_m: Option<usize>,
    /// Stage I: the knee of α by the L-method ([`alpha_knee`]), when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub knee_m: Option<usize>,
}

/// How Stage I suggests M (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MRule {
    /// The knee of α(M) by the L-method.
    #[default]
    #[serde(alias = "knee")]
    AlphaKnee,
    /// The first crossing of the min–max normalised α and β (§5.2), the only rule of older versions.
    Crossing,
}

impl MRule {
    /// The rule of a file saved without the field: the crossing, the only rule of older versions
    /// (the serde default of every `m_rule` field that files keep).
    pub fn of_older_files() -> Self {
        Self::Crossing
    }

    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::AlphaKnee => "alpha_knee",
            Self::Crossing => "crossing",
        }
    }

    /// Its name in the workbench.
    pub fn label(self) -> &'static str {
        match self {
            Self::AlphaKnee => "knee of α",
            Self::Crossing => "α–β crossing",
        }
    }
}

impl Suggestion {
    /// Stage I: the other rule and its M, when both rules have an answer and they differ. The rule
    /// that gave `m` is the one whose answer it is (with no knee, the crossing gave it).
    pub fn other_rule(&self) -> Option<(MRule, usize)> {
        let (k, c) = (self.knee_m?, self.crossing_m?);
        if k == c {
            None
        } else if self.m == k {
            Some((MRule::Crossing, c))
        } else {
            Some((MRule::AlphaKnee, k))
        }
    }
}

impl std::str::FromStr for MRule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "alpha_knee" | "knee" => Ok(Self::AlphaKnee),
            "crossing" => Ok(Self::Crossing),
            _ => Err(format!("{s:?}: alpha_knee or crossing")),
        }
    }
}

/// Fewest swept values for the α knee: with four, the only split with two points a side always
/// ends at the second M, whatever α is.
pub const MIN_KNEE_POINTS: usize = 5;

/// The knee of α(M) by the L-method (module docs) on points sorted by M, or `None` with fewer than
/// [`MIN_KNEE_POINTS`] points, a non-finite α or a flat one. The knee is never the first swept M nor
/// one of the last two (each line needs two points): over 2..12 it lies in 3..10.
pub fn alpha_knee(points: &[CurvePoint]) -> Option<usize> {
    let mut pts = points.to_vec();
    pts.sort_by_key(|p| p.m);
    let n = pts.len();
    let alpha: Vec<f64> = pts.iter().map(|p| p.alpha).collect();
    if n < MIN_KNEE_POINTS || alpha.iter().any(|a| !a.is_finite()) || is_flat(&alpha) {
        return None;
    }
    let xy: Vec<(f64, f64)> = pts.iter().map(|p| (p.m as f64, p.alpha)).collect();
    let w = (n - 1) as f64;
    (2..=n - 2)
        .map(|c| {
            let e =
                (c - 1) as f64 / w * line_rmse(&xy[..c]) + (n - c) as f64 / w * line_rmse(&xy[c..]);
            (c, e)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
        .map(|(c, _)| pts[c - 1].m)
}

/// Root-mean-square residual of the least-squares line through `xy` (two or more points, distinct x).
fn line_rmse(xy: &[(f64, f64)]) -> f64 {
    let n = xy.len() as f64;
    let mx = xy.iter().map(|p| p.0).sum::<f64>() / n;
    let my = xy.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let k = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (xy.iter()
        .map(|p| (p.1 - my - k * (p.0 - mx)).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Stage I's suggestion by `rule`, naming what the other rule gives.
pub fn suggest_stage1(points: &[CurvePoint], rule: MRule) -> Suggestion {
    let crossing = suggest(points);
    let knee = alpha_knee(points);
    let mut s = match (rule, knee) {
        (MRule::AlphaKnee, Some(k)) => Suggestion {
            m: k,
            crossing: crossing.crossing,
            rule: format!(
                "knee of alpha (L-method: two least-squares lines, the split with the smallest weighted \
                 RMSE ends at M = {k}); the alpha-beta crossing rule gives M = {}",
                crossing.m
            ),
            ..Suggestion::default()
        },
        (MRule::AlphaKnee, None) => Suggestion {
            rule: format!(
                "{} (no alpha knee: fewer than {MIN_KNEE_POINTS} swept values, or alpha flat or not finite)",
                crossing.rule
            ),
            ..crossing.clone()
        },
        (MRule::Crossing, _) => Suggestion {
            rule: match knee {
                Some(k) => format!("{}; the alpha knee rule gives M = {k}", crossing.rule),
                None => crossing.rule.clone(),
            },
            ..crossing.clone()
        },
    };
    s.crossing_m = Some(crossing.m);
    s.knee_m = knee;
    s
}

/// True when `hi − lo` is not a positive number (a flat curve, or NaN).
fn spread_is_flat(lo: f64, hi: f64) -> bool {
    let spread = hi - lo;
    spread.is_nan() || spread <= 0.0
}

/// The smallest and largest of `values` (NaN ignored; +∞, −∞ when there is none).
fn bounds(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        })
}

/// True when a curve has nothing to normalise: [`spread_is_flat`] of its [`bounds`].
fn is_flat(values: &[f64]) -> bool {
    let (lo, hi) = bounds(values);
    spread_is_flat(lo, hi)
}

/// Min–max normalisation of a curve; a flat curve maps to 0.5 everywhere.
pub fn min_max_normalise(values: &[f64]) -> Vec<f64> {
    let (lo, hi) = bounds(values);
    if spread_is_flat(lo, hi) {
        return vec![0.5; values.len()];
    }
    values.iter().map(|v| (v - lo) / (hi - lo)).collect()
}

/// Fills `alpha_norm` and `beta_norm` of a sweep's points.
pub fn normalise_curve(points: &mut [CurvePoint]) {
    let a = min_max_normalise(&points.iter().map(|p| p.alpha).collect::<Vec<_>>());
    let b = min_max_normalise(&points.iter().map(|p| p.beta).collect::<Vec<_>>());
    for ((p, a), b) in points.iter_mut().zip(a).zip(b) {
        p.alpha_norm = a;
        p.beta_norm = b;
    }
}

/// The crossing rule of the module docs on points sorted by M (normalised fields are recomputed here).
pub fn suggest(points: &[CurvePoint]) -> Suggestion {
    let mut pts = points.to_vec();
    pts.sort_by_key(|p| p.m);
    let Some(first) = pts.first() else {
        return Suggestion {
            m: 0,
            crossing: None,
            rule: "empty sweep".into(),
            ..Suggestion::default()
        };
    };
    let alpha: Vec<f64> = pts.iter().map(|p| p.alpha).collect();
    let beta: Vec<f64> = pts.iter().map(|p| p.beta).collect();
    if pts.len() < 2 || is_flat(&alpha) || is_flat(&beta) {
        return Suggestion {
            m: first.m,
            crossing: None,
            rule: "fewer than two swept values or a flat curve: the smallest swept M".into(),
            ..Suggestion::default()
        };
    }
    let an = min_max_normalise(&alpha);
    let bn = min_max_normalise(&beta);
    let d: Vec<f64> = an.iter().zip(&bn).map(|(a, b)| a - b).collect();
    for i in 0..d.len() - 1 {
        if (d[i] < 0.0 && d[i + 1] >= 0.0) || (d[i] == 0.0 && d[i + 1] > 0.0) {
            let (m0, m1) = (pts[i].m as f64, pts[i + 1].m as f64);
            let x = m0 + (m1 - m0) * d[i] / (d[i] - d[i + 1]);
            // The first swept M with d ≥ 0.
            let m = if d[i] >= 0.0 { pts[i].m } else { pts[i + 1].m };
            return Suggestion {
                m,
                crossing: Some(x),
                rule: format!(
                    "first crossing of the min-max normalised alpha and beta at M = {x:.2}; the first swept M past it with alpha >= beta"
                ),
                ..Suggestion::default()
            };
        }
    }
    let (k, _) = d
        .iter()
        .enumerate()
        .fold((0, f64::INFINITY), |(bk, bv), (k, v)| {
            if v.abs() < bv { (k, v.abs()) } else { (bk, bv) }
        });
    Suggestion {
        m: pts[k].m,
        crossing: None,
        rule: "the normalised curves do not cross over the swept range: M of closest approach, argmin |alpha - beta|"
            .into(),
        ..Suggestion::default()
    }
}

/// The Stage II rule (module docs): the crossing suggestion raised to ≥ `min_m`, then the smallest ε_n
/// among swept M ≥ `min_m` within ±1 of it when ε_n is known.
pub fn suggest_joint(points: &[CurvePoint], min_m: usize) -> Suggestion {
    let base = suggest(points);
    let mut pts: Vec<&CurvePoint> = points.iter().filter(|p| p.m >= min_m).collect();
    pts.sort_by_key(|p| p.m);
    if pts.is_empty() {
        let m = points.iter().map(|p| p.m).max().unwrap_or(min_m);
        return Suggestion {
            m,
            crossing: base.crossing,
            rule: format!(
                "no swept M is >= M_gesture = {min_m}: the largest swept M (extend the joint range)"
            ),
            ..Suggestion::default()
        };
    }
    let target = base.m.max(min_m);
    // Nearest swept M >= min_m to the target.
    let centre = pts
        .iter()
        .min_by_key(|p| (p.m as i64 - target as i64).abs())
        .map(|p| p.m)
        .unwrap_or(target);
    let window: Vec<&&CurvePoint> = pts
        .iter()
        .filter(|p| (p.m as i64 - centre as i64).abs() <= 1)
        .collect();
    let with_eps: Vec<(&&CurvePoint, f64)> = window
        .iter()
        .filter_map(|p| p.eps_n.filter(|e| e.is_finite()).map(|e| (*p, e)))
        .collect();
    if let Some((p, e)) = with_eps
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.m.cmp(&b.0.m)))
    {
        return Suggestion {
            m: p.m,
            crossing: base.crossing,
            rule: format!(
                "{}; raised to M >= M_gesture = {min_m} (centre {centre}); smallest eps_n = {e:.4} within +-1",
                base.rule
            ),
            ..Suggestion::default()
        };
    }
    Suggestion {
        m: centre,
        crossing: base.crossing,
        rule: format!("{}; raised to M >= M_gesture = {min_m}", base.rule),
        ..Suggestion::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(alpha: &[f64], beta: &[f64], m0: usize) -> Vec<CurvePoint> {
        alpha
            .iter()
            .zip(beta)
            .enumerate()
            .map(|(i, (&a, &b))| CurvePoint {
                m: m0 + i,
                alpha: a,
                beta: b,
                alpha_norm: 0.0,
                beta_norm: 0.0,
                log_likelihood: 0.0,
                segments: 0,
                eps_n: None,
            })
            .collect()
    }

    #[test]
    fn the_alpha_knee_by_hand() {
        // Four points have one split only (after the second), whatever alpha is: no knee. Nor for a
        // flat alpha, where every split fits exactly.
        assert_eq!(
            alpha_knee(&pts(&[0.0, 9.0, 10.0, 10.5], &[0.0; 4], 2)),
            None
        );
        assert_eq!(alpha_knee(&pts(&[1.0; 6], &[0.0; 6], 2)), None);
        // Five points, M = 2..6, alpha 0, 4, 8, 9, 10. Splits c = 2 ((2,0),(3,4) | (4,8),(5,9),(6,10))
        // and c = 3 ((2,0),(3,4),(4,8) | (5,9),(6,10)) both fit exactly: a tie goes to the smaller
        // M, so the knee is M = 3. Move the third point off the
        // right line (alpha(4) = 7): c = 2 has RMSE_right > 0, while c = 3 fits (2,0),(3,4),(4,7)
        // with residuals ±1/6, ∓1/3, ±1/6 (RMSE sqrt(1/18) = 0.2357, weight 2/4) and (5,9),(6,10)
        // exactly; c = 2: the right line through (4,7),(5,9),(6,10) has residuals −1/6, 1/3, −1/6
        // (RMSE 0.2357, weight 3/4). So c = 3 (0.118) beats c = 2 (0.177): the knee is M = 4.
        assert_eq!(
            alpha_knee(&pts(&[0.0, 4.0, 8.0, 9.0, 10.0], &[0.0; 5], 2)),
            Some(3)
        );
        assert_eq!(
            alpha_knee(&pts(&[0.0, 4.0, 7.0, 9.0, 10.0], &[0.0; 5], 2)),
            Some(4)
        );
        // A saturating curve with a clear elbow at M = 5, swept 2..12, unordered input, and a
        // small wobble on the plateau.
        let alpha = [
            -9.0, -7.0, -5.0, -3.0, -2.9, -2.85, -2.75, -2.72, -2.6, -2.58, -2.5,
        ];
        let mut p = pts(&alpha, &[0.0; 11], 2);
        p.reverse();
        assert_eq!(alpha_knee(&p), Some(5));
        // Too few points, or a non-finite alpha: none.
        assert_eq!(alpha_knee(&pts(&[0.0, 1.0, 2.0], &[0.0; 3], 2)), None);
        assert_eq!(
            alpha_knee(&pts(&[0.0, f64::NAN, 2.0, 3.0], &[0.0; 4], 2)),
            None
        );
    }

    #[test]
    fn stage_one_names_both_rules_and_falls_back_to_the_crossing() {
        // The by-hand crossing case below (crossing rule: M = 4) with an alpha whose knee is M = 3.
        let p = pts(&[0.0, 5.0, 8.0, 9.0, 10.0], &[10.0, 8.0, 4.0, 1.0, 0.0], 2);
        let knee = suggest_stage1(&p, MRule::AlphaKnee);
        let crossing = suggest_stage1(&p, MRule::Crossing);
        assert_eq!(
            (knee.m, knee.knee_m, knee.crossing_m),
            (3, Some(3), Some(4))
        );
        assert_eq!(
            (crossing.m, crossing.knee_m, crossing.crossing_m),
            (4, Some(3), Some(4))
        );
        assert!(knee.rule.contains("knee of alpha") && knee.rule.contains("gives M = 4"));
        assert!(crossing.rule.contains("first crossing") && crossing.rule.contains("gives M = 3"));
        assert_eq!(knee.crossing, crossing.crossing);
        // Each names the other rule's M; rules that agree name none.
        assert_eq!(knee.other_rule(), Some((MRule::Crossing, 4)));
        assert_eq!(crossing.other_rule(), Some((MRule::AlphaKnee, 3)));
        let agree = Suggestion {
            m: 4,
            knee_m: Some(4),
            ..crossing.clone()
        };
        assert_eq!(agree.other_rule(), None);
        // Four swept values: no knee, the crossing rule, said so, and no other rule to name.
        let few = pts(&[0.0, 8.0, 10.0, 10.5], &[10.0, 4.0, 1.0, 0.0], 2);
        let s = suggest_stage1(&few, MRule::AlphaKnee);
        assert_eq!((s.m, s.knee_m), (suggest(&few).m, None));
        assert!(s.rule.contains("no alpha knee"), "{}", s.rule);
        assert_eq!(s.other_rule(), None);
    }

    #[test]
    fn a_model_file_without_the_rule_was_made_by_the_crossing() {
        let mut v = serde_json::to_value(crate::analysis::AnalysisParams::default()).unwrap();
        assert_eq!(v["m_rule"], "alpha_knee");
        v.as_object_mut().unwrap().remove("m_rule");
        let old: crate::analysis::AnalysisParams = serde_json::from_value(v).unwrap();
        assert_eq!(old.m_rule, MRule::Crossing);
        assert_eq!("knee".parse::<MRule>(), Ok(MRule::AlphaKnee));
        assert_eq!(
            serde_json::from_str::<MRule>("\"knee\"").unwrap(),
            MRule::AlphaKnee
        );
        assert!("nearest".parse::<MRule>().is_err());
    }

    #[test]
    fn crossing_is_interpolated_by_hand() {
        // M = 2..6. alpha: 0, 5, 8, 9, 10 → 0, .5, .8, .9, 1. beta: 10, 8, 4, 1, 0 → 1, .8, .4, .1, 0.
        // d = -1, -.3, .4, .8, 1 → crossing between M=3 (d=-.3) and M=4 (d=.4): 3 + .3/.7 = 3.4286; the
        // first M with d ≥ 0 is 4.
        let p = pts(&[0.0, 5.0, 8.0, 9.0, 10.0], &[10.0, 8.0, 4.0, 1.0, 0.0], 2);
        let s = suggest(&p);
        assert_eq!(s.m, 4);
        assert!((s.crossing.unwrap() - (3.0 + 0.3 / 0.7)).abs() < 1e-12);
        // Shift beta so the crossing lands past the midpoint: beta 10, 9, 7, 1, 0 → 1, .9, .7, .1, 0;
        // d = -1, -.4, .1 → 3 + .4/.5 = 3.8 → M = 4.
        let p = pts(&[0.0, 5.0, 8.0, 9.0, 10.0], &[10.0, 9.0, 7.0, 1.0, 0.0], 2);
        let s = suggest(&p);
        assert_eq!(s.m, 4);
        assert!((s.crossing.unwrap() - 3.8).abs() < 1e-12);
        // Touching zero at a swept M: alpha 0, 5, 10 → 0, .5, 1; beta 10, 5, 0 → 1, .5, 0; d = -1, 0, 1:
        // the crossing is M = 3 itself, and so is the suggestion.
        let p = pts(&[0.0, 5.0, 10.0], &[10.0, 5.0, 0.0], 2);
        let s = suggest(&p);
        assert_eq!(s.m, 3);
        assert!((s.crossing.unwrap() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn no_crossing_falls_back_to_closest_approach() {
        // alpha falls, beta rises: alpha 10, 6, 0 → 1, .6, 0; beta 0, 5, 10 → 0, .5, 1; d = 1, .1, -1.
        // d never goes from negative to non-negative: closest approach |d| = .1 at the second M.
        let p = pts(&[10.0, 6.0, 0.0], &[0.0, 5.0, 10.0], 2);
        let s = suggest(&p);
        assert_eq!(s.m, 3);
        assert!(s.crossing.is_none());
        // A crossing just past the midpoint: alpha 0, 9, 10 → 0, .9, 1; beta 1, 0, .5 → 1, 0, .5;
        // d = -1, .9, .5 → M* = 5 + 1/1.9 = 5.526 → the first M with d ≥ 0 is 6.
        let p = pts(&[0.0, 9.0, 10.0], &[1.0, 0.0, 0.5], 5);
        let s = suggest(&p);
        assert_eq!(s.m, 6);
        assert!((s.crossing.unwrap() - (5.0 + 1.0 / 1.9)).abs() < 1e-12);
    }

    #[test]
    fn a_start_above_the_line_is_not_the_crossing() {
        // alpha 5, 0, 10 → .5, 0, 1; beta 0, 10, 2 → 0, 1, .2; d = .5, -1, .8: d ≥ 0 at M = 2 is where
        // the curves start, not where they cross; the crossing is between M = 3 and 4 (3 + 1/1.8).
        let p = pts(&[5.0, 0.0, 10.0], &[0.0, 10.0, 2.0], 2);
        let s = suggest(&p);
        assert_eq!(s.m, 4);
        assert!((s.crossing.unwrap() - (3.0 + 1.0 / 1.8)).abs() < 1e-12);
    }

    #[test]
    fn flat_or_single_point_takes_smallest_m() {
        let p = pts(&[1.0], &[2.0], 4);
        assert_eq!(suggest(&p).m, 4);
        let p = pts(&[1.0, 1.0, 1.0], &[3.0, 2.0, 1.0], 2);
        assert_eq!(suggest(&p).m, 2);
    }

    #[test]
    fn joint_rule_respects_gesture_count_and_eps_n() {
        // Crossing at M = 3 (first test), but M_gesture = 5: centre 5, window 4..6 ∩ ≥5 = {5, 6}.
        let mut p = pts(
            &[0.0, 5.0, 8.0, 9.0, 10.0, 10.5, 11.0],
            &[10.0, 8.0, 4.0, 1.0, 0.0, 0.0, 0.0],
            2,
        );
        assert_eq!(suggest_joint(&p, 5).m, 5);
        p[4].eps_n = Some(0.9); // M = 6
        p[3].eps_n = Some(0.95); // M = 5
        p[5].eps_n = Some(0.5); // M = 7: outside the window
        assert_eq!(suggest_joint(&p, 5).m, 6);
        // No swept M large enough.
        assert_eq!(suggest_joint(&p, 20).m, 8);
    }
}
