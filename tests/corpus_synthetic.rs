//! The synthetic speaker, measured from its outputs: the planted F0 recovered from the audio by an
//! independent estimator, prosody shapes on the measured F0, gesture axes and signs, the asynchrony measured
//! from the signals, determinism, physically consistent stereo, skin-coloured head on a non-skin background,
//! and videos that decode to the rendered frames.
//! The project's own Praat-grade tracker (`signal::pitch`) is scored against the planted F0 too.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use headgesture::audio::load_wav;
use headgesture::corpus::manifest::{CheckOptions, Motion, check_manifest};
use headgesture::corpus::synthetic::{
    self, PlantedTruth, Scratch, StoryTruth, SynthError, SynthParams, VoiceKind,
};
use headgesture::gesture::euler::rotation_from_euler;
use headgesture::progress::Control;

fn params(stories: usize, seconds: f64, video: bool) -> SynthParams {
    SynthParams {
        stories,
        story_seconds: seconds,
        size: [160, 120],
        video,
        ..SynthParams::default()
    }
}

/// Brute-force normalised cross-correlation pitch estimate at sample `centre` (25 ms segment), the
/// smallest lag within 90 % of the best correlation, refined by a parabola. `None` when the best
/// correlation is below `min_r`.
fn nccf_f0(x: &[f32], fs: f64, centre: usize, fmin: f64, fmax: f64, min_r: f64) -> Option<f64> {
    let len = (0.025 * fs) as usize;
    let (tmin, tmax) = ((fs / fmax).floor() as usize, (fs / fmin).ceil() as usize);
    let start = centre.checked_sub(len / 2)?;
    if start + len + tmax + 1 >= x.len() {
        return None;
    }
    let seg = &x[start..start + len];
    let e0: f64 = seg.iter().map(|v| (*v as f64).powi(2)).sum();
    if e0 <= 1e-12 {
        return None;
    }
    let r: Vec<f64> = (tmin..=tmax + 1)
        .map(|t| {
            let other = &x[start + t..start + t + len];
            let (mut c, mut e1) = (0.0, 0.0);
            for (a, b) in seg.iter().zip(other) {
                c += *a as f64 * *b as f64;
                e1 += (*b as f64).powi(2);
            }
            c / (e0 * e1).sqrt().max(1e-12)
        })
        .collect();
    let best = r[..r.len() - 1].iter().cloned().fold(f64::MIN, f64::max);
    if best < min_r {
        return None;
    }
    let mut i = (1..r.len() - 1)
        .find(|&i| r[i] >= 0.9 * best && r[i] >= r[i - 1] && r[i] >= r[i + 1])
        .unwrap_or(0);
    if i == 0 {
        i = r[..r.len() - 1]
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(k, _)| k)?;
    }
    let mut tau = (tmin + i) as f64;
    if i > 0 && i + 1 < r.len() {
        let (a, b, c) = (r[i - 1], r[i], r[i + 1]);
        let den = a - 2.0 * b + c;
        if den.abs() > 1e-12 {
            tau += 0.5 * (a - c) / den;
        }
    }
    Some(fs / tau)
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

struct Story {
    audio: Vec<f32>,
    fs: f64,
    truth: StoryTruth,
    events: serde_json::Value,
}

fn load_story(dir: &Path, id: &str) -> Story {
    let a = load_wav(&dir.join(id).join("audio.wav")).unwrap();
    let truth = dir.join("truth").join(id);
    Story {
        fs: a.sample_rate_hz as f64,
        audio: a.samples,
        truth: StoryTruth::load(&truth).unwrap(),
        events: read_json(&truth.join("events.json")),
    }
}

fn synth(dir: &Path, p: &SynthParams) -> synthetic::SynthReport {
    synthetic::synthesize(dir, p, Control::none()).unwrap()
}

