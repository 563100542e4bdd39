//! The §2.2 stream end to end: utterance detection, noise fill statistics, normalisation, eq. 8,
//! determinism, and a real recording.

use std::path::Path;

use headgesture::audio::{Audio, load_wav};
use headgesture::progress::Control;
use headgesture::prosody::{
    CSV_HEADER, FILL_DELTA_STD, ProsodyError, ProsodyFeatures, ProsodyParams, delta_eq8,
    prosody_features,
};

const FS: u32 = 16_000;

/// Voiced "utterances" (harmonic complexes with a rising-falling F0 around `base_hz`) at the given
/// (start, end) seconds, over a faint seeded noise floor, `total_s` long.
fn synthetic_speech(
    total_s: f64,
    utterances: &[(f64, f64)],
    base_hz: f64,
) -> (Audio, impl Fn(f64) -> Option<f64>) {
    let n = (total_s * FS as f64) as usize;
    let mut x = vec![0.0f64; n];
    // Faint deterministic noise (LCG) so that "silence" is not digital zero.
    let mut state = 12345u64;
    for v in x.iter_mut() {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        *v = ((state >> 33) as f64 / (1u64 << 31) as f64 - 1.0) * 1e-4;
    }
    let utts = utterances.to_vec();
    let f0_of = move |t: f64| -> Option<f64> {
        utts.iter().find(|(a, b)| t >= *a && t < *b).map(|(a, b)| {
            let u = (t - a) / (b - a);
            base_hz * (1.0 + 0.3 * (std::f64::consts::PI * u).sin())
        })
    };
    let mut phase = 0.0;
    for (i, v) in x.iter_mut().enumerate() {
        let t = (i as f64 + 0.5) / FS as f64;
        if let Some(f0) = f0_of(t) {
            phase += 2.0 * std::f64::consts::PI * f0 / FS as f64;
            *v += 0.2
                * (1..=6)
                    .map(|k| (k as f64 * phase).sin() / k as f64)
                    .sum::<f64>();
        }
    }
    let audio = Audio {
        sample_rate_hz: FS,
        samples: x.into_iter().map(|v| v as f32).collect(),
    };
    (audio, f0_of)
}

fn mean_var(x: &[f64]) -> (f64, f64) {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (
        m,
        x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64,
    )
}

