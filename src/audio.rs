//! Decoded audio, independent of where it came from (a WAV file, a video's sound track, a synthesizer).
//!
//! [`load_wav`] reads PCM WAV of 8/16/24/32 bits or 32- or 64-bit float, any channel count (downmixed to mono by
//! averaging), any sample rate. Errors name the file. [`write_wav`] writes 16-bit PCM mono atomically.
//! [`resample`] converts to another rate with a real anti-aliasing resampler (`rubato`'s FFT resampler:
//! the spectrum is cut at the lower Nyquist frequency with a windowed transition, then transformed back),
//! for stages that need a fixed rate. The analyses of §2.2 (pitch, intensity) work at any rate and do not
//! resample.

use std::path::{Path, PathBuf};

use crate::fsutil::{self, FileError};

/// Mono audio in `[-1, 1]` at `sample_rate_hz`.
#[derive(Debug, Clone, PartialEq)]
pub struct Audio {
    pub sample_rate_hz: u32,
    pub samples: Vec<f32>,
}

impl Audio {
    pub fn duration_s(&self) -> f64 {
        self.samples.len() as f64 / self.sample_rate_hz as f64
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    #[error("{}: not a readable WAV file: {reason}", path.display())]
    NotWav { path: PathBuf, reason: String },
    #[error("{}: the WAV file is truncated or corrupt after {samples_read} samples: {reason}", path.display())]
    Truncated {
        path: PathBuf,
        samples_read: usize,
        reason: String,
    },
    #[error("{}: the WAV file holds no samples", path.display())]
    Empty { path: PathBuf },
    #[error(
        "{}: sample rate {rate_hz} Hz in the WAV header is outside {MIN_SAMPLE_RATE_HZ} Hz to \
         {MAX_SAMPLE_RATE_HZ} Hz (a damaged header, or not speech)",
        path.display()
    )]
    SampleRate { path: PathBuf, rate_hz: u32 },
    #[error(
        "{}: sample {sample} (at {:.3} s, channel {channel}) is {value:e}, not a finite number within the \
         range of 32-bit floats; a \
         float WAV must hold finite samples",
        path.display(), *.seconds
    )]
    NonFinite {
        path: PathBuf,
        sample: usize,
        seconds: f64,
        channel: usize,
        value: f64,
    },
    #[error(
        "{}: unsupported WAV sample format ({bits} bits, {format}); this reads integer PCM of 8, 16, \
         24 or 32 bits and 32- or 64-bit float",
        path.display()
    )]
    Unsupported {
        path: PathBuf,
        bits: u16,
        format: &'static str,
    },
    #[error(
        "{}: the WAV file's samples are {name} (format tag {tag:#06x}), a compressed or companded \
         encoding this does not read; it reads integer PCM of 8, 16, 24 or 32 bits and 32- or 64-bit \
         float (convert it, e.g. `ffmpeg -i IN -c:a pcm_s16le OUT.wav`)",
        path.display()
    )]
    Encoding {
        path: PathBuf,
        tag: u16,
        name: &'static str,
    },
    #[error("cannot resample from {from_hz} Hz to {to_hz} Hz: {reason}")]
    Resample {
        from_hz: u32,
        to_hz: u32,
        reason: String,
    },
    #[error(transparent)]
    File(#[from] FileError),
}

/// Lowest WAV sample rate accepted (Hz): below it no voice's pitch can be represented.
pub const MIN_SAMPLE_RATE_HZ: u32 = 1_000;
/// Highest accepted (Hz): above every audio interface (768 kHz); the analysis windows are sized from the
/// rate, so a damaged header's gigahertz would ask for gigabytes.
pub const MAX_SAMPLE_RATE_HZ: u32 = 1_000_000;

/// Reads a WAV file and downmixes it to mono.
///
/// Three layouts that `hound` refuses but that other readers (Python's `wave`, Praat, ffmpeg) accept are
/// read too, by rebuilding the file in memory as `RIFF`/`fmt `/`data` ([`canonical_riff`]): a chunk of
/// odd size followed by its RIFF pad byte (e.g. an odd-sized `LIST` chunk before `data`), a PCM or float
/// `fmt ` chunk of a size or form hound refuses (an odd size; a 32-bit PCM in an 18-byte WAVEFORMATEX),
/// and a `data` chunk whose size is a streaming placeholder (as written to a pipe). 64-bit float
/// samples, which hound does not read, are decoded here (`decode_f64`: NumPy/SciPy, ffmpeg and
/// libsndfile write them). A `data` chunk that claims more bytes than the file holds is still an error:
/// that file is truncated.
pub fn load_wav(path: &Path) -> Result<Audio, AudioError> {
    let not_wav = |e: hound::Error| AudioError::NotWav {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let first = match hound::WavReader::open(path) {
        Ok(reader) => decode(path, reader),
        Err(hound::Error::IoError(io)) if io.kind() == std::io::ErrorKind::NotFound => {
            return Err(AudioError::File(FileError::new("opening", path, io)));
        }
        Err(e) => Err(not_wav(e)),
    };
    match first {
        Err(
            e @ (AudioError::NotWav { .. }
            | AudioError::Truncated { .. }
            | AudioError::Empty { .. }
            | AudioError::Unsupported { .. }),
        ) => {
            if !starts_as_wave(path) {
                return Err(e);
            }
            let bytes = std::fs::read(path).map_err(|io| FileError::new("reading", path, io))?;
            if let Some(decoded) = decode_f64(path, &bytes) {
                return decoded;
            }
            match canonical_riff(&bytes) {
                Some(buf) => match hound::WavReader::new(std::io::Cursor::new(buf)) {
                    Ok(reader) => decode(path, reader),
                    Err(_) => Err(encoding_error(path, &bytes).unwrap_or(e)),
                },
                None => Err(encoding_error(path, &bytes).unwrap_or(e)),
            }
        }
        other => other,
    }
}

/// Whether the file begins with a RIFF/WAVE header (read before a whole file is read into memory).
fn starts_as_wave(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 12];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head[0..4] == b"RIFF"
        && &head[8..12] == b"WAVE"
}

