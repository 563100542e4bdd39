//! The two rigid-motion solvers of `gesture::rigid` (Appendix eqs. 22–39 and Kabsch/Horn) on known
//! rotations over the whole Euler range, on near-degenerate point sets, and on noisy data, where the
//! oracle is optimality: no rotation near the answer (nor the true one) has a lower cost.

use headgesture::gesture::euler::{euler_from_rotation, rotation_from_euler};
use headgesture::gesture::rigid::{
    NewtonOptions, RigidError, RigidSolver, fit, kabsch, project_to_stiefel,
    rotation_angle_between, skew, stiefel_newton,
};
use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn head_cloud(n: usize, rng: &mut ChaCha8Rng) -> Vec<Vector3<f64>> {
    // Points on a face-sized ellipsoid cap, 0.6 m in front of the camera.
    (0..n)
        .map(|_| {
            let u: f64 = rng.random_range(-1.2..1.2);
            let v: f64 = rng.random_range(-1.0..1.0);
            Vector3::new(
                0.08 * u.sin() * v.cos(),
                0.11 * v.sin(),
                0.6 - 0.09 * u.cos() * v.cos(),
            )
        })
        .collect()
}

fn moved(p: &[Vector3<f64>], r: &Matrix3<f64>, t: Vector3<f64>) -> Vec<Vector3<f64>> {
    p.iter().map(|x| r * x + t).collect()
}

fn cost(p: &[Vector3<f64>], q: &[Vector3<f64>], r: &Matrix3<f64>) -> f64 {
    // f(R) of eq. 25 with the optimal translation for that R.
    let mp = p.iter().fold(Vector3::zeros(), |a, x| a + x) / p.len() as f64;
    let mq = q.iter().fold(Vector3::zeros(), |a, x| a + x) / q.len() as f64;
    p.iter()
        .zip(q)
        .map(|(a, b)| ((b - mq) - r * (a - mp)).norm_squared())
        .sum()
}

#[test]
fn exact_rotations_over_the_whole_range() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let p = head_cloud(40, &mut rng);
    let t = Vector3::new(0.01, -0.02, 0.03);
    let mut worst = [0.0f64; 2];
    let mut max_iter = 0;
    for i in -6..=6 {
        for j in -4i32..=4 {
            for k in -6..=6 {
                // θ, ψ up to ±162°, φ up to ±80°.
                let e = [i as f64 * 0.47, j as f64 * 0.35, k as f64 * 0.47];
                let r = rotation_from_euler(e);
                let q = moved(&p, &r, t);
                let a = kabsch(&p, &q).unwrap();
                let b = stiefel_newton(&p, &q, &NewtonOptions::default()).unwrap();
                worst[0] = worst[0].max(rotation_angle_between(&a.motion.rotation, &r));
                worst[1] = worst[1].max(rotation_angle_between(&b.motion.rotation, &r));
                max_iter = max_iter.max(b.iterations);
                // Euler round trip through the estimated rotation.
                if j.abs() < 4 {
                    let back = euler_from_rotation(&b.motion.rotation);
                    for d in 0..3 {
                        assert!((back[d] - e[d]).abs() < 1e-6, "{e:?} -> {back:?}");
                    }
                }
            }
        }
    }
    assert!(worst[0] < 1e-9, "Kabsch worst {:e} rad", worst[0]);
    assert!(worst[1] < 1e-9, "Stiefel-Newton worst {:e} rad", worst[1]);
    eprintln!("Stiefel-Newton: at most {max_iter} iterations over the grid");
}

#[test]
fn solvers_agree_on_noisy_data_and_are_optimal() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let noise = Normal::new(0.0, 0.002).unwrap();
    let mut max_gap = 0.0f64;
    for trial in 0..200 {
        let n = rng.random_range(6..120);
        let p = head_cloud(n, &mut rng);
        let e = [
            rng.random_range(-0.7..0.7),
            rng.random_range(-0.7..0.7),
            rng.random_range(-0.7..0.7),
        ];
        let r = rotation_from_euler(e);
        let q: Vec<_> = moved(&p, &r, Vector3::new(0.0, 0.01, -0.02))
            .into_iter()
            .map(|x| {
                x + Vector3::new(
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                )
            })
            .collect();
        let a = kabsch(&p, &q).unwrap();
        let b = stiefel_newton(&p, &q, &NewtonOptions::default()).unwrap();
        max_gap = max_gap.max(rotation_angle_between(
            &a.motion.rotation,
            &b.motion.rotation,
        ));
        let fa = cost(&p, &q, &a.motion.rotation);
        assert!(fa <= cost(&p, &q, &r) * (1.0 + 1e-12), "trial {trial}");
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            for s in [-1e-4, 1e-4] {
                let r2 = project_to_stiefel(&(Matrix3::identity() + skew(&(axis * s))))
                    * a.motion.rotation;
                assert!(cost(&p, &q, &r2) >= fa * (1.0 - 1e-12), "trial {trial}");
            }
        }
        assert!((a.rms_residual - (fa / n as f64).sqrt()).abs() < 1e-12);
    }
    assert!(max_gap < 1e-8, "solvers disagree by {max_gap:e} rad");
}

