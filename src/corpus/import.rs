//! Importers for head angles measured elsewhere, each converting to the paper's convention (§2.1, eqs. 3–4):
//! R = Rx(θ)·Ry(φ)·Rz(ψ) in the project's head frame, and extracting θ, φ, ψ by eq. 4.
//!
//! **The project's frame** (used by the tracker, the synthetic speaker and every importer): the camera frame
//! of the (left) camera as in OpenCV — x to the right of the image, y down the image, z away from the camera
//! into the scene. The head at rest faces the camera (its nose points along −z). Hence
//! - θ (about x, *nod*): θ > 0 moves the nose down;
//! - φ (about y, *turn*): φ > 0 moves the nose towards the image left, i.e. the speaker turns to *their right*;
//! - ψ (about z, *tilt*): ψ > 0 moves the top of the head towards the image right (clockwise on screen), i.e.
//!   the speaker tilts towards *their left* shoulder.
//!
//! The importers (never a relabelling of columns; the rotation itself is converted):
//! - [`AngleFormat::HeadGesture`]: the project's own layout ([`HeadAngles`]): already in the convention.
//! - [`AngleFormat::TalkingHeads`]: `../shared/data/talking_heads/*/head_pose.csv`, columns
//!   `frame,time_s,rot_x_pitch_deg,rot_y_yaw_deg,rot_z_roll_deg,trans_x,trans_y,trans_z`, with
//!   R_src = Rz(roll)·Ry(yaw)·Rx(pitch) in the 3D-face-model frame of the fit (Deep3DFaceRecon style: x right,
//!   y **up**, z **towards** the camera). Pitch is about x (nod), yaw about y (turn), roll about z (tilt). The
//!   frame was established on the real clips: frames with yaw = +20° show the nose towards the image right,
//!   roll = −15° shows the head rotated clockwise on screen, pitch > 0 looks down. The conversion is
//!   R = S·R_src·S with S = diag(1, −1, −1) (the change of frame), followed by eq. 4.
//! - [`AngleFormat::OpenFace`]: OpenFace 2 `FeatureExtraction` CSV, columns `pose_Rx, pose_Ry, pose_Rz` in
//!   radians (headers may carry a leading space). OpenFace documents "rotation in radians around X, Y, Z axes
//!   with the convention R = Rx * Ry * Rz, left-handed positive sign" in camera coordinates (x right, y down,
//!   z away from the camera: "positive Z is away from the camera"); its `Euler2RotationMatrix` writes out
//!   r13 = sin(Ry), r23 = −cos(Ry)·sin(Rx), … — exactly the matrix of eq. 3 in the project frame. So the
//!   rotation is rebuilt with that formula and decomposed by eq. 4 (pose_Rx → θ nod, pose_Ry → φ turn,
//!   pose_Rz → ψ tilt). Rows with `success = 0` are filled by linear interpolation and counted.
//!
//! Frame rates are taken from the time column (`time_s`, `timestamp`) and snapped to the nearest integer rate
//! when within 0.01 % of it (the files round times to 4 decimals).

use std::path::{Path, PathBuf};

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::fsutil::FileError;
use crate::gesture::angles::{AngleError, HeadAngles, MAX_ABS_ANGLE_DEG, rate_from_times_on_lines};
use crate::gesture::euler::{euler_from_rotation, rot_x, rot_y, rot_z, rotation_from_euler};

/// The layout of an angles CSV named in a corpus manifest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AngleFormat {
    /// `time_s,theta_deg,phi_deg,psi_deg` ([`HeadAngles`]), already in the paper's convention.
    #[serde(rename = "headgesture")]
    HeadGesture,
    /// `talking_heads/*/head_pose.csv`: pitch/yaw/roll degrees, R = Rz·Ry·Rx, y-up frame.
    TalkingHeads,
    /// OpenFace 2 FeatureExtraction output: `pose_Rx, pose_Ry, pose_Rz` radians, R = Rx·Ry·Rz.
    #[serde(rename = "openface")]
    OpenFace,
}

impl AngleFormat {
    pub const ALL: [AngleFormat; 3] = [Self::HeadGesture, Self::TalkingHeads, Self::OpenFace];