/// The chunks of a RIFF/WAVE file that decoding needs, found by `walk_riff`.
struct RiffChunks<'a> {
    /// The `fmt ` chunk's body, as in the file.
    fmt: &'a [u8],
    /// The `data` bytes the file holds: a streaming placeholder size is read as "to the end of the
    /// file", cut to whole sample frames.
    data: &'a [u8],
    /// The size `data` declares when the file holds fewer bytes (a truncated file).
    declared: Option<usize>,
    /// Whether a chunk had an odd size (with its pad byte) or `data` a placeholder size: layouts that
    /// `hound` refuses.
    irregular: bool,
    /// Whether chunks other than `fmt ` come before `data` (`fact`, `LIST`, …): hound skips them, but
    /// misreads some (an 8-byte `fact`).
    other_chunks: bool,
}

fn u16_at(b: &[u8], i: usize) -> Option<u16> {
    Some(u16::from_le_bytes(b.get(i..i + 2)?.try_into().ok()?))
}

fn u32_at(b: &[u8], i: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(i..i + 4)?.try_into().ok()?))
}

/// Walks the chunks of a RIFF/WAVE file with the RIFF rule that a chunk of odd size is followed by a
/// pad byte, up to `data`. A `data` size of 0xFFFFFFFF, or of 0 when the RIFF size is 0 or 0xFFFFFFFF
/// too (a stream's placeholders), means "to the end of the file". `None` when the bytes are not such a
/// file, lack `fmt ` or `data`, or a chunk before `data` runs past the end.
fn walk_riff(bytes: &[u8]) -> Option<RiffChunks<'_>> {
    if bytes.get(0..4)? != b"RIFF" || bytes.get(8..12)? != b"WAVE" {
        return None;
    }
    let mut fmt: Option<&[u8]> = None;
    let mut irregular = false;
    let mut other_chunks = false;
    let mut at = 12usize;
    while at + 8 <= bytes.len() {
        let id = &bytes[at..at + 4];
        let size = u32_at(bytes, at + 4)? as usize;
        let body = at + 8;
        let rest = bytes.len() - body;
        if id == b"data" {
            // 0xFFFFFFFF is a stream's placeholder; 0 only when the RIFF size is one too (otherwise
            // an empty `data` followed by other chunks is what it says: no samples).
            let riff_size = u32_at(bytes, 4)?;
            let placeholder =
                size == 0xFFFF_FFFF || (size == 0 && (riff_size == 0 || riff_size == 0xFFFF_FFFF));
            let align = fmt
                .and_then(|f| u16_at(f, 12))
                .map_or(1, |a| a.max(1) as usize);
            let (len, declared) = if placeholder {
                irregular = true;
                (rest - rest % align, None)
            } else if size > rest {
                (rest - rest % align, Some(size))
            } else {
                (size, None)
            };
            return Some(RiffChunks {
                fmt: fmt?,
                data: &bytes[body..body + len],
                declared,
                irregular,
                other_chunks,
            });
        }
        if size > rest {
            return None;
        }
        if id == b"fmt " {
            fmt = Some(&bytes[body..body + size]);
        } else {
            other_chunks = true;
        }
        if size % 2 == 1 {
            irregular = true;
        }
        at = body + size + size % 2;
    }
    None
}

/// The `fmt ` and `data` chunks of a RIFF/WAVE file (`walk_riff`), rebuilt as a canonical WAV that
/// `hound` reads: chunks of odd size and placeholder `data` sizes are resolved, and a PCM or float
/// `fmt ` of a form hound refuses is cut to its 16-byte core (PCM: any size but 16, 18 and 40, and an
/// 18- or 40-byte one of other than 8, 16 or 24 bits; float: any size but 16, and 18 with a zero
/// `cbSize`); other chunks before `data` are left out. `None` when the bytes are not such a file, or
/// when they are already canonical (`fmt ` then `data`: rebuilding would change nothing), or when
/// `data` claims more than the file holds.
pub fn canonical_riff(bytes: &[u8]) -> Option<Vec<u8>> {
    let chunks = walk_riff(bytes)?;
    if chunks.declared.is_some() {
        return None;
    }
    let (raw, data) = (chunks.fmt, chunks.data);
    let size = raw.len();
    let cut = match u16_at(raw, 0) {
        Some(1) => {
            let bits = u16_at(raw, 14);
            (size > 16 && size != 18 && size != 40)
                || ((size == 18 || size == 40) && !matches!(bits, Some(8 | 16 | 24)))
        }
        Some(3) => size > 16 && !(size == 18 && u16_at(raw, 16) == Some(0)),
        _ => false,
    };
    let fmt = if cut { &raw[..16] } else { raw };
    if !(cut || chunks.irregular || chunks.other_chunks) {
        return None;
    }
    let pad = |n: usize| n % 2;
    let total = 4 + 8 + fmt.len() + pad(fmt.len()) + 8 + data.len() + pad(data.len());
    let mut out = Vec::with_capacity(8 + total);
    out.extend_from_slice(b"RIFF");
    out.extend_from_slice(&u32::try_from(total).ok()?.to_le_bytes());
    out.extend_from_slice(b"WAVE");
    for (id, body) in [(b"fmt ", fmt), (b"data", data)] {
        out.extend_from_slice(id);
        out.extend_from_slice(&u32::try_from(body.len()).ok()?.to_le_bytes());
        out.extend_from_slice(body);
        if pad(body.len()) == 1 {
            out.push(0);
        }
    }
    Some(out)
}

/// The error for a WAV whose `fmt ` chunk names an encoding other than PCM or float (ADPCM, A-law,
/// µ-law, MP3 in WAV, …), which hound reports only as an ill-formed or unsupported file.
fn encoding_error(path: &Path, bytes: &[u8]) -> Option<AudioError> {
    let tag = u16_at(walk_riff(bytes)?.fmt, 0)?;
    let name = match tag {
        1 | 3 | 0xFFFE => return None,
        2 => "Microsoft ADPCM",
        6 => "A-law",
        7 => "µ-law",
        0x11 => "IMA ADPCM",
        0x31 => "GSM 6.10",
        0x50 => "MPEG",
        0x55 => "MP3",
        _ => "of an unknown encoding",
    };
    Some(AudioError::Encoding {
        path: path.to_path_buf(),
        tag,
        name,
    })
}