#[test]
fn coplanar_and_three_point_sets() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for _ in 0..50 {
        let plane: Vec<Vector3<f64>> = (0..12)
            .map(|_| {
                Vector3::new(
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.1..0.1),
                    0.7,
                )
            })
            .collect();
        let r = rotation_from_euler([
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        ]);
        let q = moved(&plane, &r, Vector3::zeros());
        for solver in [RigidSolver::Kabsch, RigidSolver::StiefelNewton] {
            let f = fit(solver, &plane, &q).unwrap();
            assert!(f.spread[2] < 1e-12, "coplanar");
            assert!(
                rotation_angle_between(&f.motion.rotation, &r) < 1e-9,
                "{solver:?} coplanar"
            );
            let f3 = fit(solver, &plane[..3], &q[..3]).unwrap();
            assert!(
                rotation_angle_between(&f3.motion.rotation, &r) < 1e-8,
                "{solver:?} three points"
            );
            assert!((f3.motion.rotation.determinant() - 1.0).abs() < 1e-12);
        }
    }
}

#[test]
fn nearly_collinear_sets_degrade_gracefully() {
    // Points within 1 mm of a 20 cm line: the rotation about the line is poorly determined, the rest
    // is not. Exact data still gives the exact rotation; the spread tells the caller how thin the set is.
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let dir = Vector3::new(1.0, 0.3, 0.1).normalize();
    let p: Vec<Vector3<f64>> = (0..30)
        .map(|i| {
            dir * (i as f64 * 0.007 - 0.1)
                + Vector3::new(
                    rng.random_range(-1e-3..1e-3),
                    rng.random_range(-1e-3..1e-3),
                    rng.random_range(-1e-3..1e-3),
                )
        })
        .collect();
    let r = rotation_from_euler([0.3, -0.2, 0.4]);
    let q = moved(&p, &r, Vector3::new(0.0, 0.0, 0.5));
    for solver in [RigidSolver::Kabsch, RigidSolver::StiefelNewton] {
        let f = fit(solver, &p, &q).unwrap();
        assert!(f.spread[1] < 0.02 * f.spread[0]);
        assert!(
            rotation_angle_between(&f.motion.rotation, &r) < 1e-7,
            "{solver:?}"
        );
        // With noise the direction of the line is still recovered well.
        let noise = Normal::new(0.0, 1e-4).unwrap();
        let qn: Vec<_> = q
            .iter()
            .map(|x| x + Vector3::new(noise.sample(&mut rng), noise.sample(&mut rng), 0.0))
            .collect();
        let fnz = fit(solver, &p, &qn).unwrap();
        let line_err = (fnz.motion.rotation * dir - r * dir).norm();
        assert!(
            line_err < 5e-3,
            "{solver:?} line direction error {line_err}"
        );
    }
    // Exactly collinear: a typed error, not a made-up rotation.
    let line: Vec<_> = (0..10).map(|i| dir * i as f64).collect();
    assert!(matches!(
        kabsch(&line, &line),
        Err(RigidError::Degenerate { .. })
    ));
    // Coincident points likewise.
    let same = vec![Vector3::new(1.0, 2.0, 3.0); 5];
    assert!(matches!(
        kabsch(&same, &same),
        Err(RigidError::Degenerate { .. })
    ));
}

#[test]
fn newton_converges_quadratically_from_a_poor_start() {
    // Large rotations make the eq. 27–29 guess poor; the Newton steps still reach the optimum quickly.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let p = head_cloud(50, &mut rng);
    let r = rotation_from_euler([1.2, 0.5, -1.0]);
    let q = moved(&p, &r, Vector3::zeros());
    let f = stiefel_newton(&p, &q, &NewtonOptions::default()).unwrap();
    assert!(rotation_angle_between(&f.motion.rotation, &r) < 1e-10);
    assert!(f.iterations <= 10, "{} iterations", f.iterations);
    // With a single iteration allowed the answer is not yet exact: the iteration is doing the work.
    let one = stiefel_newton(
        &p,
        &q,
        &NewtonOptions {
            max_iterations: 1,
            ..NewtonOptions::default()
        },
    )
    .unwrap();
    assert!(rotation_angle_between(&one.motion.rotation, &r) > 1e-6);
}
