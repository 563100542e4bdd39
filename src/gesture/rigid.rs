//! Rigid motion between two 3-D point sets: W_k = R·W_kr + t (§2.1 eq. 2), estimated two ways.
//!
//! * [`stiefel_newton`]: the paper's Appendix — the constrained (modified) Newton method on the Stiefel
//!   manifold {R : RᵀR = I} minimising f(R) = ‖W'_k − R·W'_kr‖²_F (eqs. 22–26, 30–39), started from the
//!   small-rotation linear least-squares guess of eqs. 27–29 projected onto the manifold (eq. 39).
//! * [`kabsch`]: the closed-form SVD solution of the same problem (Kabsch 1976 / Horn 1987), with the
//!   determinant correction that keeps R a proper rotation.
//!
//! Both minimise the same cost, so on any non-degenerate point set they return the same R (the tests check
//! it). The tracker uses [`RigidSolver::Kabsch`] by default: it is the global minimiser in one SVD, has no
//! iteration count or tolerance, and cannot stop at a saddle of f on SO(3); the Newton method reaches the
//! same minimum (to ~1e-12) in 2–4 iterations from the eq. 27–29 guess but costs more (see
//! `benches/rigid.rs`).
//!
//! Departures from the printed equations (the first three look like typos):
//! * eq. 23 prints t = m_k − m_kr; eq. 2 with the centroids gives t = m_k − R·m_kr (they agree only when R
//!   fixes m_kr). We return the latter.
//! * eq. 29's K_n prints its last row as [−X, Y, 0]; the small-rotation model S·w = u × w = −\[w\]×·u gives
//!   K_n = [[0, Z, −Y], [−Z, 0, X], [Y, −X, 0]], which is what [`initial_guess`] uses.
//! * eq. 36 prints K^T H K α = K^T vec(D); setting the derivative of eq. 32 to zero gives the minus sign,
//!   K^T H K α = −K^T vec(D) (with the plus sign the step goes uphill and step 6 aborts at once).
//!
//! * Step 6 aborts when the Newton step does not decrease f. That happens only far from the minimum (more
//!   than about 120° from the eq. 27–29 guess, where the reduced Hessian is indefinite); there we take a
//!   backtracking steepest-descent step instead, as Manton's modified Newton method does, and resume
//!   Newton steps once they decrease f. Inside the tracker's range the printed algorithm runs unchanged.
//!
//! The projection π of eq. 39 (U·Vᵀ of the SVD) stays inside SO(3) along the whole iteration: det(I + S) and
//! det(R(I + A)) are positive for skew S and A, so no reflection can appear.
//!
//! Units: whatever the points are in (metres from the tracker); angles in radians.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// A rigid motion p ↦ R·p + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidMotion {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl RigidMotion {
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// R·p + t.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// The motion `self ∘ first` (first `first`, then `self`).
    pub fn after(&self, first: &RigidMotion) -> RigidMotion {
        RigidMotion {
            rotation: self.rotation * first.rotation,
            translation: self.rotation * first.translation + self.translation,
        }
    }
}

/// Which solver estimates the rotation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RigidSolver {
    /// Closed-form SVD (Kabsch/Horn): the default.
    #[default]
    Kabsch,
    /// The Appendix's constrained Newton method on the Stiefel manifold.
    StiefelNewton,
}

/// Stopping rules of the Newton iteration (Appendix step 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonOptions {
    /// Stop when the tangent-space gradient norm √tr(DᵀD − RᵀDRᵀD) falls below
    /// `relative_tolerance · tr(W'_kr W'_krᵀ)` (so the rule does not depend on the point units).
    pub relative_tolerance: f64,
    pub max_iterations: usize,
}

impl Default for NewtonOptions {
    fn default() -> Self {
        Self {
            relative_tolerance: 1e-12,
            max_iterations: 50,
        }
    }
}