/// The sub-format GUID of IEEE float samples in a WAVE_FORMAT_EXTENSIBLE `fmt ` chunk
/// (KSDATAFORMAT_SUBTYPE_IEEE_FLOAT, 00000003-0000-0010-8000-00aa00389b71, as stored).
const SUBTYPE_IEEE_FLOAT: [u8; 16] = [
    0x03, 0, 0, 0, 0, 0, 0x10, 0, 0x80, 0, 0, 0xaa, 0, 0x38, 0x9b, 0x71,
];

/// Decodes a WAV of 64-bit float samples, which `hound` does not read: the IEEE-float format tag
/// (3, as NumPy/SciPy's `wavfile.write` of a float64 array writes it) or WAVE_FORMAT_EXTENSIBLE with
/// the float sub-format (as ffmpeg's `pcm_f64le` and libsndfile's `DOUBLE` write it). `None` when the
/// bytes are not such a file.
fn decode_f64(path: &Path, bytes: &[u8]) -> Option<Result<Audio, AudioError>> {
    let chunks = walk_riff(bytes)?;
    let fmt = chunks.fmt;
    let is_float = match u16_at(fmt, 0)? {
        3 => true,
        0xFFFE => fmt.get(24..40) == Some(&SUBTYPE_IEEE_FLOAT[..]),
        _ => false,
    };
    if !is_float || u16_at(fmt, 14)? != 64 {
        return None;
    }
    let channels = u16_at(fmt, 2)?;
    let rate_hz = u32_at(fmt, 4)?;
    let align = u16_at(fmt, 12)?;
    let not_wav = |reason: String| {
        Some(Err(AudioError::NotWav {
            path: path.to_path_buf(),
            reason,
        }))
    };
    if channels == 0 {
        return not_wav("the format chunk gives 0 channels".into());
    }
    if align as usize != 8 * channels as usize {
        return not_wav(format!(
            "the format chunk gives {align} bytes per frame, but {channels} channel(s) of 64-bit floats take {}",
            8 * channels as usize
        ));
    }
    if let Some(declared) = chunks.declared {
        return Some(Err(AudioError::Truncated {
            path: path.to_path_buf(),
            samples_read: chunks.data.len() / 8,
            reason: format!(
                "the data chunk declares {declared} bytes, the file holds {} (whole frames)",
                chunks.data.len()
            ),
        }));
    }
    if let Err(e) = check_rate(path, rate_hz) {
        return Some(Err(e));
    }
    let channels = channels as usize;
    let mut interleaved = Vec::with_capacity(chunks.data.len() / 8);
    for (i, b) in chunks.data.chunks_exact(8).enumerate() {
        let v = f64::from_le_bytes(b.try_into().ok()?);
        // A double beyond f32's range (not one that rounds to f32::MAX) becomes ±inf as f32.
        if !(v as f32).is_finite() {
            return Some(Err(non_finite(path, rate_hz, channels, i, v)));
        }
        interleaved.push(v as f32);
    }
    Some(finish(path, rate_hz, channels, interleaved))
}

fn check_rate(path: &Path, rate_hz: u32) -> Result<(), AudioError> {
    if (MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&rate_hz) {
        Ok(())
    } else {
        Err(AudioError::SampleRate {
            path: path.to_path_buf(),
            rate_hz,
        })
    }
}

/// The error for interleaved sample `i` (`value`) of a float WAV.
fn non_finite(path: &Path, rate_hz: u32, channels: usize, i: usize, value: f64) -> AudioError {
    AudioError::NonFinite {
        path: path.to_path_buf(),
        sample: i / channels,
        seconds: (i / channels) as f64 / rate_hz as f64,
        channel: i % channels,
        value,
    }
}

/// Checks the decoded samples and downmixes them to mono.
fn finish(
    path: &Path,
    rate_hz: u32,
    channels: usize,
    interleaved: Vec<f32>,
) -> Result<Audio, AudioError> {
    if let Some(i) = interleaved.iter().position(|v| !v.is_finite()) {
        return Err(non_finite(
            path,
            rate_hz,
            channels,
            i,
            interleaved[i] as f64,
        ));
    }
    let frames = interleaved.len() / channels;
    if frames == 0 {
        return Err(AudioError::Empty {
            path: path.to_path_buf(),
        });
    }
    let samples = if channels == 1 {
        interleaved
    } else {
        interleaved
            .chunks_exact(channels)
            // Summed in f64: channels near f32's limit would overflow to inf in f32.
            .map(|c| (c.iter().map(|&v| v as f64).sum::<f64>() / channels as f64) as f32)
            .collect()
    };
    Ok(Audio {
        sample_rate_hz: rate_hz,
        samples,
    })
}

fn decode<R: std::io::Read>(path: &Path, reader: hound::WavReader<R>) -> Result<Audio, AudioError> {
    let spec = reader.spec();
    check_rate(path, spec.sample_rate)?;
    let channels = spec.channels.max(1) as usize;
    let interleaved: Vec<f32> = match (spec.sample_format, spec.bits_per_sample) {
        (hound::SampleFormat::Float, 32) => collect(path, reader.into_samples::<f32>(), |s| s)?,
        (hound::SampleFormat::Int, bits @ 1..=32) => {
            let scale = 1.0 / (1u64 << (bits - 1)) as f64;
            collect(path, reader.into_samples::<i32>(), |s| {
                (s as f64 * scale) as f32
            })?
        }
        (fmt, bits) => {
            return Err(AudioError::Unsupported {
                path: path.to_path_buf(),
                bits,
                format: match fmt {
                    hound::SampleFormat::Float => "float",
                    hound::SampleFormat::Int => "integer",
                },
            });
        }
    };
    finish(path, spec.sample_rate, channels, interleaved)
}

fn collect<S, I: Iterator<Item = Result<S, hound::Error>>>(
    path: &Path,
    it: I,
    conv: impl Fn(S) -> f32,
) -> Result<Vec<f32>, AudioError> {
    // The hint is the size the header declares (a streaming placeholder says 4 GB): reserve at most
    // 4 Mi samples ahead and let the vector grow with what is really read.
    let (lo, _) = it.size_hint();
    let mut out = Vec::with_capacity(lo.min(1 << 22));
    for s in it {
        match s {
            Ok(v) => out.push(conv(v)),
            // Running out of bytes is a truncated file; anything else (a sample layout hound cannot
            // decode, such as a frame size that does not fit the channels) is the header's fault.
            Err(hound::Error::IoError(io)) => {
                return Err(AudioError::Truncated {
                    path: path.to_path_buf(),
                    samples_read: out.len(),
                    reason: io.to_string(),
                });
            }
            Err(e) => {
                return Err(AudioError::NotWav {
                    path: path.to_path_buf(),
                    reason: format!("{e} (after {} samples)", out.len()),
                });
            }
        }
    }
    Ok(out)
}

