//! Random draws shared by the generators (the synthetic speaker's plan, the IOHMM's sampled paths).

use rand::Rng;

/// An index drawn in proportion to `weights` (which need not sum to 1); when rounding leaves the
/// draw past the end, the last index with a positive weight (0 when none has one).
pub fn draw_index<R: Rng + ?Sized>(rng: &mut R, weights: &[f64]) -> usize {
    let total: f64 = weights.iter().sum();
    let mut x = rng.random::<f64>() * total;
    for (i, w) in weights.iter().enumerate() {
        if x < *w {
            return i;
        }
        x -= w;
    }
    weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Shares of 100 000 draws within 4.5 standard errors of the weights' (by hand: 1/6, 2/6, 3/6);
    /// a zero weight is never drawn.
    #[test]
    fn draws_follow_the_weights() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let weights = [1.0, 0.0, 2.0, 3.0];
        let n = 100_000;
        let mut counts = [0usize; 4];
        for _ in 0..n {
            counts[draw_index(&mut rng, &weights)] += 1;
        }
        assert_eq!(counts[1], 0);
        for (c, p) in counts.iter().zip([1.0 / 6.0, 0.0, 2.0 / 6.0, 3.0 / 6.0]) {
            let got = *c as f64 / n as f64;
            let se = (p * (1.0 - p) / n as f64).sqrt();
            assert!((got - p).abs() <= 4.5 * se, "{counts:?}");
        }
    }
}
