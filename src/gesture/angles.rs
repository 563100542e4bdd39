//! [`HeadAngles`]: a series of Euler angles (degrees) at a stated frame rate, and the one angle-CSV layout
//! every module reads and writes:
//!
//! ```text
//! # headgesture angles; rate_hz=30; convention: R = Rx(theta)*Ry(phi)*Rz(psi); theta=nod(x) phi=turn(y) psi=tilt(z); degrees
//! time_s,theta_deg,phi_deg,psi_deg
//! 0.000000,1.25,-3.5,0.75
//! ```
//! Extra columns after the four are allowed and ignored by [`HeadAngles::read_csv`]. Without a `rate_hz=`
//! comment the rate is inferred from the `time_s` column.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::fsutil::{self, FileError};

/// Euler angles `[θ, φ, ψ]` in degrees, one per frame, at `rate_hz`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeadAngles {
    pub rate_hz: f64,
    pub deg: Vec<[f64; 3]>,
}

#[derive(Debug, thiserror::Error)]
pub enum AngleError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error("{}: line {line}: {reason}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{}: no angle rows", path.display())]
    Empty { path: PathBuf },
    #[error("{}: cannot tell the frame rate: {reason}", path.display())]
    Rate { path: PathBuf, reason: String },
}

pub const CSV_HEADER: &str = "time_s,theta_deg,phi_deg,psi_deg";

/// The largest angle magnitude accepted (degrees). A head turns, nods and tilts well within ±180°;
/// 360° leaves room for unwrapped series, and anything beyond is a unit or parsing error that would
/// otherwise poison every statistic of the analysis (one 10^10° frame sets the model's angle range).
pub const MAX_ABS_ANGLE_DEG: f64 = 360.0;

/// The highest frame or sample rate any stream may have (Hz): far above any camera, tracker or
/// prosody frame rate, and low enough that durations and synthesis lengths computed from a rate stay
/// sane. Angle files, imported tables and saved models are all held to it, so a corpus that loads can
/// be analysed and its model loaded again.
pub const MAX_RATE_HZ: f64 = 100_000.0;
/// The lowest: one frame a second. Head motion sampled more sparsely is not motion any more, and a
/// `time_s` column in milliseconds read as seconds lands far below it.
pub const MIN_RATE_HZ: f64 = 1.0;

/// Frame rate from frame times: (n − 1) / span, snapped to an integer rate within 0.01 %; the times must
/// increase and be regular (every time within half a frame of `t₀ + k / rate`). Shared by the
/// headgesture layout (without a `rate_hz=` comment) and the importers.
pub fn rate_from_times(times: &[f64]) -> Result<f64, String> {
    rate_from_times_on_lines(times, None)
}

/// [`rate_from_times`], its errors naming the file line of each frame (`lines[k]` for frame `k`).
/// A file it refuses is named where it is irregular: at the first step far from the median step (a
/// gap or a jump), when there is one.
pub fn rate_from_times_on_lines(times: &[f64], lines: Option<&[usize]>) -> Result<f64, String> {
    let at = |k: usize| match lines.and_then(|l| l.get(k)) {
        Some(line) => format!("frame {k} (line {line})"),
        None => format!("frame {k}"),
    };
    if times.len() < 2 {
        return Err("fewer than two rows".into());
    }
    for (k, w) in times.windows(2).enumerate() {
        if w[1] <= w[0] {
            return Err(format!(
                "time does not increase: {} at {} s after {} at {} s",
                at(k + 1),
                w[1],
                at(k),
                w[0]
            ));
        }
    }
    // Only to say where a refused file is irregular: the first step more than half the median step
    // (the lower middle of an even count) away from it.
    let gap = || -> Option<String> {
        let mut steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        steps.sort_by(f64::total_cmp);
        let median = steps[(steps.len() - 1) / 2];
        times.windows(2).enumerate().find_map(|(k, w)| {
            let step = w[1] - w[0];
            ((step - median).abs() > 0.5 * median).then(|| {
                format!(
                    "irregular frame times: {} at {} s comes {} s after {} at {} s, where the \
                     median step is {} s (each row must be the next frame: a gap, a jump or a \
                     repeated stretch?)",
                    at(k + 1),
                    w[1],
                    short_number(step),
                    at(k),
                    w[0],
                    short_number(median)
                )
            })
        })
    };
    let span = times[times.len() - 1] - times[0];
    let raw = (times.len() - 1) as f64 / span;
    let snapped = raw.round();
    let rate = if snapped > 0.0 && ((raw - snapped) / snapped).abs() < 1e-4 {
        snapped
    } else {
        raw
    };
    if !rate_is_valid(rate) {
        return Err(gap().unwrap_or_else(|| {
            format!(
                "the times give {} Hz, outside the rates accepted ({MIN_RATE_HZ} to {MAX_RATE_HZ} \
                 Hz; is time in seconds?)",
                short_number(rate)
            )
        }));
    }
    let step = 1.0 / rate;
    for (k, t) in times.iter().enumerate() {
        let expected = times[0] + k as f64 * step;
        if (t - expected).abs() > 0.5 * step {
            return Err(gap().unwrap_or_else(|| {
                format!(
                    "irregular frame times: {} at {t} s, expected {expected:.4} s at {rate:.4} Hz \
                     (the steps drift)",
                    at(k)
                )
            }));
        }
    }
    Ok(rate)
}