/// The result of a rigid fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidFit {
    pub motion: RigidMotion,
    /// √(f(R)/N): root-mean-square distance between R·w_kr + t and w_k.
    pub rms_residual: f64,
    /// Newton iterations taken (0 for the closed form).
    pub iterations: usize,
    /// RMS extent of the centred reference cloud along its three principal axes, largest first. The
    /// second tells how far from collinear the set is, the third how far from coplanar.
    pub spread: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RigidError {
    #[error("rigid fit needs at least 3 point pairs, got {got}")]
    TooFewPoints { got: usize },
    #[error("rigid fit: {reference} reference points but {current} current points")]
    LengthMismatch { reference: usize, current: usize },
    #[error("rigid fit: point {index} is not finite")]
    NotFinite { index: usize },
    #[error(
        "rigid fit: the reference points are (nearly) collinear or coincident (spread {spread:?}); the rotation about their line is undetermined — use points that span a plane"
    )]
    Degenerate { spread: [f64; 3] },
}

/// Sufficient statistics of the centred clouds: everything both solvers need.
struct Centred {
    n: usize,
    m_ref: Vector3<f64>,
    m_cur: Vector3<f64>,
    /// C = W'_kr W'_krᵀ.
    c: Matrix3<f64>,
    /// M = W'_k W'_krᵀ.
    m: Matrix3<f64>,
    spread: [f64; 3],
    /// The centred reference points (for eq. 29).
    ref_centred: Vec<Vector3<f64>>,
    cur_centred: Vec<Vector3<f64>>,
}

/// Mean of the columns (eq. 22).
pub fn centroid(points: &[Vector3<f64>]) -> Vector3<f64> {
    if points.is_empty() {
        return Vector3::zeros();
    }
    points.iter().fold(Vector3::zeros(), |a, p| a + p) / points.len() as f64
}

fn centre(reference: &[Vector3<f64>], current: &[Vector3<f64>]) -> Result<Centred, RigidError> {
    if reference.len() != current.len() {
        return Err(RigidError::LengthMismatch {
            reference: reference.len(),
            current: current.len(),
        });
    }
    let n = reference.len();
    if n < 3 {
        return Err(RigidError::TooFewPoints { got: n });
    }
    for (i, (a, b)) in reference.iter().zip(current).enumerate() {
        if !(a.iter().all(|v| v.is_finite()) && b.iter().all(|v| v.is_finite())) {
            return Err(RigidError::NotFinite { index: i });
        }
    }
    let m_ref = centroid(reference);
    let m_cur = centroid(current);
    // Eq. 24.
    let ref_centred: Vec<_> = reference.iter().map(|p| p - m_ref).collect();
    let cur_centred: Vec<_> = current.iter().map(|p| p - m_cur).collect();
    let mut c = Matrix3::zeros();
    let mut m = Matrix3::zeros();
    for (r, k) in ref_centred.iter().zip(&cur_centred) {
        c += r * r.transpose();
        m += k * r.transpose();
    }
    let mut ev: Vec<f64> = c
        .symmetric_eigenvalues()
        .iter()
        .map(|&l| (l.max(0.0) / n as f64).sqrt())
        .collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    let spread = [ev[0], ev[1], ev[2]];
    if spread[0].is_nan() || spread[0] <= 0.0 || spread[1] <= 1e-6 * spread[0] {
        return Err(RigidError::Degenerate { spread });
    }
    Ok(Centred {
        n,
        m_ref,
        m_cur,
        c,
        m,
        spread,
        ref_centred,
        cur_centred,
    })
}

impl Centred {
    /// f(R) = ‖W'_k − R W'_kr‖²_F (eq. 25), summed over the residuals (the 3×3 statistics would lose
    /// the last digits to cancellation, which matters for the step-6 test near the optimum).
    fn cost(&self, r: &Matrix3<f64>) -> f64 {
        self.ref_centred
            .iter()
            .zip(&self.cur_centred)
            .map(|(w, k)| (k - r * w).norm_squared())
            .sum()
    }

    fn finish(&self, r: Matrix3<f64>, iterations: usize) -> RigidFit {
        RigidFit {
            motion: RigidMotion {
                rotation: r,
                translation: self.m_cur - r * self.m_ref,
            },
            rms_residual: (self.cost(&r) / self.n as f64).sqrt(),
            iterations,
            spread: self.spread,
        }
    }
}

/// The nearest orthogonal matrix to `m` in the Frobenius norm: π(M) = U·Vᵀ for M = UΣVᵀ (eqs. 38–39).
pub fn project_to_stiefel(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => u * v_t,
        _ => Matrix3::identity(),
    }
}

