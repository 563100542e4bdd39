//! Rigid-motion solvers of `gesture::rigid` (Appendix Stiefel–Newton vs closed-form Kabsch) on head-sized
//! point clouds with 2 mm noise, N points in the id. Run: `cargo bench --no-default-features --bench rigid`.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use headgesture::gesture::euler::rotation_from_euler;
use headgesture::gesture::rigid::{NewtonOptions, kabsch, stiefel_newton};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

fn clouds(n: usize) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let mut rng = ChaCha8Rng::seed_from_u64(n as u64);
    let noise = Normal::new(0.0, 0.002).unwrap();
    let r = rotation_from_euler([0.2, -0.3, 0.1]);
    let p: Vec<Vector3<f64>> = (0..n)
        .map(|_| {
            Vector3::new(
                rng.random_range(-0.08..0.08),
                rng.random_range(-0.1..0.1),
                rng.random_range(0.55..0.65),
            )
        })
        .collect();
    let q = p
        .iter()
        .map(|x| {
            r * x
                + Vector3::new(
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                    noise.sample(&mut rng),
                )
        })
        .collect();
    (p, q)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("rigid");
    for n in [50usize, 200, 1000] {
        let (p, q) = clouds(n);
        g.bench_with_input(BenchmarkId::new("kabsch", n), &n, |b, _| {
            b.iter(|| kabsch(&p, &q).unwrap())
        });
        g.bench_with_input(BenchmarkId::new("stiefel_newton", n), &n, |b, _| {
            b.iter(|| stiefel_newton(&p, &q, &NewtonOptions::default()).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