/// Input chunk of the resampler (frames); any size works, this one keeps the FFTs small.
const RESAMPLE_CHUNK: usize = 1024;

/// Resamples to `to_hz` with an anti-aliasing low-pass at the lower of the two Nyquist frequencies
/// (`rubato::FftFixedIn`, which designs a windowed-sinc filter for the exact rational ratio). The output has
/// `round(n · to / from)` samples and is time-aligned with the input to within one input sample (the
/// resampler's whole-sample delay is removed; a fraction of a sample remains, e.g. 11 µs for 44.1→16 kHz).
/// The same rate returns a copy.
pub fn resample(audio: &Audio, to_hz: u32) -> Result<Audio, AudioError> {
    use rubato::Resampler;
    let from_hz = audio.sample_rate_hz;
    if from_hz == to_hz {
        return Ok(audio.clone());
    }
    let err = |reason: String| AudioError::Resample {
        from_hz,
        to_hz,
        reason,
    };
    if from_hz == 0 || to_hz == 0 {
        return Err(err("sample rates must be positive".into()));
    }
    let n = audio.samples.len();
    let expected = ((n as u128 * to_hz as u128 + from_hz as u128 / 2) / from_hz as u128) as usize;
    let mut r =
        rubato::FftFixedIn::<f64>::new(from_hz as usize, to_hz as usize, RESAMPLE_CHUNK, 1, 1)
            .map_err(|e| err(e.to_string()))?;
    let delay = r.output_delay();
    let input: Vec<f64> = audio.samples.iter().map(|&s| s as f64).collect();
    let mut out: Vec<f64> = Vec::with_capacity(expected + delay + 2 * RESAMPLE_CHUNK);
    let mut pos = 0;
    let mut flushes = 0;
    while out.len() < expected + delay {
        let need = r.input_frames_next();
        let chunk = if pos + need <= n {
            let c = r.process(&[&input[pos..pos + need]], None);
            pos += need;
            c
        } else {
            let tail = &input[pos.min(n)..];
            pos = n;
            flushes += 1;
            if flushes > 64 {
                return Err(err("the resampler stopped producing output".into()));
            }
            if tail.is_empty() {
                r.process_partial::<&[f64]>(None, None)
            } else {
                r.process_partial(Some(&[tail]), None)
            }
        }
        .map_err(|e| err(e.to_string()))?;
        if let Some(c) = chunk.first() {
            out.extend_from_slice(c);
        }
    }
    Ok(Audio {
        sample_rate_hz: to_hz,
        samples: out[delay..delay + expected]
            .iter()
            .map(|&v| v as f32)
            .collect(),
    })
}

impl Audio {
    /// This audio at `rate_hz` (see [`resample`]).
    pub fn resampled(&self, rate_hz: u32) -> Result<Audio, AudioError> {
        resample(self, rate_hz)
    }
}