/// A number for a message: plain when of ordinary size, in scientific notation otherwise.
pub fn short_number(x: f64) -> String {
    if x == 0.0 || (1e-3..1e7).contains(&x.abs()) {
        format!("{}", (x * 1e6).round() / 1e6)
    } else {
        format!("{x:.4e}")
    }
}

/// Whether `rate` is a usable frame rate: finite, within [`MIN_RATE_HZ`] and [`MAX_RATE_HZ`].
pub fn rate_is_valid(rate: f64) -> bool {
    rate.is_finite() && (MIN_RATE_HZ..=MAX_RATE_HZ).contains(&rate)
}

impl HeadAngles {
    pub fn new(rate_hz: f64, deg: Vec<[f64; 3]>) -> Self {
        Self { rate_hz, deg }
    }

    pub fn len(&self) -> usize {
        self.deg.len()
    }

    pub fn is_empty(&self) -> bool {
        self.deg.is_empty()
    }

    pub fn duration_s(&self) -> f64 {
        self.deg.len() as f64 / self.rate_hz
    }

    /// The header comment line (without newline) stating rate and convention.
    pub fn header_comment(&self) -> String {
        format!(
            "# headgesture angles; rate_hz={}; convention: R = Rx(theta)*Ry(phi)*Rz(psi); theta=nod(x) phi=turn(y) psi=tilt(z); degrees",
            self.rate_hz
        )
    }

    /// Writes the series in the shared CSV layout, atomically.
    pub fn write_csv(&self, path: &Path) -> Result<(), FileError> {
        fsutil::atomic_write_with(path, |w| {
            writeln!(w, "{}", self.header_comment())?;
            writeln!(w, "{CSV_HEADER}")?;
            for (k, e) in self.deg.iter().enumerate() {
                writeln!(
                    w,
                    "{:.6},{:.6},{:.6},{:.6}",
                    k as f64 / self.rate_hz,
                    e[0],
                    e[1],
                    e[2]
                )?;
            }
            Ok(())
        })
    }

    /// Reads the shared CSV layout.
    pub fn read_csv(path: &Path) -> Result<Self, AngleError> {
        let text = fsutil::read_to_string(path)?;
        Self::parse_csv(&text, path)
    }