    /// The name used in manifests and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::HeadGesture => "headgesture",
            Self::TalkingHeads => "talking_heads",
            Self::OpenFace => "openface",
        }
    }

    /// Which source column becomes which paper angle, and how.
    pub fn axes(self) -> &'static str {
        match self {
            Self::HeadGesture => {
                "theta_deg -> theta (nod, x), phi_deg -> phi (turn, y), psi_deg -> psi (tilt, z); no conversion"
            }
            Self::TalkingHeads => {
                "rot_x_pitch_deg about x (nod), rot_y_yaw_deg about y (turn), rot_z_roll_deg about z (tilt); \
                 R_src = Rz*Ry*Rx in a y-up, z-towards-camera frame; R = S*R_src*S, S = diag(1,-1,-1); eq. 4"
            }
            Self::OpenFace => {
                "pose_Rx about x (nod), pose_Ry about y (turn), pose_Rz about z (tilt), radians; \
                 R = Rx*Ry*Rz in OpenFace camera coordinates (x right, y down, z away) = the project frame; eq. 4"
            }
        }
    }
}

impl std::fmt::Display for AngleFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for AngleFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| {
                format!("unknown angle format `{s}` (known: headgesture, talking_heads, openface)")
            })
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    File(#[from] FileError),
    #[error(transparent)]
    Angles(#[from] AngleError),
    #[error("{}: line {line}: {reason}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{}: no column `{column}` in the header (this is not a {format} file?)", path.display())]
    MissingColumn {
        path: PathBuf,
        column: String,
        format: AngleFormat,
    },
    #[error("{}: no angle rows", path.display())]
    Empty { path: PathBuf },
    #[error("{}: cannot tell the frame rate: {reason}", path.display())]
    Rate { path: PathBuf, reason: String },
    #[error("{}: no frame was tracked successfully (every `success` is 0)", path.display())]
    NoSuccess { path: PathBuf },
}

/// Angles in the paper's convention plus what the importer noticed on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportedAngles {
    pub angles: HeadAngles,
    /// The source's translation columns when it has them (source units: metres-ish 3DMM units for
    /// talking_heads, millimetres for OpenFace), in the source's own frame.
    pub translation: Option<Vec<[f64; 3]>>,
    /// Frames filled by interpolation (OpenFace `success = 0`).
    pub interpolated_frames: usize,
}

/// Reads an angles file of the given format and converts it to the paper's convention.
pub fn import_angles(path: &Path, format: AngleFormat) -> Result<ImportedAngles, ImportError> {
    match format {
        AngleFormat::HeadGesture => Ok(ImportedAngles {
            angles: HeadAngles::read_csv(path)?,
            translation: None,
            interpolated_frames: 0,
        }),
        AngleFormat::TalkingHeads => import_talking_heads(path),
        AngleFormat::OpenFace => import_openface(path),
    }
}

/// S = diag(1, −1, −1): from the y-up, z-towards-camera frame of the talking_heads fit to the project frame.
fn flip_yz() -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0))
}

/// The talking_heads rotation R_src = Rz(roll)·Ry(yaw)·Rx(pitch) (degrees in), in its own frame.
pub fn talking_heads_rotation(pitch_yaw_roll_deg: [f64; 3]) -> Matrix3<f64> {
    let [p, y, r] = pitch_yaw_roll_deg.map(f64::to_radians);
    rot_z(r) * rot_y(y) * rot_x(p)
}

/// talking_heads `[pitch, yaw, roll]` degrees → paper `[θ, φ, ψ]` degrees (rotation converted, eq. 4).
pub fn talking_heads_to_paper(pitch_yaw_roll_deg: [f64; 3]) -> [f64; 3] {
    let s = flip_yz();
    let r = s * talking_heads_rotation(pitch_yaw_roll_deg) * s;
    euler_from_rotation(&r).map(f64::to_degrees)
}

/// Paper `[θ, φ, ψ]` degrees → talking_heads `[pitch, yaw, roll]` degrees (the inverse of
/// [`talking_heads_to_paper`]): R_src = S·R·S decomposed as Rz·Ry·Rx.
pub fn paper_to_talking_heads(theta_phi_psi_deg: [f64; 3]) -> [f64; 3] {
    let s = flip_yz();
    let m = s * rotation_from_euler(theta_phi_psi_deg.map(f64::to_radians)) * s;
    // Rz(c)·Ry(b)·Rx(a): m31 = −sin b, m32 = cos b sin a, m33 = cos b cos a, m21 = cos b sin c, m11 = cos b cos c.
    let b = (-m[(2, 0)]).clamp(-1.0, 1.0).asin();
    let a = m[(2, 1)].atan2(m[(2, 2)]);
    let c = m[(1, 0)].atan2(m[(0, 0)]);
    [a, b, c].map(f64::to_degrees)
}

