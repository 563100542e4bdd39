//! One transport for the workbench: a play clock over a clip (a story's time range, with its speech) and
//! the speech played through rodio in step with it. Panels that animate (Tracking, Segments, Synthesis,
//! Transplant) read [`Player::position_s`] each frame; one play/pause/scrub drives every view.
//!
//! The clock is the wall clock from the moment play started (so visuals keep going with no sound device);
//! the sound is started at the same position and restarted on every seek. Without a sound device (or
//! with sound disabled, as in tests) [`Player::sound_notice`] says so and the visuals still play.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::audio::Audio;

/// What the transport plays: `start_s..end_s` of a recording (story time, seconds).
#[derive(Clone)]
pub struct Clip {
    /// Identifies the clip (e.g. `"segment:story1:812"`); loading the same key again keeps the position.
    pub key: String,
    pub audio: Option<Arc<Audio>>,
    pub start_s: f64,
    pub end_s: f64,
}

enum Sound {
    /// Not opened yet (opened on first play).
    Untried,
    Ready {
        // Dropping the stream stops the sound; it is kept alive with the sink.
        _stream: rodio::OutputStream,
        sink: rodio::Sink,
    },
    Unavailable(String),
    Disabled,
}

pub struct Player {
    clip: Option<Clip>,
    playing: bool,
    /// Position when paused, or at `anchor` when playing.
    position_s: f64,
    anchor: Option<Instant>,
    pub looping: bool,
    sound: Sound,
    pub muted: bool,
}

/// Speech samples from an `Arc<Audio>` as a rodio source (no copy of the recording).
struct ArcSource {
    audio: Arc<Audio>,
    next: usize,
    end: usize,
}

impl Iterator for ArcSource {
    type Item = f32;
    fn next(&mut self) -> Option<f32> {
        if self.next >= self.end {
            return None;
        }
        let s = self.audio.samples[self.next];
        self.next += 1;
        Some(s)
    }
}

impl rodio::Source for ArcSource {
    fn current_span_len(&self) -> Option<usize> {
        Some(self.end - self.next)
    }
    fn channels(&self) -> rodio::ChannelCount {
        1
    }
    fn sample_rate(&self) -> rodio::SampleRate {
        self.audio.sample_rate_hz
    }
    fn total_duration(&self) -> Option<Duration> {
        Some(Duration::from_secs_f64(
            (self.end - self.next) as f64 / self.audio.sample_rate_hz.max(1) as f64,
        ))
    }
}

impl Player {
    /// `sound`: false never opens an audio device (tests, benchmarks).
    pub fn new(sound: bool) -> Self {
        Self {
            clip: None,
            playing: false,
            position_s: 0.0,
            anchor: None,
            looping: false,
            sound: if sound {
                Sound::Untried
            } else {
                Sound::Disabled
            },
            muted: false,
        }
    }

    /// Loads a clip; loading the clip already loaded (same key) keeps the position and play state.
    pub fn load(&mut self, clip: Clip) {
        if self.clip.as_ref().is_some_and(|c| c.key == clip.key) {
            // Same clip: the range may have been refined (e.g. the story's length became known).
            if let Some(c) = &mut self.clip {
                c.start_s = clip.start_s;
                c.end_s = clip.end_s;
                c.audio = clip.audio;
            }
            return;
        }
        self.pause();
        self.position_s = clip.start_s;
        self.clip = Some(clip);
    }

    pub fn clip(&self) -> Option<&Clip> {
        self.clip.as_ref()
    }

    pub fn clip_key(&self) -> Option<&str> {
        self.clip.as_ref().map(|c| c.key.as_str())
    }

    pub fn unload(&mut self) {
        self.pause();
        self.clip = None;
    }

    pub fn is_playing(&self) -> bool {
        self.playing
    }

    /// The current position (story time, seconds).
    pub fn position_s(&self) -> f64 {
        match (self.playing, self.anchor) {
            (true, Some(a)) => self.position_s + a.elapsed().as_secs_f64(),
            _ => self.position_s,
        }
    }

    pub fn range_s(&self) -> Option<(f64, f64)> {
        self.clip.as_ref().map(|c| (c.start_s, c.end_s))
    }

    pub fn play(&mut self) {
        let Some((start, end)) = self.range_s() else {
            return;
        };
        if self.playing {
            return;
        }
        if self.position_s >= end - 1e-3 {
            self.position_s = start;
        }
        self.playing = true;
        self.anchor = Some(Instant::now());
        self.start_sound();
    }

    pub fn pause(&mut self) {
        if self.playing {
            self.position_s = self.position_s();
        }
        self.playing = false;
        self.anchor = None;
        if let Sound::Ready { sink, .. } = &self.sound {
            sink.clear();
        }
    }

    pub fn toggle(&mut self) {
        if self.playing {
            self.pause()
        } else {
            self.play()
        }
    }

    /// Moves to `t_s` (clamped to the clip), keeping the play state.
    pub fn seek(&mut self, t_s: f64) {
        let Some((start, end)) = self.range_s() else {
            return;
        };
        self.position_s = t_s.clamp(start, end);
        if self.playing {
            self.anchor = Some(Instant::now());
            self.start_sound();
        }
    }