    /// Parses the shared CSV layout from text; `path` is only used in error messages.
    pub fn parse_csv(text: &str, path: &Path) -> Result<Self, AngleError> {
        let perr = |line: usize, reason: String| AngleError::Parse {
            path: path.to_path_buf(),
            line,
            reason,
        };
        let mut rate_hz: Option<f64> = None;
        let mut times = Vec::new();
        let mut row_lines = Vec::new();
        let mut deg = Vec::new();
        let mut header_seen = false;
        // A UTF-8 byte-order mark (spreadsheet exports) is not part of the header.
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim();
            if line.is_empty() {
                continue;
            }
            if let Some(comment) = line.strip_prefix('#') {
                for part in comment.split(';') {
                    if let Some(v) = part.trim().strip_prefix("rate_hz=") {
                        let r: f64 = v
                            .trim()
                            .parse()
                            .map_err(|_| perr(line_no, format!("rate_hz={v} is not a number")))?;
                        if !rate_is_valid(r) {
                            return Err(perr(
                                line_no,
                                format!(
                                    "rate_hz={} must be within {MIN_RATE_HZ} and {MAX_RATE_HZ}",
                                    v.trim()
                                ),
                            ));
                        }
                        rate_hz = Some(r);
                    }
                }
                continue;
            }
            if !header_seen {
                let cols: Vec<&str> = line.split(',').map(str::trim).collect();
                if cols.len() < 4 || cols[..4] != ["time_s", "theta_deg", "phi_deg", "psi_deg"] {
                    return Err(perr(
                        line_no,
                        format!("expected the header `{CSV_HEADER}`, found `{line}`"),
                    ));
                }
                header_seen = true;
                continue;
            }
            let mut vals = [0.0f64; 4];
            let mut fields = line.split(',');
            for (c, name) in ["time_s", "theta_deg", "phi_deg", "psi_deg"]
                .iter()
                .enumerate()
            {
                let f = fields
                    .next()
                    .ok_or_else(|| perr(line_no, format!("missing column {name}")))?
                    .trim();
                let v: f64 = f
                    .parse()
                    .map_err(|_| perr(line_no, format!("{name} `{f}` is not a number")))?;
                if !v.is_finite() {
                    return Err(perr(line_no, format!("{name} is not finite")));
                }
                if c > 0 && v.abs() > MAX_ABS_ANGLE_DEG {
                    return Err(perr(
                        line_no,
                        format!(
                            "{name} = {} is not a head angle in degrees (at most \
                             {MAX_ABS_ANGLE_DEG}° either way)",
                            short_number(v)
                        ),
                    ));
                }
                vals[c] = v;
            }
            if let Some(&last) = times.last()
                && vals[0] <= last
            {
                return Err(perr(
                    line_no,
                    format!(
                        "time_s {} does not increase (the row before is at {last} s)",
                        vals[0]
                    ),
                ));
            }
            times.push(vals[0]);
            row_lines.push(line_no);
            deg.push([vals[1], vals[2], vals[3]]);
        }
        if deg.is_empty() {
            return Err(AngleError::Empty {
                path: path.to_path_buf(),
            });
        }
        let rate_hz = match rate_hz {
            Some(r) => {
                // The rows are taken at the stated rate: a time column off that grid by more than half
                // a frame (another rate, or times in ms) says the file is not what the comment says.
                if let Some(k) =
                    (0..times.len()).find(|&k| ((times[k] - times[0]) * r - k as f64).abs() > 0.5)
                {
                    return Err(perr(
                        row_lines[k],
                        format!(
                            "time_s {} is off the rate_hz={} grid of the comment (row {} should be at \
                             {:.6} s): the times and the stated rate disagree",
                            short_number(times[k]),
                            short_number(r),
                            k + 1,
                            times[0] + k as f64 / r
                        ),
                    ));
                }
                r
            }
            None => {
                if times.len() < 2 {
                    return Err(AngleError::Rate {
                        path: path.to_path_buf(),
                        reason: "one row and no `# rate_hz=` comment".into(),
                    });
                }
                rate_from_times_on_lines(&times, Some(&row_lines)).map_err(|reason| {
                    AngleError::Rate {
                        path: path.to_path_buf(),
                        reason,
                    }
                })?
            }
        };
        Ok(Self { rate_hz, deg })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A gap in the times names the frame after it and its line, not a frame where the clock is fine
    /// (the cumulative check alone named frame 2 of this file, and "0.2 Hz" for three rows).
    #[test]
    fn a_gap_in_the_times_is_named_where_it_is() {
        let mut text = format!("{CSV_HEADER}\n");
        for k in 0..300 {
            let t = k as f64 / 30.0 + if k > 150 { 5.0 } else { 0.0 };
            text.push_str(&format!("{t:.6},1,2,3\n"));
        }
        let e = HeadAngles::parse_csv(&text, Path::new("gap.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("gap.csv")
                && e.contains("frame 151 (line 153)")
                && e.contains("after frame 150"),
            "{e}"
        );
        let e = rate_from_times(&[0.0, 0.033, 10.0]).unwrap_err();
        assert!(
            e.contains("irregular") && e.contains("frame 2 at 10 s"),
            "{e}"
        );
        let e = rate_from_times(&[0.0, 0.1, 0.1]).unwrap_err();
        assert!(e.contains("does not increase: frame 2"), "{e}");
        // Only what the steady clock refuses is refused: centisecond times at 60 fps (steps of 0.01
        // and 0.02 s) and a capture clock jittering by 0.2 of a frame still read.
        let centis: Vec<f64> = (0..2000)
            .map(|k| (k as f64 / 60.0 * 100.0).round() / 100.0)
            .collect();
        assert!((rate_from_times(&centis).unwrap() - 60.0).abs() < 0.01);
        let jitter: Vec<f64> = (0..300)
            .map(|k| (k as f64 + if k % 2 == 0 { 0.2 } else { -0.2 }) / 30.0)
            .collect();
        assert!(rate_from_times(&jitter).is_ok());
        // Steps near the median that drift from a steady clock are still refused.
        let drift: Vec<f64> = (0..200)
            .map(|k| k as f64 * 0.1 + (k * k) as f64 * 2e-4)
            .collect();
        assert!(rate_from_times(&drift).unwrap_err().contains("drift"));
    }

    #[test]
    fn csv_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        let a = HeadAngles::new(
            30.0,
            vec![[1.0, -2.5, 3.25], [0.5, 0.0, -1.0], [7.0, 8.0, 9.0]],
        );
        a.write_csv(&p).unwrap();
        let b = HeadAngles::read_csv(&p).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn rate_inferred_without_comment_and_extra_columns_ignored() {
        let text =
            "time_s,theta_deg,phi_deg,psi_deg,quality\n0,1,2,3,ok\n0.04,1,2,3,ok\n0.08,1,2,3,ok\n";
        let a = HeadAngles::parse_csv(text, Path::new("x.csv")).unwrap();
        assert!((a.rate_hz - 25.0).abs() < 1e-9);
        assert_eq!(a.len(), 3);
    }

    #[test]
    fn absurd_rates_are_refused_with_the_file_named() {
        // Stated in the comment: 1 MHz is above the bound, 100 kHz is the bound itself.
        let text = "# rate_hz=1e6\ntime_s,theta_deg,phi_deg,psi_deg\n0,1,2,3\n";
        let e = HeadAngles::parse_csv(text, Path::new("fast.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("fast.csv") && e.contains("line 1") && e.contains("rate_hz"),
            "{e}"
        );
        let text = "# rate_hz=100000\ntime_s,theta_deg,phi_deg,psi_deg\n0,1,2,3\n";
        assert!(HeadAngles::parse_csv(text, Path::new("ok.csv")).is_ok());
        // Inferred from microsecond frame times.
        let text = "time_s,theta_deg,phi_deg,psi_deg\n0,1,2,3\n0.000001,1,2,3\n";
        let e = HeadAngles::parse_csv(text, Path::new("us.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("us.csv") && e.contains("Hz"), "{e}");
    }

    #[test]
    fn implausible_values_and_times_are_refused_with_the_line_named() {
        let parse = |t: &str| {
            HeadAngles::parse_csv(t, Path::new("h.csv"))
                .map_err(|e| e.to_string())
                .map(|a| a.len())
        };
        let h = "# rate_hz=30\ntime_s,theta_deg,phi_deg,psi_deg\n";
        // One absurd angle (a unit error) on line 4.
        let e = parse(&format!("{h}0,1,2,3\n0.0333,1e10,2,3\n")).unwrap_err();
        assert!(
            e.contains("h.csv") && e.contains("line 4") && e.contains("theta_deg"),
            "{e}"
        );
        assert_eq!(
            parse(&format!("{h}0,-360,359.5,3\n")),
            Ok(1),
            "within ±360° is kept"
        );
        // Swapped rows, with the rate stated.
        let e = parse(&format!("{h}0,1,2,3\n0.0667,1,2,3\n0.0333,1,2,3\n")).unwrap_err();
        assert!(
            e.contains("line 5") && e.contains("does not increase"),
            "{e}"
        );
        // Milliseconds read as seconds: 0.03 Hz.
        let e = parse("time_s,theta_deg,phi_deg,psi_deg\n0,1,2,3\n33.3,1,2,3\n66.7,1,2,3\n")
            .unwrap_err();
        assert!(e.contains("h.csv") && e.contains("seconds"), "{e}");
        // Irregular times without a stated rate.
        let e = parse("time_s,theta_deg,phi_deg,psi_deg\n0,1,2,3\n0.04,1,2,3\n0.2,1,2,3\n")
            .unwrap_err();
        assert!(e.contains("irregular"), "{e}");
        // A spreadsheet's byte-order mark before the header is accepted.
        assert_eq!(parse(&format!("\u{feff}{h}0,1,2,3\n")), Ok(1));
        // Times that are not at the stated rate (×10⁶ here, or another rate): the 3rd row is named.
        let e = parse(&format!("{h}0,1,2,3\n0.0333,1,2,3\n66667,1,2,3\n")).unwrap_err();
        assert!(
            e.contains("line 5") && e.contains("rate_hz=30") && e.contains("disagree"),
            "{e}"
        );
        let e = parse(&format!("{h}0,1,2,3\n0.04,1,2,3\n0.08,1,2,3\n0.12,1,2,3\n")).unwrap_err();
        assert!(
            e.contains("line 6"),
            "25 Hz times under a 30 Hz comment: {e}"
        );
        // A start offset and rounded times are fine.
        assert_eq!(
            parse(&format!(
                "{h}12.5,1,2,3\n12.533333,1,2,3\n12.566667,1,2,3\n"
            )),
            Ok(3)
        );
    }

    #[test]
    fn errors_name_file_and_line() {
        let text = "time_s,theta_deg,phi_deg,psi_deg\n0,1,2,3\n0.1,1,oops,3\n";
        let e = HeadAngles::parse_csv(text, Path::new("bad.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("bad.csv") && e.contains("line 3") && e.contains("phi_deg"),
            "{e}"
        );
        let e = HeadAngles::parse_csv("a,b\n", Path::new("h.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("h.csv") && e.contains("header"), "{e}");
        let e = HeadAngles::parse_csv(&format!("{CSV_HEADER}\n"), Path::new("e.csv")).unwrap_err();
        assert!(matches!(e, AngleError::Empty { .. }));
    }
}