/// Writes mono 16-bit PCM WAV atomically. Samples are clipped to `[-1, 1]`.
pub fn write_wav(path: &Path, audio: &Audio) -> Result<(), FileError> {
    let spec = hound::WavSpec {
        channels: 1,
        sample_rate: audio.sample_rate_hz,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut bytes = std::io::Cursor::new(Vec::with_capacity(audio.samples.len() * 2 + 44));
    {
        let mut w = hound::WavWriter::new(&mut bytes, spec)
            .map_err(|e| FileError::new("encoding", path, std::io::Error::other(e)))?;
        for &s in &audio.samples {
            let v = (s.clamp(-1.0, 1.0) * 32767.0).round() as i16;
            w.write_sample(v)
                .map_err(|e| FileError::new("encoding", path, std::io::Error::other(e)))?;
        }
        w.finalize()
            .map_err(|e| FileError::new("encoding", path, std::io::Error::other(e)))?;
    }
    fsutil::atomic_write(path, &bytes.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_spec(
        path: &Path,
        spec: hound::WavSpec,
        frames: usize,
        value: impl Fn(usize, usize) -> f64,
    ) {
        let mut w = hound::WavWriter::create(path, spec).unwrap();
        for i in 0..frames {
            for c in 0..spec.channels as usize {
                let v = value(i, c);
                match spec.sample_format {
                    hound::SampleFormat::Float => w.write_sample(v as f32).unwrap(),
                    hound::SampleFormat::Int => {
                        let max = ((1i64 << (spec.bits_per_sample - 1)) - 1) as f64;
                        w.write_sample((v * max).round() as i32).unwrap()
                    }
                }
            }
        }
        w.finalize().unwrap();
    }

    /// A 16-bit PCM WAV built by hand: `fmt `, then `extra` chunks (id, body; odd bodies get their pad
    /// byte), then `data` with the declared size `data_size` (None: the true size).
    fn riff(
        rate: u32,
        channels: u16,
        samples: &[i16],
        extra: &[(&[u8; 4], &[u8])],
        data_size: Option<u32>,
    ) -> Vec<u8> {
        let mut body = Vec::new();
        body.extend_from_slice(b"WAVE");
        let mut chunk = |id: &[u8; 4], b: &[u8], size: u32, pad: bool| {
            body.extend_from_slice(id);
            body.extend_from_slice(&size.to_le_bytes());
            body.extend_from_slice(b);
            if pad && b.len() % 2 == 1 {
                body.push(0);
            }
        };
        let align = 2 * channels;
        let mut fmt = Vec::new();
        fmt.extend_from_slice(&1u16.to_le_bytes());
        fmt.extend_from_slice(&channels.to_le_bytes());
        fmt.extend_from_slice(&rate.to_le_bytes());
        fmt.extend_from_slice(&(rate * align as u32).to_le_bytes());
        fmt.extend_from_slice(&align.to_le_bytes());
        fmt.extend_from_slice(&16u16.to_le_bytes());
        chunk(b"fmt ", &fmt, 16, true);
        for (id, b) in extra {
            chunk(id, b, b.len() as u32, true);
        }
        let data: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
        chunk(
            b"data",
            &data,
            data_size.unwrap_or(data.len() as u32),
            false,
        );
        let mut out = b"RIFF".to_vec();
        out.extend_from_slice(&(body.len() as u32).to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// Writes the true RIFF size into a hand-built file after its chunks were changed.
    fn set_riff_size(bytes: &mut [u8]) {
        let size = (bytes.len() - 8) as u32;
        bytes[4..8].copy_from_slice(&size.to_le_bytes());
    }

    /// ADPCM or A-law samples are named as such, with what is read instead (hound said "ill-formed" or
    /// "not supported").
    #[test]
    fn a_compressed_encoding_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let samples: Vec<i16> = (0..800).map(|i| (i % 50) as i16).collect();
        for (tag, extra, name) in [
            (
                2u16,
                &[(b"fact", &[0u8, 4, 0, 0][..])][..],
                "Microsoft ADPCM",
            ),
            (6, &[][..], "A-law"),
            (0x1234, &[][..], "unknown encoding"),
        ] {
            let mut bytes = riff(16_000, 1, &samples, extra, None);
            bytes[20..22].copy_from_slice(&tag.to_le_bytes());
            let path = dir.path().join(format!("tag{tag}.wav"));
            std::fs::write(&path, &bytes).unwrap();
            let e = load_wav(&path).unwrap_err();
            assert!(matches!(e, AudioError::Encoding { .. }), "{tag}: {e}");
            let e = e.to_string();
            assert!(
                e.contains(name) && e.contains(&format!("tag{tag}.wav")) && e.contains("it reads"),
                "{e}"
            );
        }
    }

    #[test]
    fn an_odd_chunk_with_its_pad_byte_before_data_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("odd.wav");
        let samples: Vec<i16> = (0..1000).map(|i| ((i * 37) % 2001 - 1000) as i16).collect();
        let bytes = riff(
            16_000,
            1,
            &samples,
            &[(b"LIST", b"INFOabc"), (b"junk", b"x")],
            None,
        );
        std::fs::write(&path, &bytes).unwrap();
        let a = load_wav(&path).unwrap();
        assert_eq!(a.sample_rate_hz, 16_000);
        assert_eq!(a.samples.len(), 1000);
        for (got, want) in a.samples.iter().zip(&samples) {
            assert_eq!(*got, *want as f32 / 32768.0);
        }
        // The same chunks at even sizes read the same (hound skips them); `fmt ` then `data` alone is
        // canonical already.
        let even = riff(16_000, 1, &samples, &[(b"LIST", b"INFOab")], None);
        std::fs::write(&path, &even).unwrap();
        assert_eq!(load_wav(&path).unwrap(), a);
        assert!(canonical_riff(&riff(16_000, 1, &samples, &[], None)).is_none());
        // An 8-byte `fact` (its sample count and 4 more bytes), which hound misreads, is skipped.
        let fact = riff(
            16_000,
            1,
            &samples,
            &[(b"fact", &[232, 3, 0, 0, 0, 0, 0, 0])],
            None,
        );
        std::fs::write(&path, &fact).unwrap();
        assert_eq!(load_wav(&path).unwrap(), a);
    }

    #[test]
    fn a_streamed_data_size_reads_to_the_end_in_whole_frames() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stream.wav");
        // Stereo, 301 frames, then one stray byte: read as 301 frames (the stray byte dropped).
        let samples: Vec<i16> = (0..602)
            .map(|i| if i % 2 == 0 { 1000 } else { 3000 })
            .collect();
        // ffmpeg writing to a pipe puts 0xFFFFFFFF in both sizes; some writers put 0.
        for (size, riff_size) in [
            (0xFFFF_FFFFu32, None),
            (0xFFFF_FFFF, Some(0xFFFF_FFFFu32)),
            (0, Some(0)),
        ] {
            let mut bytes = riff(8_000, 2, &samples, &[], Some(size));
            if let Some(r) = riff_size {
                bytes[4..8].copy_from_slice(&r.to_le_bytes());
            }
            bytes.push(7);
            std::fs::write(&path, &bytes).unwrap();
            let a = load_wav(&path).unwrap_or_else(|e| panic!("size {size:#x}: {e}"));
            assert_eq!(a.samples.len(), 301, "size {size:#x}");
            assert!(a.samples.iter().all(|&v| v == 2000.0 / 32768.0));
        }
    }

    #[test]
    fn an_empty_data_chunk_before_other_chunks_stays_empty() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.wav");
        // `data` of size 0, then a 4000-byte `id3 ` chunk, with a true RIFF size: no samples, not the
        // tag read as sound.
        let mut bytes = riff(16_000, 1, &[], &[], None);
        bytes.extend_from_slice(b"id3 ");
        bytes.extend_from_slice(&4000u32.to_le_bytes());
        bytes.extend(std::iter::repeat_n(0x55u8, 4000));
        set_riff_size(&mut bytes);
        std::fs::write(&path, &bytes).unwrap();
        let e = load_wav(&path).unwrap_err();
        assert!(matches!(e, AudioError::Empty { .. }), "{e}");
    }

    #[test]
    fn a_float_wav_with_a_nan_or_infinite_sample_is_refused_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        for (bad, name) in [(f32::NAN, "nan.wav"), (f32::INFINITY, "inf.wav")] {
            let path = dir.path().join(name);
            let spec = hound::WavSpec {
                channels: 2,
                sample_rate: 16_000,
                bits_per_sample: 32,
                sample_format: hound::SampleFormat::Float,
            };
            let mut w = hound::WavWriter::create(&path, spec).unwrap();
            for i in 0..8_000 {
                w.write_sample(0.1f32).unwrap();
                w.write_sample(if i == 4_000 { bad } else { -0.1f32 })
                    .unwrap();
            }
            w.finalize().unwrap();
            let e = load_wav(&path).unwrap_err();
            let msg = e.to_string();
            assert!(
                matches!(
                    e,
                    AudioError::NonFinite {
                        sample: 4_000,
                        channel: 1,
                        ..
                    }
                ),
                "{msg}"
            );
            assert!(msg.contains(name) && msg.contains("0.250 s"), "{msg}");
        }
    }

    /// A WAV of 64-bit float samples laid out as SciPy's `wavfile.write` writes a float64 array
    /// (format tag 3, an 18-byte `fmt ` with `cbSize` 0, then a `fact` chunk), or with
    /// `extensible` as ffmpeg's `pcm_f64le` does (tag 0xFFFE, 40 bytes, the IEEE-float GUID).
    fn float64_wav(extensible: bool, channels: u16, rate: u32, interleaved: &[f64]) -> Vec<u8> {
        let align = 8 * channels;
        let mut fmt = Vec::new();
        fmt.extend_from_slice(&(if extensible { 0xFFFEu16 } else { 3 }).to_le_bytes());
        fmt.extend_from_slice(&channels.to_le_bytes());
        fmt.extend_from_slice(&rate.to_le_bytes());
        fmt.extend_from_slice(&(rate * align as u32).to_le_bytes());
        fmt.extend_from_slice(&align.to_le_bytes());
        fmt.extend_from_slice(&64u16.to_le_bytes());
        if extensible {
            fmt.extend_from_slice(&22u16.to_le_bytes());
            fmt.extend_from_slice(&64u16.to_le_bytes());
            fmt.extend_from_slice(&3u32.to_le_bytes());
            fmt.extend_from_slice(&SUBTYPE_IEEE_FLOAT);
        } else {
            fmt.extend_from_slice(&0u16.to_le_bytes());
        }
        let frames = (interleaved.len() / channels as usize) as u32;
        let data: Vec<u8> = interleaved.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut out = b"RIFF\0\0\0\0WAVE".to_vec();
        for (id, body) in [
            (b"fmt ", fmt),
            (b"fact", frames.to_le_bytes().to_vec()),
            (b"data", data),
        ] {
            out.extend_from_slice(id);
            out.extend_from_slice(&(body.len() as u32).to_le_bytes());
            out.extend_from_slice(&body);
        }
        set_riff_size(&mut out);
        out
    }

    #[test]
    fn a_64_bit_float_wav_is_read_in_both_layouts() {
        let dir = tempfile::tempdir().unwrap();
        // Stereo; the left channel reaches 1.5 (a float WAV may exceed full scale).
        let left = |i: usize| 1.5 * (i as f64 * 0.01).sin();
        let right = |i: usize| -0.25 + 1e-9 * i as f64;
        let interleaved: Vec<f64> = (0..3_000).flat_map(|i| [left(i), right(i)]).collect();
        for extensible in [false, true] {
            let path = dir.path().join(format!("f64-{extensible}.wav"));
            std::fs::write(&path, float64_wav(extensible, 2, 22_050, &interleaved)).unwrap();
            let a = load_wav(&path).unwrap_or_else(|e| panic!("extensible {extensible}: {e}"));
            assert_eq!(a.sample_rate_hz, 22_050);
            assert_eq!(a.samples.len(), 3_000);
            for i in [0, 1, 157, 2_999] {
                let want = (left(i) as f32 + right(i) as f32) / 2.0;
                assert_eq!(a.samples[i], want, "extensible {extensible}, frame {i}");
            }
        }
    }

    #[test]
    fn samples_near_the_f32_limit_survive_the_downmix() {
        let dir = tempfile::tempdir().unwrap();
        // Two equal channels at 3e38 (finite as f32; their f32 sum is not), and f32::MAX itself,
        // which a double rounds to: all read, and the mix is the channel.
        let v = [3e38, 3e38, f32::MAX as f64, f32::MAX as f64, -3e38, -3e38];
        let path = dir.path().join("big.wav");
        std::fs::write(&path, float64_wav(false, 2, 8_000, &v)).unwrap();
        let a = load_wav(&path).unwrap();
        assert_eq!(a.samples, vec![3e38f32, f32::MAX, -3e38f32]);
        // Beyond f32's range: refused, with the value.
        let path = dir.path().join("beyond.wav");
        std::fs::write(&path, float64_wav(false, 1, 8_000, &[0.0, 3.5e38])).unwrap();
        let e = load_wav(&path).unwrap_err().to_string();
        assert!(e.contains("3.5e38") && e.contains("range"), "{e}");
    }

    #[test]
    fn a_64_bit_float_wav_with_a_bad_sample_header_or_size_is_refused_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let good: Vec<f64> = (0..2_000).map(|i| (i as f64 * 0.02).sin() * 0.5).collect();
        // NaN, ±inf, and a finite double beyond f32's range (it would become inf as f32).
        for (k, bad) in [f64::NAN, f64::NEG_INFINITY, 1e300].into_iter().enumerate() {
            let mut v = good.clone();
            v[1_201] = bad;
            let path = dir.path().join(format!("bad{k}.wav"));
            std::fs::write(&path, float64_wav(k == 1, 2, 8_000, &v)).unwrap();
            let e = load_wav(&path).unwrap_err();
            let msg = e.to_string();
            assert!(
                matches!(
                    e,
                    AudioError::NonFinite {
                        sample: 600,
                        channel: 1,
                        ..
                    }
                ),
                "{msg}"
            );
            assert!(
                msg.contains(&format!("bad{k}.wav")) && msg.contains("0.075 s"),
                "{msg}"
            );
        }
        // The data chunk cut short: truncated, as for the formats hound reads.
        let mut bytes = float64_wav(false, 1, 8_000, &good);
        bytes.truncate(bytes.len() - 100);
        let path = dir.path().join("cut.wav");
        std::fs::write(&path, &bytes).unwrap();
        let e = load_wav(&path).unwrap_err();
        assert!(matches!(e, AudioError::Truncated { .. }), "{e}");
        assert!(e.to_string().contains("declares 16000 bytes"), "{e}");
        // A frame size that is not 8 bytes per channel.
        let mut bytes = float64_wav(false, 1, 8_000, &good);
        bytes[32..34].copy_from_slice(&4u16.to_le_bytes());
        let path = dir.path().join("align.wav");
        std::fs::write(&path, &bytes).unwrap();
        let e = load_wav(&path).unwrap_err();
        assert!(e.to_string().contains("4 bytes per frame"), "{e}");
        // A bad sample rate is named as for the other formats, in both layouts (hound reads the
        // extensible header, this module's decoder the tag-3 one).
        for extensible in [false, true] {
            let mut bytes = float64_wav(extensible, 1, 8_000, &good);
            bytes[24..28].copy_from_slice(&10u32.to_le_bytes());
            let path = dir.path().join(format!("rate-{extensible}.wav"));
            std::fs::write(&path, &bytes).unwrap();
            let e = load_wav(&path).unwrap_err();
            assert!(
                matches!(e, AudioError::SampleRate { rate_hz: 10, .. }),
                "{e}"
            );
        }
    }

    /// The peer: ffmpeg converts 16-bit WAVs (mono and stereo) to 64-bit float (`pcm_f64le`, which it
    /// writes as WAVE_FORMAT_EXTENSIBLE with a `fact` and a `LIST` chunk). Every 16-bit value is exact
    /// in a double and in a float, so each pair of files must read to the same samples.
    #[test]
    fn an_ffmpeg_pcm_f64le_file_reads_as_its_16_bit_source() {
        let ok = std::process::Command::new("ffmpeg")
            .arg("-version")
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            eprintln!("skipping: ffmpeg is not installed (scripts/deps installs it)");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        for channels in [1u16, 2] {
            let src = dir.path().join(format!("src{channels}.wav"));
            let spec = hound::WavSpec {
                channels,
                sample_rate: 16_000,
                bits_per_sample: 16,
                sample_format: hound::SampleFormat::Int,
            };
            write_spec(&src, spec, 16_000, |i, c| {
                let t = i as f64;
                (t * 0.031 * (c + 1) as f64).sin() * 0.6 + (t * 0.0007).cos() * 0.3
            });
            let out = dir.path().join(format!("f64-{channels}.wav"));
            let status = std::process::Command::new("ffmpeg")
                .args(["-hide_banner", "-loglevel", "error", "-y", "-i"])
                .arg(&src)
                .args(["-c:a", "pcm_f64le"])
                .arg(&out)
                .status()
                .unwrap();
            assert!(status.success());
            let bytes = std::fs::read(&out).unwrap();
            assert_eq!(
                u16::from_le_bytes([bytes[20], bytes[21]]),
                0xFFFE,
                "layout changed"
            );
            let want = load_wav(&src).unwrap();
            let got = load_wav(&out).unwrap_or_else(|e| panic!("{channels} channel(s): {e}"));
            assert!(got == want, "{channels} channel(s): the samples differ");
        }
    }

    #[test]
    fn a_32_bit_pcm_in_an_18_or_40_byte_format_chunk_is_read() {
        // hound takes an 18- or 40-byte PCM `fmt ` only for 8, 16 and 24 bits.
        for extra in [2usize, 24] {
            pcm32_with_fmt_bytes(extra);
        }
    }

    fn pcm32_with_fmt_bytes(extra: usize) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pcm32ex.wav");
        let samples: Vec<i32> = (0..500).map(|i| (i - 250) * 8_000_000).collect();
        let mut fmt = Vec::new();
        fmt.extend_from_slice(&1u16.to_le_bytes());
        fmt.extend_from_slice(&1u16.to_le_bytes());
        fmt.extend_from_slice(&16_000u32.to_le_bytes());
        fmt.extend_from_slice(&64_000u32.to_le_bytes());
        fmt.extend_from_slice(&4u16.to_le_bytes());
        fmt.extend_from_slice(&32u16.to_le_bytes());
        fmt.extend(std::iter::repeat_n(0u8, extra));
        let data: Vec<u8> = samples.iter().flat_map(|v| v.to_le_bytes()).collect();
        let mut bytes = b"RIFF\0\0\0\0WAVE".to_vec();
        for (id, body) in [(b"fmt ", fmt), (b"data", data)] {
            bytes.extend_from_slice(id);
            bytes.extend_from_slice(&(body.len() as u32).to_le_bytes());
            bytes.extend_from_slice(&body);
        }
        set_riff_size(&mut bytes);
        std::fs::write(&path, &bytes).unwrap();
        assert!(
            hound::WavReader::open(&path).is_err(),
            "hound reads it now ({extra})"
        );
        let a = load_wav(&path).unwrap();
        assert_eq!(a.samples.len(), 500);
        assert_eq!(
            a.samples[499],
            (249.0 * 8_000_000.0 / 2_147_483_648.0) as f32
        );
    }

    #[test]
    fn a_pcm_format_chunk_of_odd_size_is_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fmt17.wav");
        let samples: Vec<i16> = (0..400).map(|i| (i * 50 - 10_000) as i16).collect();
        let mut bytes = riff(16_000, 1, &samples, &[], None);
        // `fmt ` at 12: size 16 -> 17, one extra byte and its pad after the 16-byte core.
        bytes[16..20].copy_from_slice(&17u32.to_le_bytes());
        bytes.splice(36..36, [0u8, 0u8]);
        set_riff_size(&mut bytes);
        std::fs::write(&path, &bytes).unwrap();
        let a = load_wav(&path).unwrap();
        assert_eq!(a.samples.len(), 400);
        assert_eq!(a.samples[399], samples[399] as f32 / 32768.0);
    }

    #[test]
    fn a_file_that_is_not_riff_is_refused_without_the_rebuild() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("video.mp4");
        std::fs::write(&path, b"\0\0\0\x18ftypmp42 and not a WAV at all").unwrap();
        assert!(!starts_as_wave(&path));
        let e = load_wav(&path).unwrap_err();
        assert!(matches!(e, AudioError::NotWav { .. }), "{e}");
    }

    #[test]
    fn a_data_chunk_longer_than_the_file_is_still_truncated() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cut.wav");
        let samples = vec![100i16; 500];
        // Declares 2000 bytes of data, holds 1000; with an odd chunk before it, so the rebuild is tried.
        let bytes = riff(16_000, 1, &samples, &[(b"LIST", b"abc")], Some(2000));
        std::fs::write(&path, &bytes).unwrap();
        let e = load_wav(&path).unwrap_err();
        assert!(
            matches!(e, AudioError::NotWav { .. } | AudioError::Truncated { .. }),
            "{e}"
        );
        assert!(e.to_string().contains("cut.wav"), "{e}");
    }

    #[test]
    fn a_sample_layout_hound_cannot_decode_is_not_called_truncated() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("align4.wav");
        let samples = vec![100i16; 500];
        let mut bytes = riff(16_000, 1, &samples, &[], None);
        // 16-bit mono in 4-byte frames (byte rate to match, so the header itself is consistent).
        bytes[28..32].copy_from_slice(&64_000u32.to_le_bytes());
        bytes[32..34].copy_from_slice(&4u16.to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let e = load_wav(&path).unwrap_err();
        assert!(matches!(e, AudioError::NotWav { .. }), "{e}");
        assert!(!e.to_string().contains("truncated"), "{e}");
    }

    #[test]
    fn reads_every_bit_depth_and_downmixes() {
        let dir = tempfile::tempdir().unwrap();
        for (bits, fmt) in [
            (8, hound::SampleFormat::Int),
            (16, hound::SampleFormat::Int),
            (24, hound::SampleFormat::Int),
            (32, hound::SampleFormat::Int),
            (32, hound::SampleFormat::Float),
        ] {
            let p = dir.path().join(format!("t{bits}{fmt:?}.wav"));
            let spec = hound::WavSpec {
                channels: 2,
                sample_rate: 22_050,
                bits_per_sample: bits,
                sample_format: fmt,
            };
            write_spec(&p, spec, 100, |i, c| {
                if c == 0 { 0.5 } else { -0.25 + 0.0 * i as f64 }
            });
            let a = load_wav(&p).unwrap();
            assert_eq!(a.sample_rate_hz, 22_050);
            assert_eq!(a.samples.len(), 100);
            let tol = if bits == 8 { 0.02 } else { 1e-4 };
            assert!(
                (a.samples[10] - 0.125).abs() < tol,
                "{bits} {fmt:?}: {}",
                a.samples[10]
            );
        }
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let junk = dir.path().join("junk.wav");
        std::fs::write(&junk, b"this is not a wav file at all").unwrap();
        let e = load_wav(&junk).unwrap_err().to_string();
        assert!(e.contains("junk.wav"), "{e}");

        let missing = dir.path().join("missing.wav");
        let e = load_wav(&missing).unwrap_err().to_string();
        assert!(e.contains("missing.wav"), "{e}");

        let empty = dir.path().join("empty.wav");
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: 16_000,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        write_spec(&empty, spec, 0, |_, _| 0.0);
        assert!(matches!(load_wav(&empty), Err(AudioError::Empty { .. })));

        let trunc = dir.path().join("trunc.wav");
        write_spec(&trunc, spec, 1000, |i, _| (i as f64 * 0.01).sin());
        let bytes = std::fs::read(&trunc).unwrap();
        std::fs::write(&trunc, &bytes[..bytes.len() - 1001]).unwrap();
        let e = load_wav(&trunc).unwrap_err();
        assert!(e.to_string().contains("trunc.wav"), "{e}");

        // A header claiming 2 GHz (32 KB of samples): refused before any window is sized from it.
        for (rate, name) in [(2_000_000_000, "fast.wav"), (1, "slow.wav")] {
            let p = dir.path().join(name);
            write_spec(
                &p,
                hound::WavSpec {
                    sample_rate: rate,
                    ..spec
                },
                16_000,
                |_, _| 0.0,
            );
            let e = load_wav(&p).unwrap_err().to_string();
            assert!(e.contains(name) && e.contains("sample rate"), "{e}");
        }
    }

    fn sine(rate_hz: u32, freq_hz: f64, n: usize) -> Audio {
        Audio {
            sample_rate_hz: rate_hz,
            samples: (0..n)
                .map(|i| {
                    (0.5 * (2.0 * std::f64::consts::PI * freq_hz * i as f64 / rate_hz as f64).sin())
                        as f32
                })
                .collect(),
        }
    }

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|&v| (v as f64).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn resampler_keeps_the_passband_in_time_and_attenuates_above_the_new_nyquist() {
        // 1 kHz at 44.1 kHz -> 16 kHz: same amplitude, time-aligned within one input sample, length scaled.
        let a = sine(44_100, 1000.0, 44_100);
        let b = resample(&a, 16_000).unwrap();
        assert_eq!(b.sample_rate_hz, 16_000);
        assert_eq!(b.samples.len(), 16_000);
        let w = 2.0 * std::f64::consts::PI * 1000.0 / 16_000.0;
        let (mut s, mut c) = (0.0, 0.0);
        for i in 500..15_500 {
            s += b.samples[i] as f64 * (w * i as f64).sin() / 7500.0;
            c += b.samples[i] as f64 * (w * i as f64).cos() / 7500.0;
        }
        let amplitude = s.hypot(c);
        let lead_s = c.atan2(s) / (2.0 * std::f64::consts::PI * 1000.0);
        assert!(
            (amplitude - 0.5).abs() < 1e-3,
            "passband amplitude {amplitude}"
        );
        assert!(lead_s.abs() < 1.0 / 44_100.0, "misaligned by {lead_s} s");
        // 11 kHz is above the new Nyquist (8 kHz): a naive decimator would alias it to 5 kHz at full
        // amplitude; the anti-aliasing filter must remove it (< -60 dB).
        let hi = sine(44_100, 11_000.0, 44_100);
        let c = resample(&hi, 16_000).unwrap();
        let ratio = rms(&c.samples[500..15_500]) / rms(&hi.samples);
        assert!(
            ratio < 1e-3,
            "alias leaks at {:.1} dB",
            20.0 * ratio.log10()
        );
        // Upsampling keeps a tone too, and the same rate is a copy.
        let up = resample(&sine(8000, 440.0, 8000), 20_000).unwrap();
        assert_eq!(up.samples.len(), 20_000);
        assert!((rms(&up.samples[1000..19_000]) - 0.5 / 2f64.sqrt()).abs() < 0.01);
        assert_eq!(resample(&a, 44_100).unwrap(), a);
        // Very short input still works.
        let tiny = resample(&sine(44_100, 100.0, 3), 16_000).unwrap();
        assert_eq!(tiny.samples.len(), 1);
    }

    #[test]
    fn write_then_read_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("rt.wav");
        let a = Audio {
            sample_rate_hz: 16_000,
            samples: (0..1600).map(|i| (i as f32 * 0.05).sin() * 0.8).collect(),
        };
        write_wav(&p, &a).unwrap();
        let b = load_wav(&p).unwrap();
        assert_eq!(b.samples.len(), a.samples.len());
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert!((x - y).abs() < 1e-4);
        }
    }
}