/// OpenFace `[pose_Rx, pose_Ry, pose_Rz]` radians → the rotation matrix of its `Euler2RotationMatrix`.
pub fn openface_rotation(rx_ry_rz_rad: [f64; 3]) -> Matrix3<f64> {
    let [s1, s2, s3] = rx_ry_rz_rad.map(f64::sin);
    let [c1, c2, c3] = rx_ry_rz_rad.map(f64::cos);
    Matrix3::new(
        c2 * c3,
        -c2 * s3,
        s2,
        c1 * s3 + c3 * s1 * s2,
        c1 * c3 - s1 * s2 * s3,
        -c2 * s1,
        s1 * s3 - c1 * c3 * s2,
        c3 * s1 + c1 * s2 * s3,
        c1 * c2,
    )
}

/// OpenFace `[pose_Rx, pose_Ry, pose_Rz]` radians → paper `[θ, φ, ψ]` degrees.
pub fn openface_to_paper(rx_ry_rz_rad: [f64; 3]) -> [f64; 3] {
    euler_from_rotation(&openface_rotation(rx_ry_rz_rad)).map(f64::to_degrees)
}

/// The longest CSV line read (1 MiB). An OpenFace 2 row with its 714 columns is about 6 KB; the bound
/// keeps a file without line breaks (or `/dev/zero`) from being read into memory whole.
const MAX_LINE_BYTES: usize = 1 << 20;

/// A CSV file read by header names, streamed line by line: `#` lines are comments, blank lines are
/// skipped, fields and header names are trimmed. Only the fields an importer asks for are parsed, so
/// a wide file (OpenFace's 714 columns) costs memory for the series it yields, not for its text.
struct Table {
    path: PathBuf,
    header: Vec<String>,
    reader: std::io::BufReader<std::fs::File>,
    /// The 1-based number of the last line read.
    line: usize,
    buf: Vec<u8>,
}

impl Table {
    fn open(path: &Path) -> Result<Self, ImportError> {
        let file = std::fs::File::open(path).map_err(|e| FileError::new("reading", path, e))?;
        let mut t = Self {
            path: path.to_path_buf(),
            header: Vec::new(),
            reader: std::io::BufReader::new(file),
            line: 0,
            buf: Vec::new(),
        };
        if let Some((_, h)) = t.next_line()? {
            t.header = h.split(',').map(|f| f.trim().to_owned()).collect();
        }
        Ok(t)
    }

    /// The next line that is neither blank nor a comment, trimmed, with its 1-based number.
    fn next_line(&mut self) -> Result<Option<(usize, &str)>, ImportError> {
        loop {
            let n = self.read_piece(MAX_LINE_BYTES + 1)?;
            if n == 0 {
                return Ok(None);
            }
            self.line += 1;
            let cut = n > MAX_LINE_BYTES && self.buf.last() != Some(&b'\n');
            if self.line == 1 && self.buf.starts_with("\u{feff}".as_bytes()) {
                // A UTF-8 byte-order mark is not part of the first line.
                self.buf.drain(..3);
            }
            if cut {
                // A long comment is skipped to its end; any other long line is refused.
                if self.buf.trim_ascii_start().starts_with(b"#") {
                    while self.read_piece(MAX_LINE_BYTES)? > 0 && self.buf.last() != Some(&b'\n') {}
                    continue;
                }
                return Err(self.parse_error(format!(
                    "the line is longer than {} MiB (not a CSV file?)",
                    MAX_LINE_BYTES >> 20
                )));
            }
            let keep = match std::str::from_utf8(&self.buf) {
                Err(_) => return Err(self.parse_error("not UTF-8 text".to_owned())),
                Ok(text) => {
                    let text = text.trim();
                    !text.is_empty() && !text.starts_with('#')
                }
            };
            if keep {
                // Decoded again (it was valid just above): returning the first borrow from inside the
                // loop is beyond the borrow checker.
                let text = std::str::from_utf8(&self.buf).unwrap_or_default().trim();
                return Ok(Some((self.line, text)));
            }
        }
    }

    /// Replaces `buf` with the rest of the current line, at most `max` bytes of it; returns the count.
    fn read_piece(&mut self, max: usize) -> Result<usize, ImportError> {
        use std::io::{BufRead, Read};
        self.buf.clear();
        Ok((&mut self.reader)
            .take(max as u64)
            .read_until(b'\n', &mut self.buf)
            .map_err(|e| FileError::new("reading", &self.path, e))?)
    }