/// The skew matrix \[u\]× with \[u\]×·w = u × w (the S of eq. 27).
pub fn skew(u: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -u.z, u.y, u.z, 0.0, -u.x, -u.y, u.x, 0.0)
}

/// The initial guess of eqs. 27–29: solve vec(W'_k − W'_kr) = K·u in least squares for the small-rotation
/// parameters u, then project I + \[u\]× onto the manifold. Inputs are the centred clouds (same length).
pub fn initial_guess(ref_centred: &[Vector3<f64>], cur_centred: &[Vector3<f64>]) -> Matrix3<f64> {
    // Normal equations KᵀK u = Kᵀ b, accumulated block by block (K_n = −[w_n]×).
    let mut ktk = Matrix3::zeros();
    let mut ktb = Vector3::zeros();
    for (w, k) in ref_centred.iter().zip(cur_centred) {
        let kn = -skew(w);
        ktk += kn.transpose() * kn;
        ktb += kn.transpose() * (k - w);
    }
    let u = ktk
        .try_inverse()
        .map(|inv| inv * ktb)
        .unwrap_or_else(Vector3::zeros);
    project_to_stiefel(&(Matrix3::identity() + skew(&u)))
}

/// Closed-form least-squares rotation and translation (Kabsch/Horn) mapping `reference` onto `current`.
pub fn kabsch(
    reference: &[Vector3<f64>],
    current: &[Vector3<f64>],
) -> Result<RigidFit, RigidError> {
    let s = centre(reference, current)?;
    Ok(s.finish(kabsch_rotation(&s.m), 0))
}

/// argmax_R tr(Rᵀ M) over SO(3).
fn kabsch_rotation(m: &Matrix3<f64>) -> Matrix3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Matrix3::identity();
    };
    let d = (u * v_t).determinant().signum();
    u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t
}

/// vec(·): stack the columns.
fn vec9(m: &Matrix3<f64>) -> SVector<f64, 9> {
    SVector::<f64, 9>::from_column_slice(m.as_slice())
}

/// Kronecker product A ⊗ I₃ for 3×3 A.
fn kron_i3(a: &Matrix3<f64>) -> SMatrix<f64, 9, 9> {
    let mut out = SMatrix::<f64, 9, 9>::zeros();
    for i in 0..3 {
        for j in 0..3 {
            for d in 0..3 {
                out[(3 * i + d, 3 * j + d)] = a[(i, j)];
            }
        }
    }
    out
}

/// The Appendix's constrained Newton method on the Stiefel manifold, started from eqs. 27–29.
pub fn stiefel_newton(
    reference: &[Vector3<f64>],
    current: &[Vector3<f64>],
    options: &NewtonOptions,
) -> Result<RigidFit, RigidError> {
    let s = centre(reference, current)?;
    // Step 1: initial R on the manifold.
    let mut r = initial_guess(&s.ref_centred, &s.cur_centred);
    let basis = [
        skew(&Vector3::x()),
        skew(&Vector3::y()),
        skew(&Vector3::z()),
    ];
    let h_r = kron_i3(&s.c) * 2.0; // eq. 31 (C is symmetric)
    let tol = options.relative_tolerance * s.c.trace();
    let mut f_r = s.cost(&r);
    let mut iterations = 0;
    while iterations < options.max_iterations {
        // Step 2: D_R = −2 E W'_krᵀ = −2 (M − R C) (eq. 30).
        let d = (s.m - r * s.c) * -2.0;
        // Step 3: the tangent gradient norm.
        let g2 = (d.transpose() * d - r.transpose() * d * r.transpose() * d).trace();
        if g2.max(0.0).sqrt() < tol {
            break;
        }
        // Step 4: the Newton step in the tangent space Z = R·Σ αᵢAᵢ (eqs. 32–37).
        let sym = r.transpose() * d + d.transpose() * r;
        let h = h_r - kron_i3(&sym.transpose()) * 0.5; // eq. 33
        let mut k = SMatrix::<f64, 9, 3>::zeros(); // eq. 37: K = (I ⊗ R)[vec A₁ vec A₂ vec A₃]
        for (i, a) in basis.iter().enumerate() {
            k.set_column(i, &vec9(&(r * a)));
        }
        let lhs = k.transpose() * h * k;
        let grad = k.transpose() * vec9(&d);
        iterations += 1;
        // The Newton step, when the reduced Hessian is positive definite (near the minimum).
        let newton = lhs.cholesky().map(|ch| ch.solve(&-grad));
        let mut accepted = None;
        if let Some(alpha) = newton {
            // Step 5: back onto the manifold.
            let r_next = project_to_stiefel(&(r + tangent(&r, &basis, &alpha)));
            let f_next = s.cost(&r_next);
            // Step 6: the step must decrease f.
            if f_next < f_r {
                accepted = Some((r_next, f_next));
            }
        }
        if accepted.is_none() {
            // Far from the minimum (rotations beyond ~120° from the eq. 27–29 guess) the Newton step
            // fails; Manton's method then takes a descent step. Steepest descent with backtracking,
            // starting at a 0.5 rad rotation.
            let g_norm = grad.norm();
            if g_norm > 0.0 {
                let mut step = 0.5 / g_norm;
                for _ in 0..40 {
                    let r_next = project_to_stiefel(&(r + tangent(&r, &basis, &(-grad * step))));
                    let f_next = s.cost(&r_next);
                    if f_next < f_r {
                        accepted = Some((r_next, f_next));
                        break;
                    }
                    step *= 0.5;
                }
            }
        }
        // Step 6: no decrease — stop here. Step 7: otherwise continue from R'.
        let Some((r_next, f_next)) = accepted else {
            break;
        };
        r = r_next;
        f_r = f_next;
    }
    Ok(s.finish(r, iterations))
}