#[test]
fn utterances_normalisation_and_noise_fill() {
    let utts = [(1.0, 2.5), (4.0, 5.2), (8.0, 9.0)];
    let (audio, f0_of) = synthetic_speech(40.0, &utts, 140.0);
    let p = ProsodyParams::default();
    let f = prosody_features(&audio, &p, &Control::none()).unwrap();
    assert_eq!(f.len(), 4000);
    assert_eq!(f.rate_hz, 100.0);
    // One detected utterance per burst, edges within 100 ms (32 ms half-window smear + 30 ms hangover).
    assert_eq!(f.utterances.len(), 3, "{:?}", f.utterances);
    for (u, (a, b)) in f.utterances.iter().zip(utts) {
        assert!((u.start as f64 / 100.0 - a).abs() < 0.1, "{u:?} vs {a}");
        assert!((u.end as f64 / 100.0 - b).abs() < 0.1, "{u:?} vs {b}");
    }
    // Noise fill between utterances: zero mean, unit variance (3,630 frames: 4σ of the mean is 0.07).
    let idle = |x: &[f64]| -> Vec<f64> {
        (0..f.len())
            .filter(|&k| !f.active[k])
            .map(|k| x[k])
            .collect()
    };
    // The fill is unit-variance noise in the contours' own units (Hz, dB; ΔV: the spread of eq. 8 over
    // unit white noise), scaled with the rest of the stream: back in those units it is N(0, 1).
    let st = &f.stats;
    let units = [
        ("V", &f.v, st.pitch_std_hz.unwrap()),
        ("I", &f.i, st.intensity_std_db.unwrap()),
        ("dV", &f.dv, st.pitch_delta_std_hz.unwrap() / FILL_DELTA_STD),
    ];
    for (name, x, sd) in units {
        let fill: Vec<f64> = idle(x).iter().map(|e| e * sd).collect();
        let (m, var) = mean_var(&fill);
        eprintln!(
            "{name} fill: {} frames, mean {m:.4}, variance {var:.4}",
            fill.len()
        );
        assert!(fill.len() > 3500);
        assert!(
            m.abs() < 0.07 && (var - 1.0).abs() < 0.1,
            "{name}: mean {m}, var {var}"
        );
    }
    // Over the active frames, I has zero mean and unit variance; V unit variance and mean near zero.
    let busy = |x: &[f64]| -> Vec<f64> {
        (0..f.len())
            .filter(|&k| f.active[k])
            .map(|k| x[k])
            .collect()
    };
    let (mi, vi) = mean_var(&busy(&f.i));
    let (mv, vv) = mean_var(&busy(&f.v));
    assert!(
        mi.abs() < 1e-9 && (vi - 1.0).abs() < 1e-9,
        "I active: {mi} {vi}"
    );
    assert!(
        mv.abs() < 0.2 && (vv - 1.0).abs() < 1e-9,
        "V active: {mv} {vv}"
    );
    // V follows the true contour inside utterances: (f0 − mean) / std, correlation > 0.99.
    let mu = f.stats.pitch_mean_hz.unwrap();
    let sd = f.stats.pitch_std_hz.unwrap();
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for k in 0..f.len() {
        if let (true, Some(t)) = (f.active[k], f0_of(f.time_s(k))) {
            let (x, y) = (f.v[k], (t - mu) / sd);
            sxy += x * y;
            sxx += x * x;
            syy += y * y;
        }
    }
    let r = sxy / (sxx * syy).sqrt();
    assert!(r > 0.99, "V vs true contour: r = {r}");
    assert!((mu - 140.0 * 1.19).abs() < 5.0, "mean F0 {mu}");
    // Inside each utterance ΔV is eq. 8 of that utterance's V (ends clamped at its edges), scaled to
    // unit RMS over the active frames (V was scaled by its own deviation, so the ratio is one constant).
    let scale = f.stats.pitch_std_hz.unwrap() / f.stats.pitch_delta_std_hz.unwrap();
    for u in &f.utterances {
        let want = delta_eq8(&f.v[u.start..u.end]);
        for (k, w) in (u.start..u.end).zip(want) {
            assert!(
                (f.dv[k] - w * scale).abs() < 1e-9,
                "frame {k}: {} vs {}",
                f.dv[k],
                w * scale
            );
        }
    }
    let rms = (busy(&f.dv).iter().map(|d| d * d).sum::<f64>() / busy(&f.dv).len() as f64).sqrt();
    assert!((rms - 1.0).abs() < 1e-9, "dV active RMS {rms}");
    // Between utterances ΔV is its own noise, not eq. 8 over the V noise (which would make it a linear
    // function of the neighbouring V values: correlation ≈ 1 with the regression of V).
    let reg = delta_eq8(&f.v);
    let (a, b): (Vec<f64>, Vec<f64>) = (0..f.len())
        .filter(|&k| {
            !f.active[k] && k >= 2 && k + 2 < f.len() && (k - 2..=k + 2).all(|j| !f.active[j])
        })
        .map(|k| (f.dv[k], reg[k]))
        .unzip();
    let (ma, va) = mean_var(&a);
    let (mb, vb) = mean_var(&b);
    let cov = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - ma) * (y - mb))
        .sum::<f64>()
        / a.len() as f64;
    let r = cov / (va * vb).sqrt();
    assert!(
        r.abs() < 0.1,
        "fill dV correlates with eq. 8 of the V noise: r = {r}"
    );
    assert_eq!(f.frames()[1234], [f.v[1234], f.dv[1234], f.i[1234]]);
}

#[test]
fn same_seed_same_stream_other_seed_other_noise_only() {
    let (audio, _) = synthetic_speech(6.0, &[(1.0, 3.0)], 120.0);
    let p = ProsodyParams::default();
    let a = prosody_features(&audio, &p, &Control::none()).unwrap();
    let b = prosody_features(&audio, &p, &Control::none()).unwrap();
    assert_eq!(a, b);
    let c = prosody_features(
        &audio,
        &ProsodyParams {
            seed: 7,
            ..p.clone()
        },
        &Control::none(),
    )
    .unwrap();
    for k in 0..a.len() {
        if a.active[k] {
            assert_eq!(a.v[k], c.v[k]);
            assert_eq!(a.i[k], c.i[k]);
        } else {
            assert_ne!(a.v[k], c.v[k]);
        }
    }
    // Without normalisation V is in Hz and I in dB (offsets from their means).
    let raw = prosody_features(
        &audio,
        &ProsodyParams {
            normalise: false,
            ..p
        },
        &Control::none(),
    )
    .unwrap();
    let k = (0..raw.len())
        .find(|&k| raw.active[k] && raw.f0_hz[k] > 0.0)
        .unwrap();
    let sd = raw.stats.pitch_std_hz.unwrap();
    assert!((raw.v[k] / sd - a.v[k]).abs() < 1e-9);
}