    /// Call once per frame: stops (or loops) at the clip's end and asks for the next frame while playing.
    pub fn tick(&mut self, ctx: &egui::Context) {
        if !self.playing {
            return;
        }
        if let Some((start, end)) = self.range_s()
            && self.position_s() >= end
        {
            if self.looping {
                self.position_s = start;
                self.anchor = Some(Instant::now());
                self.start_sound();
            } else {
                self.pause();
                self.position_s = end;
                return;
            }
        }
        ctx.request_repaint();
    }

    /// Why there is no sound, when there is none.
    pub fn sound_notice(&self) -> Option<&str> {
        match &self.sound {
            Sound::Unavailable(reason) => Some(reason),
            _ => None,
        }
    }

    pub fn has_sound(&self) -> bool {
        matches!(self.sound, Sound::Ready { .. })
    }

    fn ensure_sound(&mut self) {
        if !matches!(self.sound, Sound::Untried) {
            return;
        }
        self.sound = match rodio::OutputStreamBuilder::open_default_stream() {
            Ok(mut stream) => {
                stream.log_on_drop(false);
                let sink = rodio::Sink::connect_new(stream.mixer());
                Sound::Ready {
                    _stream: stream,
                    sink,
                }
            }
            Err(e) => Sound::Unavailable(format!(
                "No sound: this machine offers no audio output device, so the views play silently \
                 (the sound library said: {e})."
            )),
        };
    }

    fn start_sound(&mut self) {
        self.ensure_sound();
        let Sound::Ready { sink, .. } = &self.sound else {
            return;
        };
        sink.clear();
        if self.muted {
            return;
        }
        let Some(clip) = &self.clip else { return };
        let Some(audio) = &clip.audio else { return };
        let rate = audio.sample_rate_hz as f64;
        let first = ((self.position_s * rate).round().max(0.0) as usize).min(audio.samples.len());
        let end = ((clip.end_s * rate).round().max(0.0) as usize).min(audio.samples.len());
        if first >= end {
            return;
        }
        sink.append(ArcSource {
            audio: audio.clone(),
            next: first,
            end,
        });
        sink.play();
    }

    /// The transport bar: play/pause, loop, a scrubber over the clip, the time.
    pub fn transport_ui(&mut self, ui: &mut egui::Ui) {
        let Some((start, end)) = self.range_s() else {
            ui.weak("Nothing to play.");
            return;
        };
        ui.horizontal(|ui| {
            let label = if self.playing {
                "⏸ Pause"
            } else {
                "▶ Play"
            };
            if ui
                .add(egui::Button::new(label).min_size(egui::vec2(84.0, 0.0)))
                .on_hover_text("Space")
                .clicked()
            {
                self.toggle();
            }
            if ui.button("⏮").on_hover_text("Back to the start").clicked() {
                self.seek(start);
            }
            ui.toggle_value(&mut self.looping, "🔁")
                .on_hover_text("Loop");
            let mut t = self.position_s();
            let width = (ui.available_width() - 150.0).max(80.0);
            ui.spacing_mut().slider_width = width;
            let r = ui.add(
                egui::Slider::new(&mut t, start..=end.max(start + 1e-6))
                    .show_value(false)
                    .text(""),
            );
            if r.changed() {
                self.seek(t);
            }
            ui.monospace(format!("{} / {}", clock(t - start), clock(end - start)));
        });
        if let Some(n) = self.sound_notice() {
            ui.colored_label(ui.visuals().warn_fg_color, n);
        }
    }
}

/// `m:ss.s`.
pub fn clock(t_s: f64) -> String {
    let t = t_s.max(0.0);
    let m = (t / 60.0).floor();
    format!("{}:{:04.1}", m as u64, t - 60.0 * m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_advances_and_stops_at_the_end() {
        let ctx = egui::Context::default();
        let mut p = Player::new(false);
        p.play(); // no clip: nothing happens
        assert!(!p.is_playing());
        p.load(Clip {
            key: "a".into(),
            audio: None,
            start_s: 1.0,
            end_s: 1.05,
        });
        assert_eq!(p.position_s(), 1.0);
        p.play();
        std::thread::sleep(Duration::from_millis(20));
        assert!(p.position_s() > 1.0);
        std::thread::sleep(Duration::from_millis(60));
        p.tick(&ctx);
        assert!(!p.is_playing());
        assert_eq!(p.position_s(), 1.05);
        // Play again from the end restarts the clip; seeking clamps.
        p.seek(-3.0);
        assert_eq!(p.position_s(), 1.0);
        p.seek(99.0);
        assert_eq!(p.position_s(), 1.05);
        assert!(p.sound_notice().is_none(), "sound disabled is not a notice");
        // The same key keeps the position; another clip resets it.
        p.load(Clip {
            key: "a".into(),
            audio: None,
            start_s: 1.0,
            end_s: 2.0,
        });
        assert_eq!(p.position_s(), 1.05);
        p.load(Clip {
            key: "b".into(),
            audio: None,
            start_s: 0.0,
            end_s: 2.0,
        });
        assert_eq!(p.position_s(), 0.0);
        assert_eq!(clock(75.25), "1:15.2");
    }
}