/// Z = R·Σ αᵢAᵢ, a tangent vector at R.
fn tangent(r: &Matrix3<f64>, basis: &[Matrix3<f64>; 3], alpha: &Vector3<f64>) -> Matrix3<f64> {
    (0..3).fold(Matrix3::zeros(), |acc, i| acc + r * basis[i] * alpha[i])
}

/// Fits with the chosen solver.
pub fn fit(
    solver: RigidSolver,
    reference: &[Vector3<f64>],
    current: &[Vector3<f64>],
) -> Result<RigidFit, RigidError> {
    match solver {
        RigidSolver::Kabsch => kabsch(reference, current),
        RigidSolver::StiefelNewton => stiefel_newton(reference, current, &NewtonOptions::default()),
    }
}

/// Outlier rejection around the least-squares fit (not in the paper, which relies on the ellipse and
/// disparity validation): refit on the points whose residual is at most `max(k·median, floor)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimOptions {
    /// Residual threshold as a multiple of the median residual.
    pub median_factor: f64,
    /// Residuals below this (point units) are always kept.
    pub floor: f64,
    /// Refit rounds.
    pub rounds: usize,
}

impl Default for TrimOptions {
    fn default() -> Self {
        Self {
            median_factor: 3.0,
            floor: 0.002,
            rounds: 2,
        }
    }
}

/// [`fit`] followed by `rounds` of outlier trimming; returns the fit and which pairs were kept.
pub fn fit_trimmed(
    solver: RigidSolver,
    reference: &[Vector3<f64>],
    current: &[Vector3<f64>],
    trim: &TrimOptions,
) -> Result<(RigidFit, Vec<bool>), RigidError> {
    let mut keep = vec![true; reference.len()];
    let mut best = fit(solver, reference, current)?;
    for _ in 0..trim.rounds {
        let res: Vec<f64> = reference
            .iter()
            .zip(current)
            .map(|(a, b)| (best.motion.apply(a) - b).norm())
            .collect();
        let mut sorted = res.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let median = sorted[sorted.len() / 2];
        let thr = (trim.median_factor * median).max(trim.floor);
        let next: Vec<bool> = res.iter().map(|&r| r <= thr).collect();
        if next == keep {
            break;
        }
        let (r2, c2): (Vec<_>, Vec<_>) = reference
            .iter()
            .zip(current)
            .zip(&next)
            .filter(|(_, k)| **k)
            .map(|((a, b), _)| (*a, *b))
            .unzip();
        match fit(solver, &r2, &c2) {
            Ok(f) => {
                best = f;
                keep = next;
            }
            Err(_) => break,
        }
    }
    Ok((best, keep))
}