#[test]
fn corpus_statistics_shift_and_scale_the_stream() {
    use headgesture::prosody::ProsodyStats;
    let (audio, _) = synthetic_speech(6.0, &[(1.0, 3.0), (3.5, 5.0)], 130.0);
    let p = ProsodyParams::default();
    let own = prosody_features(&audio, &p, &Control::none()).unwrap();
    // The file's own statistics passed back in reproduce the stream exactly.
    let same = prosody_features(
        &audio,
        &ProsodyParams {
            fixed_stats: Some(own.stats.clone()),
            ..p.clone()
        },
        &Control::none(),
    )
    .unwrap();
    assert_eq!(
        own,
        ProsodyFeatures {
            params: own.params.clone(),
            ..same.clone()
        }
    );
    // A speaker mean 10 Hz higher and twice the deviation: V' = (V·σ − 10) / (2σ) on active frames
    // (the low-pass passes constants unchanged).
    let s = own.stats.clone();
    let shifted = ProsodyStats {
        pitch_mean_hz: s.pitch_mean_hz.map(|m| m + 10.0),
        pitch_std_hz: s.pitch_std_hz.map(|d| 2.0 * d),
        ..s.clone()
    };
    let other = prosody_features(
        &audio,
        &ProsodyParams {
            fixed_stats: Some(shifted),
            ..p
        },
        &Control::none(),
    )
    .unwrap();
    let sd = s.pitch_std_hz.unwrap();
    for k in (0..own.len()).filter(|&k| own.active[k]) {
        let want = (own.v[k] * sd - 10.0) / (2.0 * sd);
        assert!(
            (other.v[k] - want).abs() < 1e-6,
            "frame {k}: {} vs {want}",
            other.v[k]
        );
        assert_eq!(other.i[k], own.i[k]);
    }
    // Pooling one file's features gives back its own statistics.
    let pooled = ProsodyStats::pooled(std::slice::from_ref(&own));
    assert!((pooled.pitch_mean_hz.unwrap() - s.pitch_mean_hz.unwrap()).abs() < 1e-9);
    assert!((pooled.intensity_std_db.unwrap() - s.intensity_std_db.unwrap()).abs() < 1e-9);
    assert!((pooled.pitch_delta_std_hz.unwrap() - s.pitch_delta_std_hz.unwrap()).abs() < 1e-9);
    // Pooling two files with different means widens the deviation.
    let (audio2, _) = synthetic_speech(6.0, &[(1.0, 3.0)], 200.0);
    let two = prosody_features(&audio2, &ProsodyParams::default(), &Control::none()).unwrap();
    let both = ProsodyStats::pooled(&[own.clone(), two.clone()]);
    let (m1, m2) = (s.pitch_mean_hz.unwrap(), two.stats.pitch_mean_hz.unwrap());
    let mb = both.pitch_mean_hz.unwrap();
    assert!(mb > m1.min(m2) && mb < m1.max(m2));
    assert!(
        both.pitch_std_hz.unwrap() > s.pitch_std_hz.unwrap().max(two.stats.pitch_std_hz.unwrap())
    );
}

#[test]
fn silence_and_short_files() {
    // All silence: nothing active, the whole stream is noise.
    let silent = Audio {
        sample_rate_hz: FS,
        samples: vec![0.0; FS as usize * 2],
    };
    let f = prosody_features(&silent, &ProsodyParams::default(), &Control::none()).unwrap();
    assert!(f.utterances.is_empty() && f.active_fraction() == 0.0);
    assert_eq!(f.stats.pitch_mean_hz, None);
    assert!(f.v.iter().all(|v| v.is_finite()));
    // Shorter than one pitch window: a clear error.
    let short = Audio {
        sample_rate_hz: FS,
        samples: vec![0.1; 300],
    };
    let e = prosody_features(&short, &ProsodyParams::default(), &Control::none()).unwrap_err();
    assert!(matches!(e, ProsodyError::Pitch(_)), "{e}");
    assert!(
        e.to_string()
            .contains("shorter than one pitch analysis window"),
        "{e}"
    );
}

#[test]
fn real_recording_and_csv() {
    let wav = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/praat_reference/arctic_a0007.wav");
    if !wav.is_file() {
        eprintln!("SKIP: {} is absent", wav.display());
        return;
    }
    let audio = load_wav(&wav).unwrap();
    let f = prosody_features(&audio, &ProsodyParams::default(), &Control::none()).unwrap();
    eprintln!(
        "arctic_a0007: {} frames, {} utterances {:?}, active {:.1} %, voiced {:.1} %, stats {:?}",
        f.len(),
        f.utterances.len(),
        f.utterances,
        100.0 * f.active_fraction(),
        100.0 * f.voiced_fraction(),
        f.stats
    );
    // A single read sentence with leading and trailing silence.
    assert!(!f.utterances.is_empty() && f.utterances.len() <= 3);
    assert!(f.active_fraction() > 0.5 && f.active_fraction() < 0.98);
    // Nearly every voiced frame lies inside an utterance.
    let voiced = (0..f.len()).filter(|&k| f.f0_hz[k] > 0.0).count();
    let voiced_active = (0..f.len())
        .filter(|&k| f.f0_hz[k] > 0.0 && f.active[k])
        .count();
    assert!(voiced_active as f64 > 0.95 * voiced as f64);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.csv");
    f.write_csv(&out).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().contains("rate_hz=100"));
    assert_eq!(lines.next().unwrap(), CSV_HEADER);
    assert_eq!(lines.count(), f.len());
}