/// The project's pitch tracker (Praat's "To Pitch (ac)") recovers the planted F0: gross pitch error and
/// voicing decision error against the planted contour, frames scored at the nearest 10 ms truth frame and
/// voicing transitions (±3 frames) left out, as the Keele scoring leaves out uncertain frames.
#[test]
fn pitch_tracker_recovers_the_planted_f0() {
    use headgesture::signal::pitch::{PitchParams, to_pitch_ac};
    for (voice, seed) in [(VoiceKind::Male, 3), (VoiceKind::Female, 4)] {
        let dir = tempfile::tempdir().unwrap();
        let p = SynthParams {
            voice,
            seed,
            ..params(1, 30.0, false)
        };
        synth(dir.path(), &p);
        let s = load_story(dir.path(), "story1");
        let audio = headgesture::audio::Audio {
            sample_rate_hz: s.fs as u32,
            samples: s.audio.clone(),
        };
        let track = to_pitch_ac(
            &audio,
            &PitchParams::with_range(60.0, 420.0),
            &Control::none(),
        )
        .unwrap();
        let truth = &s.truth.f0_hz;
        let (mut both, mut gross, mut scored, mut wrong_voicing) = (0usize, 0usize, 0usize, 0usize);
        for (i, &f) in track.f0_hz.iter().enumerate() {
            let k = (track.time_s(i) / 0.01).round() as usize;
            if k < 3 || k + 3 >= truth.len() {
                continue;
            }
            let stable = (k - 3..=k + 3).all(|j| (truth[j] > 0.0) == (truth[k] > 0.0));
            if !stable {
                continue;
            }
            scored += 1;
            if (f > 0.0) != (truth[k] > 0.0) {
                wrong_voicing += 1;
            }
            if f > 0.0 && truth[k] > 0.0 {
                both += 1;
                if (f - truth[k]).abs() > 0.2 * truth[k] {
                    gross += 1;
                }
            }
        }
        let gpe = gross as f64 / both as f64;
        let vde = wrong_voicing as f64 / scored as f64;
        eprintln!(
            "{voice:?}: signal::pitch on the synthetic voice: GPE {:.2}% over {both} frames, VDE {:.2}% over {scored}",
            100.0 * gpe,
            100.0 * vde
        );
        assert!(both > 500, "too few frames voiced in both: {both}");
        assert!(gpe < 0.02, "gross pitch error {gpe}");
        assert!(vde < 0.08, "voicing decision error {vde}");
    }
}

/// The planted F0 (per 10 ms) is what an independent autocorrelation estimator measures on the WAV.
#[test]
fn planted_f0_is_measurable_on_the_audio() {
    for (voice, seed) in [(VoiceKind::Male, 1), (VoiceKind::Female, 2)] {
        let dir = tempfile::tempdir().unwrap();
        let p = SynthParams {
            voice,
            seed,
            ..params(1, 30.0, false)
        };
        synth(dir.path(), &p);
        let s = load_story(dir.path(), "story1");
        let (mut n, mut gross, mut rel) = (0usize, 0usize, Vec::new());
        let (mut quiet, mut quiet_n) = (0usize, 0usize);
        for k in 5..s.truth.f0_hz.len() - 5 {
            let centre = (k as f64 * 0.01 * s.fs) as usize;
            let interior_voiced = (k - 3..=k + 3).all(|j| s.truth.f0_hz[j] > 0.0);
            let interior_silent = (k - 5..=k + 5).all(|j| s.truth.f0_hz[j] == 0.0);
            if interior_voiced {
                n += 1;
                match nccf_f0(&s.audio, s.fs, centre, 60.0, 420.0, 0.3) {
                    Some(f) => {
                        let e = (f - s.truth.f0_hz[k]).abs() / s.truth.f0_hz[k];
                        if e > 0.2 {
                            gross += 1;
                        }
                        rel.push(e);
                    }
                    None => gross += 1,
                }
            } else if interior_silent && centre > 200 && centre + 200 < s.audio.len() {
                quiet_n += 1;
                let seg = &s.audio[centre - 160..centre + 160];
                let rms = (seg.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / 320.0).sqrt();
                if rms < 3e-3 {
                    quiet += 1;
                }
            }
        }
        rel.sort_by(|a, b| a.total_cmp(b));
        let median = rel[rel.len() / 2];
        let gross_rate = gross as f64 / n as f64;
        eprintln!(
            "{voice:?}: {n} voiced frames, gross error {:.2}%, median relative error {:.3}%, \
             {quiet}/{quiet_n} pause frames quiet",
            100.0 * gross_rate,
            100.0 * median
        );
        assert!(n > 500, "too few voiced frames: {n}");
        assert!(gross_rate < 0.02, "gross pitch error {gross_rate}");
        assert!(median < 0.01, "median relative error {median}");
        assert!(quiet as f64 > 0.99 * quiet_n as f64, "pauses are silent");
    }
}