/// Geodesic angle between two rotations, radians.
pub fn rotation_angle_between(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    // atan2 of the skew and symmetric parts: accurate for tiny angles too (acos is not).
    let m = a.transpose() * b;
    let s = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
    .norm()
        / 2.0;
    let c = (m.trace() - 1.0) / 2.0;
    s.atan2(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gesture::euler::rotation_from_euler;

    fn cloud() -> Vec<Vector3<f64>> {
        (0..20)
            .map(|i| {
                let a = i as f64;
                Vector3::new(
                    (a * 0.7).sin(),
                    (a * 1.3).cos(),
                    (a * 0.37).sin() * 0.5 + 2.0,
                )
            })
            .collect()
    }

    #[test]
    fn projection_is_orthogonal_and_nearest() {
        let m = Matrix3::new(1.1, 0.2, 0.0, -0.1, 0.9, 0.3, 0.05, -0.2, 1.2);
        let q = project_to_stiefel(&m);
        assert!((q.transpose() * q - Matrix3::identity()).norm() < 1e-12);
        // Nearest: no small rotation of q is closer to m.
        let d0 = (m - q).norm();
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            for s in [-1e-3, 1e-3] {
                let q2 = q * project_to_stiefel(&(Matrix3::identity() + skew(&(axis * s))));
                assert!((m - q2).norm() >= d0 - 1e-12);
            }
        }
    }

    #[test]
    fn initial_guess_is_close_for_small_rotations() {
        let p = cloud();
        let r = rotation_from_euler([0.02, -0.03, 0.01]);
        let c = centroid(&p);
        let rc: Vec<_> = p.iter().map(|x| x - c).collect();
        let kc: Vec<_> = rc.iter().map(|x| r * x).collect();
        let g = initial_guess(&rc, &kc);
        assert!(rotation_angle_between(&g, &r) < 1e-3);
    }

    #[test]
    fn translation_satisfies_eq_2() {
        let p = cloud();
        let r = rotation_from_euler([0.3, 0.2, -0.1]);
        let t = Vector3::new(0.1, -0.2, 0.05);
        let q: Vec<_> = p.iter().map(|x| r * x + t).collect();
        for solver in [RigidSolver::Kabsch, RigidSolver::StiefelNewton] {
            let f = fit(solver, &p, &q).unwrap();
            assert!((f.motion.translation - t).norm() < 1e-9, "{solver:?}");
            assert!(f.rms_residual < 1e-9);
        }
    }

    #[test]
    fn errors_are_typed() {
        let p = cloud();
        assert_eq!(
            kabsch(&p[..2], &p[..2]).unwrap_err(),
            RigidError::TooFewPoints { got: 2 }
        );
        assert!(matches!(
            kabsch(&p[..4], &p[..5]),
            Err(RigidError::LengthMismatch { .. })
        ));
        let mut bad = p.clone();
        bad[3].y = f64::NAN;
        assert_eq!(
            kabsch(&bad, &p).unwrap_err(),
            RigidError::NotFinite { index: 3 }
        );
        let line: Vec<_> = (0..6).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        assert!(matches!(
            stiefel_newton(&line, &line, &NewtonOptions::default()),
            Err(RigidError::Degenerate { .. })
        ));
    }

    #[test]
    fn trimming_removes_gross_outliers() {
        let p = cloud();
        let r = rotation_from_euler([0.1, 0.2, 0.3]);
        let mut q: Vec<_> = p.iter().map(|x| r * x).collect();
        q[4] += Vector3::new(0.5, 0.0, 0.0);
        q[11] += Vector3::new(0.0, -0.4, 0.2);
        let plain = kabsch(&p, &q).unwrap();
        let (trimmed, keep) = fit_trimmed(
            RigidSolver::Kabsch,
            &p,
            &q,
            &TrimOptions {
                floor: 1e-6,
                ..TrimOptions::default()
            },
        )
        .unwrap();
        assert!(!keep[4] && !keep[11] && keep.iter().filter(|k| **k).count() == 18);
        assert!(rotation_angle_between(&plain.motion.rotation, &r) > 1e-2);
        assert!(rotation_angle_between(&trimmed.motion.rotation, &r) < 1e-9);
    }
}