    fn parse_error(&self, reason: String) -> ImportError {
        ImportError::Parse {
            path: self.path.clone(),
            line: self.line,
            reason,
        }
    }

    fn column(&self, name: &str, format: AngleFormat) -> Result<usize, ImportError> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| ImportError::MissingColumn {
                path: self.path.clone(),
                column: name.to_owned(),
                format,
            })
    }
}

/// Field `col` (named `name`) of a row as a finite number.
fn number(
    path: &Path,
    line: usize,
    fields: &[&str],
    col: usize,
    name: &str,
) -> Result<f64, ImportError> {
    let parse = |reason: String| ImportError::Parse {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let f = fields
        .get(col)
        .ok_or_else(|| parse(format!("missing column {name}")))?;
    let v: f64 = f
        .parse()
        .map_err(|_| parse(format!("{name} `{f}` is not a number")))?;
    if !v.is_finite() {
        return Err(parse(format!("{name} is not finite")));
    }
    Ok(v)
}

/// The columns one importer reads.
struct Columns {
    time: &'static str,
    angles: [&'static str; 3],
    /// The largest magnitude an angle may have in the file's unit ([`MAX_ABS_ANGLE_DEG`] in it), and the
    /// unit's name: beyond it the value is a unit or parsing error, not a head pose.
    max_abs_angle: (f64, &'static str),
    translation: [&'static str; 3],
    /// Optional 0/1 column marking frames tracked successfully.
    success: Option<&'static str>,
}

/// Times, source angles (`None` where `success` is 0), translations and the file line of every row.
type Series = (Vec<f64>, Vec<Option<[f64; 3]>>, Vec<[f64; 3]>, Vec<usize>);

fn read_series(t: &mut Table, c: &Columns, fmt: AngleFormat) -> Result<Series, ImportError> {
    let ct = t.column(c.time, fmt)?;
    let ca = [
        t.column(c.angles[0], fmt)?,
        t.column(c.angles[1], fmt)?,
        t.column(c.angles[2], fmt)?,
    ];
    let cs = c.success.and_then(|s| t.column(s, fmt).ok());
    let tcols = c.translation.map(|name| t.column(name, fmt).ok());
    let header = std::mem::take(&mut t.header);
    let path = t.path.clone();
    let (mut times, mut angles, mut trans, mut lines) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    while let Some((line, text)) = t.next_line()? {
        lines.push(line);
        let fields: Vec<&str> = text.split(',').map(str::trim).collect();
        let num = |col: usize| number(&path, line, &fields, col, &header[col]);
        times.push(num(ct)?);
        let ok = match cs {
            Some(col) => num(col)? != 0.0,
            None => true,
        };
        let mut src = [0.0; 3];
        for a in 0..3 {
            src[a] = num(ca[a])?;
            let (limit, unit) = c.max_abs_angle;
            // A frame the tracker marked as failed is dropped (and filled), whatever its angles.
            if ok && src[a].abs() > limit {
                return Err(ImportError::Parse {
                    path: path.clone(),
                    line,
                    reason: format!(
                        "{} {} is beyond ±{limit} {unit}: not a head angle (a unit or export error?)",
                        header[ca[a]], src[a]
                    ),
                });
            }
        }
        angles.push(ok.then_some(src));
        if let [Some(x), Some(y), Some(z)] = tcols {
            trans.push([num(x)?, num(y)?, num(z)?]);
        }
    }
    if angles.is_empty() {
        return Err(ImportError::Empty { path });
    }
    Ok((times, angles, trans, lines))
}

/// Reads `path` with `columns`, converts each source angle triple with `convert`, fills untracked frames.
fn import_with(
    path: &Path,
    fmt: AngleFormat,
    columns: &Columns,
    convert: fn([f64; 3]) -> [f64; 3],
) -> Result<ImportedAngles, ImportError> {
    let mut t = Table::open(path)?;
    let (times, src, trans, lines) = read_series(&mut t, columns, fmt)?;
    let rate_hz =
        rate_from_times_on_lines(&times, Some(&lines)).map_err(|reason| ImportError::Rate {
            path: path.to_path_buf(),
            reason,
        })?;
    let deg: Vec<Option<[f64; 3]>> = src.iter().map(|s| s.map(convert)).collect();
    let (filled, interpolated_frames) = fill_gaps(&deg).ok_or_else(|| ImportError::NoSuccess {
        path: path.to_path_buf(),
    })?;
    Ok(ImportedAngles {
        angles: HeadAngles::new(rate_hz, filled),
        translation: (!trans.is_empty()).then_some(trans),
        interpolated_frames,
    })
}

fn import_talking_heads(path: &Path) -> Result<ImportedAngles, ImportError> {
    let columns = Columns {
        time: "time_s",
        angles: ["rot_x_pitch_deg", "rot_y_yaw_deg", "rot_z_roll_deg"],
        max_abs_angle: (MAX_ABS_ANGLE_DEG, "degrees"),
        translation: ["trans_x", "trans_y", "trans_z"],
        success: None,
    };
    import_with(
        path,
        AngleFormat::TalkingHeads,
        &columns,
        talking_heads_to_paper,
    )
}

fn import_openface(path: &Path) -> Result<ImportedAngles, ImportError> {
    let columns = Columns {
        time: "timestamp",
        angles: ["pose_Rx", "pose_Ry", "pose_Rz"],
        max_abs_angle: (MAX_ABS_ANGLE_DEG.to_radians(), "radians"),
        translation: ["pose_Tx", "pose_Ty", "pose_Tz"],
        success: Some("success"),
    };
    import_with(path, AngleFormat::OpenFace, &columns, openface_to_paper)
}

/// Linear interpolation over missing frames (held constant before the first and after the last valid one).
/// `None` when no frame is valid.
fn fill_gaps(series: &[Option<[f64; 3]>]) -> Option<(Vec<[f64; 3]>, usize)> {
    let valid: Vec<usize> = (0..series.len()).filter(|&k| series[k].is_some()).collect();
    let (&first, &last) = (valid.first()?, valid.last()?);
    let mut out = Vec::with_capacity(series.len());
    let mut next_valid = 0usize;
    for (k, v) in series.iter().enumerate() {
        if let Some(v) = v {
            out.push(*v);
            next_valid += 1;
            continue;
        }
        let value = if k < first {
            series[first]?
        } else if k > last {
            series[last]?
        } else {
            let (a, b) = (valid[next_valid - 1], valid[next_valid]);
            let (va, vb) = (series[a]?, series[b]?);
            let w = (k - a) as f64 / (b - a) as f64;
            [0, 1, 2].map(|i| va[i] + w * (vb[i] - va[i]))
        };
        out.push(value);
    }
    Some((out, series.len() - valid.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gesture::angles::rate_from_times;

    #[test]
    fn talking_heads_signs_follow_the_project_frame() {
        // Established on the real clips (see the module doc): yaw +20 looks towards the image right, which in
        // the project frame is φ < 0; roll −15 is clockwise on screen, ψ > 0; pitch > 0 looks down, θ > 0.
        let e = talking_heads_to_paper([0.0, 20.0, 0.0]);
        assert!((e[1] + 20.0).abs() < 1e-9 && e[0].abs() < 1e-9 && e[2].abs() < 1e-9);
        let e = talking_heads_to_paper([0.0, 0.0, -15.0]);
        assert!((e[2] - 15.0).abs() < 1e-9);
        let e = talking_heads_to_paper([7.0, 0.0, 0.0]);
        assert!((e[0] - 7.0).abs() < 1e-9);
    }

    #[test]
    fn talking_heads_is_a_rotation_conversion_not_a_relabelling() {
        // With all three angles large the Rz·Ry·Rx and Rx·Ry·Rz decompositions differ.
        let src = [20.0, -30.0, 25.0];
        let e = talking_heads_to_paper(src);
        let relabelled = [src[0], -src[1], -src[2]];
        let differs = (0..3).any(|a| (e[a] - relabelled[a]).abs() > 0.5);
        assert!(differs, "{e:?} vs {relabelled:?}");
        let back = paper_to_talking_heads(e);
        for a in 0..3 {
            assert!((back[a] - src[a]).abs() < 1e-9, "{back:?}");
        }
    }

    #[test]
    fn openface_matrix_is_rx_ry_rz() {
        let a = [0.3, -0.2, 0.5];
        let m = openface_rotation(a);
        let r = rotation_from_euler(a);
        assert!((m - r).norm() < 1e-14);
        let e = openface_to_paper(a);
        for i in 0..3 {
            assert!((e[i] - a[i].to_degrees()).abs() < 1e-9);
        }
    }

    #[test]
    fn rates_are_inferred_and_snapped() {
        let t: Vec<f64> = (0..750)
            .map(|k| (k as f64 / 30.0 * 1e4).round() / 1e4)
            .collect();
        assert_eq!(rate_from_times(&t).unwrap(), 30.0);
        let t: Vec<f64> = (0..100).map(|k| k as f64 / 29.97).collect();
        assert!((rate_from_times(&t).unwrap() - 29.97).abs() < 1e-9);
        assert!(rate_from_times(&[0.0, 0.1, 0.1]).is_err());
        assert!(rate_from_times(&[0.0, 0.1, 0.2, 0.9]).is_err());
        // Microsecond steps: a regular series, but 1 MHz is not a frame rate.
        let e = rate_from_times(&[0.0, 1e-6, 2e-6]).unwrap_err();
        assert!(e.contains("outside the rates accepted"), "{e}");
    }

    /// The streamed reader: a wide OpenFace-like table with comments, blank lines and CRLF line ends
    /// reads the right columns; a line without an end, a non-UTF-8 line and a bad number are errors
    /// that name their line.
    #[test]
    fn wide_tables_are_streamed_and_bad_lines_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("of.csv");
        let pad: String = (0..700).map(|i| format!(", AU{i}")).collect();
        let row = |t: f64, rx: f64| {
            let pad: String = (0..700).map(|i| format!(",{i}.5")).collect();
            format!("{t}, 1, 0, 0, 500, {rx}, 0, 0{pad}\r\n")
        };
        let mut text = format!(
            "# OpenFace 2\r\ntimestamp, success, pose_Tx, pose_Ty, pose_Tz, pose_Rx, pose_Ry, pose_Rz{pad}\r\n"
        );
        for k in 0..50 {
            text += &row(k as f64 * 0.04, 0.01 * k as f64);
            if k == 20 {
                text += "\r\n# a comment\r\n";
            }
        }
        std::fs::write(&p, &text).unwrap();
        let im = import_angles(&p, AngleFormat::OpenFace).unwrap();
        assert_eq!((im.angles.deg.len(), im.angles.rate_hz), (50, 25.0));
        assert!((im.angles.deg[49][0] - 0.49f64.to_degrees()).abs() < 1e-9);

        // Line 3 (the first row) has a bad pose_Ry; line 4 is not UTF-8.
        let bad = text.replacen(", 0, 0,0.5", ", x, 0,0.5", 1);
        std::fs::write(&p, bad).unwrap();
        let e = import_angles(&p, AngleFormat::OpenFace)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("pose_Ry `x`"), "{e}");
        let mut bytes = text.clone().into_bytes();
        let at = text.match_indices("\r\n").nth(2).unwrap().0 + 4;
        bytes[at] = 0xff;
        std::fs::write(&p, bytes).unwrap();
        let e = import_angles(&p, AngleFormat::OpenFace)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4") && e.contains("not UTF-8"), "{e}");
        // A comment longer than the bound is skipped; a UTF-8 BOM before the header is dropped.
        let long_comment = format!("\u{feff}# {}\n{text}", "c".repeat(2 * MAX_LINE_BYTES));
        std::fs::write(&p, long_comment).unwrap();
        let im = import_angles(&p, AngleFormat::OpenFace).unwrap();
        assert_eq!(im.angles.deg.len(), 50);
        // A file with no line end within the bound.
        let endless = format!("{}{}", &text[..200], "7".repeat(MAX_LINE_BYTES + 10));
        std::fs::write(&p, endless).unwrap();
        let e = import_angles(&p, AngleFormat::OpenFace)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 2") && e.contains("longer than 1 MiB"),
            "{e}"
        );
    }

    #[test]
    fn openface_failures_are_interpolated() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("of.csv");
        std::fs::write(
            &p,
            "frame, face_id, timestamp, confidence, success, pose_Tx, pose_Ty, pose_Tz, pose_Rx, pose_Ry, pose_Rz\n\
             1, 0, 0.000, 0.98, 1, 1, 2, 500, 0.1, 0.0, 0.0\n\
             2, 0, 0.040, 0.10, 0, 0, 0, 0, 0, 0, 0\n\
             3, 0, 0.080, 0.97, 1, 1, 2, 500, 0.3, 0.0, 0.0\n",
        )
        .unwrap();
        let im = import_angles(&p, AngleFormat::OpenFace).unwrap();
        assert_eq!(im.interpolated_frames, 1);
        assert_eq!(im.angles.rate_hz, 25.0);
        assert!((im.angles.deg[1][0] - 0.2f64.to_degrees()).abs() < 1e-9);
        let e = import_angles(&p, AngleFormat::TalkingHeads)
            .unwrap_err()
            .to_string();
        assert!(e.contains("of.csv") && e.contains("time_s"), "{e}");
    }
}