/// Each voiced prosody pattern has its planted F0 shape on the F0 *measured* from the audio.
#[test]
fn prosody_shapes_show_on_the_measured_f0() {
    let dir = tempfile::tempdir().unwrap();
    let p = params(1, 60.0, false);
    synth(dir.path(), &p);
    let s = load_story(dir.path(), "story1");
    let base = p.voice.base_f0_hz();
    // pattern -> (slopes st/s, means st, level dB)
    let mut by_pattern: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = vec![Default::default(); 5];
    for seg in s.events["prosody_segments"].as_array().unwrap() {
        let pat = seg["pattern"].as_u64().unwrap() as usize;
        let (t0, d) = (
            seg["start_s"].as_f64().unwrap(),
            seg["duration_s"].as_f64().unwrap(),
        );
        if pat == 0 || d < 0.5 {
            continue;
        }
        let (mut ts, mut st, mut en) = (Vec::new(), Vec::new(), Vec::new());
        let mut k = ((t0 + 0.1 * d) * 100.0).ceil() as usize;
        while (k as f64) < (t0 + 0.9 * d) * 100.0 {
            let c = (k as f64 * 0.01 * s.fs) as usize;
            if let Some(f) = nccf_f0(&s.audio, s.fs, c, 60.0, 420.0, 0.6) {
                ts.push(k as f64 * 0.01);
                st.push(12.0 * (f / base).log2());
                let w = &s.audio[c - 160..c + 160];
                en.push(
                    10.0 * (w.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / 320.0).log10(),
                );
            }
            k += 1;
        }
        if ts.len() < 10 {
            continue;
        }
        let n = ts.len() as f64;
        let (mt, ms) = (ts.iter().sum::<f64>() / n, st.iter().sum::<f64>() / n);
        let cov: f64 = ts.iter().zip(&st).map(|(t, v)| (t - mt) * (v - ms)).sum();
        let var: f64 = ts.iter().map(|t| (t - mt).powi(2)).sum();
        by_pattern[pat].0.push(cov / var);
        by_pattern[pat].1.push(ms);
        by_pattern[pat].2.push(en.iter().sum::<f64>() / n);
    }
    let frac = |v: &[f64], f: &dyn Fn(f64) -> bool| {
        v.iter().filter(|x| f(**x)).count() as f64 / v.len() as f64
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    for (pat, (slopes, means, _)) in by_pattern.iter().enumerate().skip(1) {
        eprintln!(
            "pattern {pat}: {} segments, mean slope {:.1} st/s, mean level {:.1} st",
            slopes.len(),
            mean(slopes),
            mean(means)
        );
        assert!(slopes.len() >= 3, "pattern {pat} too rare in 60 s");
    }
    assert!(frac(&by_pattern[1].0, &|x| x < -2.0) > 0.9, "falling falls");
    assert!(frac(&by_pattern[2].0, &|x| x > 2.0) > 0.9, "rising rises");
    assert!(
        mean(&by_pattern[4].1) > mean(&by_pattern[1].1) + 2.0,
        "high-flat is high"
    );
    assert!(mean(&by_pattern[4].0).abs() < 3.0, "high-flat is flat");
    assert!(
        mean(&by_pattern[4].2) > mean(&by_pattern[2].2),
        "high-flat louder than rising"
    );
}

/// In frames labelled with a gesture the head moves on that gesture's axis, in its direction.
#[test]
fn gestures_move_their_planted_axis_in_their_direction() {
    let dir = tempfile::tempdir().unwrap();
    let p = params(1, 60.0, false);
    synth(dir.path(), &p);
    let s = load_story(dir.path(), "story1");
    let planted = PlantedTruth::load(&dir.path().join("truth/planted.json")).unwrap();
    assert_eq!(planted.counts.gesture_patterns, 5);
    assert_eq!(planted.joint_patterns.len(), 6);
    let gps = &planted.gesture_patterns;
    let mut peak = vec![[0.0f64; 3]; gps.len()];
    for (&g, e) in s.truth.gesture.iter().zip(&s.truth.angles.deg) {
        if g >= 0 {
            for a in 0..3 {
                if e[a].abs() > peak[g as usize][a].abs() {
                    peak[g as usize][a] = e[a];
                }
            }
        }
    }
    for (g, gp) in gps.iter().enumerate() {
        let pk = peak[g];
        eprintln!("{}: peak excursions {pk:?}", gp.name);
        assert!(
            pk[gp.axis] * gp.sign > 5.0,
            "{} moves axis {}",
            gp.name,
            gp.axis
        );
        for a in 0..3 {
            if a != gp.axis {
                assert!(
                    pk[gp.axis].abs() > 1.5 * pk[a].abs(),
                    "{}: axis {a} smaller",
                    gp.name
                );
            }
        }
    }
    let max = s
        .truth
        .angles
        .deg
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let beyond = s
        .truth
        .angles
        .deg
        .iter()
        .filter(|e| e.iter().any(|v| v.abs() > 25.0))
        .count();
    eprintln!("max |angle| {max:.1}, {beyond} frames beyond 25 deg");
    assert!(
        max < 35.0 && beyond > 0,
        "within ±25° except sometimes: max {max}, {beyond} frames"
    );
    assert_eq!(
        s.truth.angles.deg[0],
        [0.0, 0.0, 0.0],
        "frame 0 is the rest pose"
    );
}

/// The gesture-prosody lag measured from the signals (angle onset vs. speech onset) follows the planted
/// lag and stays within ±300 ms plus the onset-detection slack.
#[test]
fn asynchrony_measured_from_the_signals() {
    let dir = tempfile::tempdir().unwrap();
    let p = params(1, 90.0, false);
    synth(dir.path(), &p);
    let s = load_story(dir.path(), "story1");
    let planted = PlantedTruth::load(&dir.path().join("truth/planted.json")).unwrap();
    let gps = &planted.gesture_patterns;
    let segs = s.events["prosody_segments"].as_array().unwrap();
    let energy_db = |t: f64| {
        let c = (t * s.fs) as usize;
        if c < 80 || c + 80 > s.audio.len() {
            return -100.0;
        }
        let w = &s.audio[c - 80..c + 80];
        10.0 * (w.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / 160.0 + 1e-12).log10()
    };
    let (mut planted_lags, mut measured) = (Vec::new(), Vec::new());
    for ev in s.events["events"].as_array().unwrap() {
        let first = &segs[ev["prosody_segments"][0].as_u64().unwrap() as usize];
        if first["pattern"].as_u64() == Some(0) {
            continue; // starts with a pause: no speech onset to measure
        }
        let g = &ev["gesture"];
        let pat = g["pattern"].as_u64().unwrap() as usize;
        let axis = gps[pat].axis;
        let amp = g["amplitude_deg"].as_f64().unwrap();
        let from = ev["start_s"].as_f64().unwrap() - 0.1;
        let k0 = (from * 30.0).max(0.0) as usize;
        let base = s.truth.angles.deg[k0][axis];
        let g_on = (k0..s.truth.angles.len())
            .find(|&k| (s.truth.angles.deg[k][axis] - base).abs() > 0.2 * amp)
            .map(|k| k as f64 / 30.0);
        let p_on = (0..400)
            .map(|i| from + i as f64 * 0.005)
            .find(|&t| energy_db(t) > -45.0);
        if let (Some(g_on), Some(p_on)) = (g_on, p_on) {
            planted_lags.push(ev["lag_s"].as_f64().unwrap());
            measured.push(g_on - p_on);
        }
    }
    let n = measured.len() as f64;
    assert!(n >= 15.0, "{n} events measured");
    let (mp, mm) = (
        planted_lags.iter().sum::<f64>() / n,
        measured.iter().sum::<f64>() / n,
    );
    let cov: f64 = planted_lags
        .iter()
        .zip(&measured)
        .map(|(a, b)| (a - mp) * (b - mm))
        .sum();
    let vp: f64 = planted_lags.iter().map(|a| (a - mp).powi(2)).sum();
    let vm: f64 = measured.iter().map(|b| (b - mm).powi(2)).sum();
    let corr = cov / (vp * vm).sqrt();
    let (lo, hi) = measured
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
    eprintln!("{n} events: measured lag {lo:.3}..{hi:.3} s, correlation with planted {corr:.3}");
    assert!(corr > 0.85, "measured lag follows the planted lag: {corr}");
    assert!(
        lo > -0.40 && hi < 0.50,
        "lags within ±300 ms (+ detection slack): {lo} {hi}"
    );
    assert!(hi - lo > 0.3, "lags vary both ways");
}

#[test]
fn same_seed_same_bytes_other_seed_other_audio() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let p = params(2, 10.0, false);
    synth(a.path(), &p);
    synth(b.path(), &p);
    synth(
        c.path(),
        &SynthParams {
            seed: 2,
            ..p.clone()
        },
    );
    let files = [
        "corpus.json",
        "story1/audio.wav",
        "story2/audio.wav",
        "truth/planted.json",
        "truth/story1/angles.csv",
        "truth/story1/translation.csv",
        "truth/story1/f0.csv",
        "truth/story1/labels.csv",
        "truth/story2/events.json",
    ];
    for f in files {
        let (x, y) = (
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between two runs with the same seed");
    }
    let (x, y) = (
        std::fs::read(a.path().join("story1/audio.wav")).unwrap(),
        std::fs::read(c.path().join("story1/audio.wav")).unwrap(),
    );
    assert!(x != y, "another seed gives other audio");
    let (x, y) = (
        std::fs::read(a.path().join("story1/audio.wav")).unwrap(),
        std::fs::read(a.path().join("story2/audio.wav")).unwrap(),
    );
    assert!(x != y, "stories differ");
}

#[test]
fn no_video_manifest_uses_the_true_angles_and_checks_clean() {
    let dir = tempfile::tempdir().unwrap();
    let rep = synth(dir.path(), &params(3, 8.0, false));
    let report = check_manifest(&rep.manifest, CheckOptions::default());
    assert!(report.ok, "{report}");
    let corpus = headgesture::corpus::Corpus::load(&rep.manifest).unwrap();
    let s1 = &corpus.manifest.stories[0];
    let truth = StoryTruth::load(&corpus.truth_dir(s1).unwrap()).unwrap();
    assert_eq!(corpus.load_angles(s1).unwrap().angles, truth.angles);
    assert_eq!(truth.gesture.len(), 240);
    assert_eq!(truth.f0_hz.len(), 800);
    std::fs::remove_dir_all(dir.path().join("truth/story2")).unwrap();
    let report = check_manifest(&rep.manifest, CheckOptions::default());
    assert!(
        !report.ok && report.to_string().contains("truth folder not found"),
        "{report}"
    );
    let m: headgesture::corpus::Manifest =
        serde_json::from_str(&std::fs::read_to_string(&rep.manifest).unwrap()).unwrap();
    assert_eq!(m.stories.len(), 3);
    assert!(
        matches!(&m.stories[0].motion, Motion::Angles { path, .. } if path == "truth/story1/angles.csv")
    );
    let splits: Vec<_> = m.stories.iter().map(|s| s.split).collect();
    use headgesture::corpus::Split::*;
    assert_eq!(
        splits,
        vec![Train, Train, Test],
        "the last story is the test split"
    );
}

#[test]
fn cancelling_stops_with_cancelled() {
    let dir = tempfile::tempdir().unwrap();
    let flag = AtomicBool::new(true);
    let sink = |_| {};
    let e = synthetic::synthesize(
        dir.path(),
        &params(2, 8.0, true),
        Control::new(&sink, &flag),
    );
    assert!(matches!(e, Err(SynthError::Cancelled(_))), "{:?}", e.err());
}

#[test]
fn bad_parameters_are_named() {
    let dir = tempfile::tempdir().unwrap();
    for (p, word) in [
        (
            SynthParams {
                size: [161, 120],
                ..params(1, 8.0, false)
            },
            "size",
        ),
        (
            SynthParams {
                joint_patterns: 3,
                ..params(1, 8.0, false)
            },
            "joint patterns",
        ),
        (
            SynthParams {
                story_seconds: 1.0,
                ..params(1, 8.0, false)
            },
            "story seconds",
        ),
        (
            SynthParams {
                story_seconds: 1e9,
                ..params(1, 8.0, false)
            },
            "story seconds",
        ),
        (
            SynthParams {
                size: [100_000, 100_000],
                ..params(1, 8.0, false)
            },
            "size",
        ),
        (
            SynthParams {
                stories: 0,
                ..params(1, 8.0, false)
            },
            "stories",
        ),
        (
            // Would try to allocate hundreds of GB before writing anything.
            SynthParams {
                stories: 1_000_000_000,
                ..params(1, 8.0, false)
            },
            "stories",
        ),
        (
            SynthParams {
                coupling: 0.45,
                ..params(1, 8.0, false)
            },
            "coupling",
        ),
        (
            SynthParams {
                coupling: f64::NAN,
                ..params(1, 8.0, false)
            },
            "coupling",
        ),
        (
            SynthParams {
                coupling: 0.5,
                ..params(1, 8.0, false)
            },
            "coupling",
        ),
        (
            SynthParams {
                coupling: 1.01,
                ..params(1, 8.0, false)
            },
            "coupling",
        ),
    ] {
        let out = dir.path().join("speaker");
        let e = synthetic::synthesize(&out, &p, Control::none())
            .unwrap_err()
            .to_string();
        assert!(e.contains(word), "{e}");
        assert!(!out.exists(), "{word}: refused, yet the folder was made");
    }
}

/// The coupling is the probability of a joint pattern's primary prosody pattern: the first prosody
/// segment of every event is its primary at coupling 1, and in about that share of the events otherwise,
/// counted over the planned events of many stories. (A second segment is drawn again once when it
/// repeats the first, so only first segments follow the distribution exactly.)
#[test]
fn coupling_sets_how_often_events_use_the_primary_prosody() {
    for (coupling, lo, hi) in [(1.0, 1.0, 1.0), (0.7, 0.65, 0.75), (0.9, 0.86, 0.94)] {
        let p = SynthParams {
            coupling,
            ..params(30, 90.0, false)
        };
        let planted = synthetic::planted_process(&p);
        let primary: Vec<usize> = planted
            .joint_patterns
            .iter()
            .map(|j| {
                let d = &j.prosody_distribution;
                (0..d.len()).max_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap()
            })
            .collect();
        let (mut on, mut events) = (0usize, 0usize);
        for story in 0..p.stories {
            let plan = synthetic::story_plan(&p, &planted, story);
            for e in &plan.events {
                on += usize::from(e.prosody_patterns[0] == primary[e.joint]);
                events += 1;
            }
        }
        let share = on as f64 / events as f64;
        assert!(events > 1000, "{events} events");
        assert!(
            (lo..=hi).contains(&share),
            "coupling {coupling}: primary share {share:.3}"
        );
    }
}

/// Points of the posed head surface seen by both cameras have the same colour in both views at their
/// physical projections (and not at a wrong disparity).
#[test]
fn stereo_views_see_the_same_head() {
    let p = SynthParams {
        size: [320, 240],
        ..SynthParams::default()
    };
    let scene = synthetic::build_scene(&p);
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    let mut s = Scratch::default();
    let (w, h) = (scene.width(), scene.height());
    for k in [0usize, 150, 400] {
        let pose = synthetic::pose_at(&plan, k);
        let [l, r] = scene.render_pair(&pose, &mut s);
        let rot = rotation_from_euler(plan.angles_deg[k].map(f64::to_radians));
        let t = plan.translation_m[k];
        let px = |img: &[u8], q: [f64; 2]| -> Option<[f64; 3]> {
            let (x, y) = (q[0].round(), q[1].round());
            if x < 1.0 || y < 1.0 || x >= (w - 1) as f64 || y >= (h - 1) as f64 {
                return None;
            }
            let o = (y as usize * w + x as usize) * 3;
            Some([img[o] as f64, img[o + 1] as f64, img[o + 2] as f64])
        };
        let (mut good, mut shifted) = (Vec::new(), Vec::new());
        let head = scene.head();
        for (v, n) in head.positions.iter().zip(&head.normals).step_by(2) {
            let vw = rot * nalgebra::Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            let nw = rot * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
            let pw = [vw.x + t[0], vw.y + t[1], vw.z + t[2]];
            // Facing both cameras squarely (no self-occlusion, no grazing angles).
            let to_cam = |cx: f64| {
                let d = nalgebra::Vector3::new(cx - pw[0], -pw[1], -pw[2]).normalize();
                nw.dot(&d)
            };
            if to_cam(0.0) < 0.8 || to_cam(p.baseline_m) < 0.8 {
                continue;
            }
            let (ql, qr) = (scene.project(0, pw).unwrap(), scene.project(1, pw).unwrap());
            if let (Some(a), Some(b), Some(c)) =
                (px(&l, ql), px(&r, qr), px(&r, [qr[0] + 4.0, qr[1]]))
            {
                good.push((0..3).map(|i| (a[i] - b[i]).abs()).sum::<f64>() / 3.0);
                shifted.push((0..3).map(|i| (a[i] - c[i]).abs()).sum::<f64>() / 3.0);
            }
        }
        good.sort_by(|a, b| a.total_cmp(b));
        shifted.sort_by(|a, b| a.total_cmp(b));
        let (mg, ms) = (good[good.len() / 2], shifted[shifted.len() / 2]);
        eprintln!(
            "frame {k}: {} points, median |left - right| {mg:.1} at the true disparity, {ms:.1} 4 px off",
            good.len()
        );
        assert!(good.len() > 100);
        assert!(mg < 6.0, "same surface, same colour: {mg}");
        assert!(
            ms > 1.5 * mg + 1.0,
            "the test can tell a wrong disparity: {ms} vs {mg}"
        );
    }
}

/// A classic RGB skin rule (Kovač et al.) finds the face skin-coloured and the background not.
#[test]
fn head_is_skin_coloured_and_background_is_not() {
    let p = SynthParams {
        size: [320, 240],
        ..SynthParams::default()
    };
    let scene = synthetic::build_scene(&p);
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    let [l, _] = scene.render_pair(&synthetic::pose_at(&plan, 0), &mut Scratch::default());
    let skin = |o: usize| {
        let (r, g, b) = (l[o] as i32, l[o + 1] as i32, l[o + 2] as i32);
        r > 95 && g > 40 && b > 20 && r - g.min(b) > 15 && (r - g).abs() > 15 && r > g && r > b
    };
    let w = scene.width();
    let c = plan.translation_m[0];
    let centre = scene.project(0, c).unwrap();
    let face_px = scene.project(0, [c[0] + 0.04, c[1], c[2]]).unwrap()[0] - centre[0];
    let (mut face_skin, mut face_n, mut bg_skin, mut bg_n) = (0, 0, 0, 0);
    for y in 0..scene.height() {
        for x in 0..w {
            let (dx, dy) = (x as f64 - centre[0], y as f64 - centre[1]);
            let o = (y * w + x) * 3;
            if dx.abs() < face_px && dy.abs() < 0.8 * face_px {
                face_n += 1;
                face_skin += skin(o) as usize;
            } else if dx.abs() > 3.0 * face_px || dy < -4.0 * face_px {
                bg_n += 1;
                bg_skin += skin(o) as usize;
            }
        }
    }
    let (f, b) = (
        face_skin as f64 / face_n as f64,
        bg_skin as f64 / bg_n as f64,
    );
    eprintln!(
        "skin pixels: face {:.1}%, background {:.2}%",
        100.0 * f,
        100.0 * b
    );
    assert!(f > 0.7, "face is skin: {f}");
    assert!(b < 0.01, "background is not: {b}");
}

fn ffmpeg_ok() -> bool {
    headgesture::video::ffmpeg_available() && headgesture::corpus::probe::ffprobe_available()
}

/// The lossless videos decode (ffmpeg) to exactly the rendered frames, and a second run with the same
/// seed writes the same bytes (the container has no random segment id or date); the manifest checks
/// clean.
#[test]
fn videos_decode_to_the_rendered_frames() {
    if !ffmpeg_ok() {
        eprintln!("skipping: ffmpeg/ffprobe not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = params(1, 5.0, true);
    let rep = synth(dir.path(), &p);
    let again = tempfile::tempdir().unwrap();
    synth(again.path(), &p);
    for file in ["story1/left.mkv", "story1/right.mkv"] {
        assert!(
            std::fs::read(dir.path().join(file)).unwrap()
                == std::fs::read(again.path().join(file)).unwrap(),
            "{file} differs between two runs with the same seed"
        );
    }
    let report = check_manifest(&rep.manifest, CheckOptions::default());
    assert!(report.ok, "{report}");
    assert_eq!(report.stories[0].motion_frames, Some(150));
    let scene = synthetic::build_scene(&p);
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    for (view, file) in [(0usize, "left.mkv"), (1, "right.mkv")] {
        let path: PathBuf = dir.path().join("story1").join(file);
        let out = std::process::Command::new("ffmpeg")
            .args(["-v", "error", "-i"])
            .arg(&path)
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .output()
            .unwrap();
        assert!(out.status.success());
        let frame = 160 * 120 * 3;
        assert_eq!(out.stdout.len(), 150 * frame, "{file}: frame count");
        for k in [0usize, 77, 149] {
            let pair = scene.render_pair(&synthetic::pose_at(&plan, k), &mut Scratch::default());
            assert!(
                out.stdout[k * frame..(k + 1) * frame] == pair[view][..],
                "{file} frame {k} differs from the render"
            );
        }
    }
}

/// Writes `screenshots/synthetic_stereo.png` (left | right at the story's largest rotation) when
/// HEADGESTURE_WRITE_SCREENSHOT=1; with HEADGESTURE_DUMP_DIR=dir also dumps frames and a spectrogram.
#[test]
fn stereo_screenshot() {
    let p = SynthParams {
        story_seconds: 30.0,
        ..SynthParams::default()
    };
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    let write = std::env::var("HEADGESTURE_WRITE_SCREENSHOT").as_deref() == Ok("1");
    let dump = std::env::var("HEADGESTURE_DUMP_DIR").ok();
    if !write && dump.is_none() {
        return;
    }
    let scene = synthetic::build_scene(&p);
    let k = (0..plan.n_frames)
        .max_by(|&a, &b| {
            let m = |k: usize| {
                plan.angles_deg[k]
                    .iter()
                    .map(|v| v.abs())
                    .fold(0.0, f64::max)
            };
            m(a).total_cmp(&m(b))
        })
        .unwrap();
    let side_by_side = |k: usize| {
        let [l, r] = scene.render_pair(&synthetic::pose_at(&plan, k), &mut Scratch::default());
        let (w, h) = (scene.width(), scene.height());
        let mut img = image::RgbImage::new(2 * w as u32, h as u32);
        for y in 0..h {
            for x in 0..w {
                let o = (y * w + x) * 3;
                img.put_pixel(x as u32, y as u32, image::Rgb([l[o], l[o + 1], l[o + 2]]));
                img.put_pixel(
                    (x + w) as u32,
                    y as u32,
                    image::Rgb([r[o], r[o + 1], r[o + 2]]),
                );
            }
        }
        img
    };
    if write {
        let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("screenshots/synthetic_stereo.png");
        std::fs::create_dir_all(out.parent().unwrap()).unwrap();
        side_by_side(k).save(&out).unwrap();
        eprintln!(
            "wrote {} (frame {k}, angles {:?})",
            out.display(),
            plan.angles_deg[k]
        );
    }
    if let Some(dir) = dump {
        let dir = Path::new(&dir);
        side_by_side(0).save(dir.join("stereo_0.png")).unwrap();
        side_by_side(k).save(dir.join("stereo_max.png")).unwrap();
        eprintln!("frame {k} angles {:?}", plan.angles_deg[k]);
        let first_voiced = plan.f0_hz.iter().position(|f| *f > 0.0).unwrap_or(0) as f64 * 0.01;
        spectrogram(
            &synthetic::story_audio(&p, &plan, 0).samples,
            first_voiced - 0.2,
            std::env::var("HEADGESTURE_SPECTRO_S")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(3.0),
        )
        .save(dir.join("spectrogram.png"))
        .unwrap();
    }
}

/// A 1024-point Hann STFT (5 ms hop) of `seconds` from `start_s`, 0–4 kHz, 70 dB range.
fn spectrogram(x: &[f32], start_s: f64, seconds: f64) -> image::RgbImage {
    let fs = 16_000.0;
    let (n, hop) = (1024usize, 80usize);
    let mut planner = realfft::RealFftPlanner::<f64>::new();
    let fft = planner.plan_fft_forward(n);
    let s0 = (start_s * fs) as usize;
    let cols = (seconds * fs) as usize / hop;
    let rows = (4000.0 / fs * n as f64) as usize;
    let mut mags = vec![vec![0.0; rows]; cols];
    let mut peak: f64 = 1e-12;
    for (c, col) in mags.iter_mut().enumerate() {
        let mut buf: Vec<f64> = (0..n)
            .map(|i| {
                let w = 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos();
                x.get(s0 + c * hop + i).copied().unwrap_or(0.0) as f64 * w
            })
            .collect();
        let mut spec = fft.make_output_vec();
        fft.process(&mut buf, &mut spec).unwrap();
        for (r, v) in col.iter_mut().enumerate() {
            *v = spec[r].norm_sqr();
            peak = peak.max(*v);
        }
    }
    let mut img = image::RgbImage::new(cols as u32, rows as u32);
    for (c, col) in mags.iter().enumerate() {
        for (r, v) in col.iter().enumerate() {
            let db = (10.0 * (v / peak).log10()).max(-70.0);
            let g = (255.0 * (1.0 + db / 70.0)) as u8;
            img.put_pixel(c as u32, (rows - 1 - r) as u32, image::Rgb([g, g, g]));
        }
    }
    img
}

/// The face carries enough texture for optical flow: 11×11 patches around projected surface points,
/// matched by brute-force SAD search (±12 px, parabolic sub-pixel) from frame k to frame k+1, land on the
/// points' true projections (a nod moves the face up to ~7 px per frame).
#[test]
fn face_texture_supports_optical_flow() {
    let p = SynthParams::default();
    let scene = synthetic::build_scene(&p);
    let planted = synthetic::planted_process(&p);
    let plan = synthetic::story_plan(&p, &planted, 0);
    let (w, h) = (scene.width() as i64, scene.height() as i64);
    let grey = |rgb: &[u8]| -> Vec<f64> {
        rgb.chunks_exact(3)
            .map(|c| 0.299 * c[0] as f64 + 0.587 * c[1] as f64 + 0.114 * c[2] as f64)
            .collect()
    };
    // Frames inside a gesture (the head moves) and near rest.
    let moving = (0..plan.n_frames - 3)
        .find(|&k| plan.gesture_label[k] >= 0 && plan.gesture_label[k + 1] >= 0)
        .unwrap();
    let mut errors = Vec::new();
    for k in [moving, moving + 5, moving + 12, 0] {
        let mut s = Scratch::default();
        let a = grey(&scene.render_pair(&synthetic::pose_at(&plan, k), &mut s)[0]);
        let b = grey(&scene.render_pair(&synthetic::pose_at(&plan, k + 1), &mut s)[0]);
        let world = |k: usize, v: &[f32; 3]| {
            let r = rotation_from_euler(plan.angles_deg[k].map(f64::to_radians));
            let x = r * nalgebra::Vector3::new(v[0] as f64, v[1] as f64, v[2] as f64);
            let t = plan.translation_m[k];
            [x.x + t[0], x.y + t[1], x.z + t[2]]
        };
        let head = scene.head();
        for (v, n) in head.positions.iter().zip(&head.normals).step_by(37) {
            let pw = world(k, v);
            let r = rotation_from_euler(plan.angles_deg[k].map(f64::to_radians));
            let nw = r * nalgebra::Vector3::new(n[0] as f64, n[1] as f64, n[2] as f64);
            let view = nalgebra::Vector3::new(-pw[0], -pw[1], -pw[2]).normalize();
            if nw.dot(&view) < 0.7 {
                continue; // facing away or grazing
            }
            let q0 = scene.project(0, pw).unwrap();
            let q1 = scene.project(0, world(k + 1, v)).unwrap();
            let (cx, cy) = (q0[0].round() as i64, q0[1].round() as i64);
            if cx < 24 || cy < 24 || cx >= w - 24 || cy >= h - 24 {
                continue;
            }
            let sad = |dx: i64, dy: i64| -> f64 {
                let mut s = 0.0;
                for y in -5..=5 {
                    for x in -5..=5 {
                        let ia = ((cy + y) * w + cx + x) as usize;
                        let ib = ((cy + y + dy) * w + cx + x + dx) as usize;
                        s += (a[ia] - b[ib]).abs();
                    }
                }
                s
            };
            let mut best = (f64::MAX, 0, 0);
            for dy in -12..=12 {
                for dx in -12..=12 {
                    let v = sad(dx, dy);
                    if v < best.0 {
                        best = (v, dx, dy);
                    }
                }
            }
            let (_, bx, by) = best;
            let sub = |m: f64, c: f64, p: f64| {
                let d = m - 2.0 * c + p;
                if d.abs() > 1e-9 {
                    0.5 * (m - p) / d
                } else {
                    0.0
                }
            };
            let fx = bx as f64
                + if bx.abs() < 12 {
                    sub(sad(bx - 1, by), best.0, sad(bx + 1, by))
                } else {
                    0.0
                };
            let fy = by as f64
                + if by.abs() < 12 {
                    sub(sad(bx, by - 1), best.0, sad(bx, by + 1))
                } else {
                    0.0
                };
            let found = [cx as f64 + fx, cy as f64 + fy];
            let truth = [q1[0] - q0[0] + cx as f64, q1[1] - q0[1] + cy as f64];
            errors.push(((found[0] - truth[0]).powi(2) + (found[1] - truth[1]).powi(2)).sqrt());
        }
    }
    errors.sort_by(|a, b| a.total_cmp(b));
    let n = errors.len();
    let (med, p90) = (errors[n / 2], errors[9 * n / 10]);
    eprintln!(
        "{n} face points tracked frame to frame: median error {med:.2} px, 90th percentile {p90:.2} px"
    );
    assert!(n > 150, "{n}");
    assert!(med < 0.5 && p90 < 1.5, "median {med}, p90 {p90}");
}
