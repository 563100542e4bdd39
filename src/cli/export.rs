//! `headgesture export bvh|gltf`: an angle CSV to a BVH skeleton animation or an animated binary glTF
//! head (see `headgesture::export`). Also home of the mesh options shared with `headgesture render`.

use std::path::{Path, PathBuf};

use clap::Subcommand;
use headgesture::export::{bvh, gltf};
use headgesture::gesture::angles::HeadAngles;
use headgesture::mesh::{self, Axis, Mesh, Placement, builtin};

use super::outguard::{refuse_other_format, refuse_overwriting};

/// Which mesh to use and how it is placed in the head frame.
#[derive(clap::Args, Debug, Clone)]
pub struct MeshArgs {
    /// Head mesh (.glb, .gltf or .obj); the built-in head when absent.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    /// The mesh file's axis the face looks along (+x, -x, +y, -y, +z, -z); needs --mesh (the built-in
    /// head is placed already).
    #[arg(
        long,
        default_value = "+z",
        allow_hyphen_values = true,
        requires = "mesh"
    )]
    pub forward: Axis,
    /// The mesh file's up axis; needs --mesh.
    #[arg(
        long,
        default_value = "+y",
        allow_hyphen_values = true,
        requires = "mesh"
    )]
    pub up: Axis,
    /// Neutral pose offset THETA,PHI,PSI in degrees (paper convention), applied before the animation.
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub neutral: Option<[f64; 3]>,
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected THETA,PHI,PSI in degrees, got `{s}`"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p
            .parse()
            .map_err(|_| format!("`{p}` is not a number of degrees"))?;
        if !(v.is_finite() && v.abs() <= 360.0) {
            return Err(format!("`{p}`: a neutral angle is finite and within ±360°"));
        }
        *o = v;
    }
    Ok(out)
}

impl MeshArgs {
    /// The angle series `angles` and the mesh file (when one is given), labelled for
    /// [`refuse_overwriting`].
    pub fn inputs<'a>(&'a self, angles: &'a Path) -> Vec<(&'static str, &'a Path)> {
        let mut v = vec![("--angles", angles)];
        if let Some(m) = &self.mesh {
            v.push(("--mesh", m.as_path()));
        }
        v
    }

    /// Loads the mesh (or generates the built-in head) with these options.
    pub fn load(&self) -> anyhow::Result<Mesh> {
        let neutral_deg = self.neutral.unwrap_or([0.0; 3]);
        let mut m = match &self.mesh {
            Some(path) => {
                let placement = Placement {
                    forward: self.forward,
                    up: self.up,
                    neutral_deg,
                    ..Placement::default()
                };
                mesh::load(path, &placement)?
            }
            None => builtin::head(),
        };
        m.neutral_deg = neutral_deg;
        Ok(m)
    }
}

/// An angle CSV (its errors name the file, and the line where there is one).
pub fn read_angles(path: &Path) -> anyhow::Result<HeadAngles> {
    Ok(HeadAngles::read_csv(path)?)
}

#[derive(Subcommand)]
pub enum ExportTarget {
    /// BVH with a Neck root and an animated Head joint (CHANNELS 3 Xrotation Yrotation Zrotation).
    Bvh(BvhArgs),
    /// Binary glTF: the head mesh with a quaternion rotation animation (time in seconds).
    Gltf(GltfArgs),
    /// Praat TextGrid: a training story's gesture, prosody and joint label segments as interval tiers,
    /// with the pattern names stored in the model.
    Textgrid(TextgridArgs),
}

#[derive(clap::Args)]
pub struct TextgridArgs {
    /// The analysis model (from `headgesture analyze`).
    #[arg(long)]
    pub model: PathBuf,
    /// The training story whose labels to export.
    #[arg(long)]
    pub story: String,
    /// Output .TextGrid file.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct BvhArgs {
    /// Angle series (time_s,theta_deg,phi_deg,psi_deg CSV).
    #[arg(long)]
    pub angles: PathBuf,
    /// Output .bvh file.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args)]
pub struct GltfArgs {
    /// Angle series (time_s,theta_deg,phi_deg,psi_deg CSV).
    #[arg(long)]
    pub angles: PathBuf,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Output .glb file.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Serialize)]
struct Summary<'a> {
    format: &'a str,
    out: &'a Path,
    frames: usize,
    rate_hz: f64,
    duration_s: f64,
    convention: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    mesh: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    triangles: Option<usize>,
}

pub fn run(target: ExportTarget) -> anyhow::Result<()> {
    match target {
        ExportTarget::Bvh(a) => {
            refuse_overwriting(&a.out, "--out", &[("--angles", &a.angles)])?;
            refuse_other_format(&a.out, "--out", "BVH", &["bvh"])?;
            let angles = read_angles(&a.angles)?;
            bvh::write(&angles, &a.out)?;
            report(
                a.json,
                Summary {
                    format: "bvh",
                    out: &a.out,
                    frames: angles.len(),
                    rate_hz: angles.rate_hz,
                    duration_s: angles.duration_s(),
                    convention: "Head joint CHANNELS Xrotation Yrotation Zrotation = [theta, -phi, -psi] (R = Rx*Ry*Rz, BVH axes Y up, +Z forward)",
                    mesh: None,
                    triangles: None,
                },
            )
        }
        ExportTarget::Textgrid(a) => {
            refuse_overwriting(&a.out, "--out", &[("--model", &a.model)])?;
            refuse_other_format(&a.out, "--out", "a Praat TextGrid", &["textgrid"])?;
            let model = headgesture::analysis::AnalysisModel::load(&a.model)?;
            let grid = model.story_textgrid(&a.story)?;
            grid.write(&a.out)?;
            #[derive(serde::Serialize)]
            struct TextgridSummary<'a> {
                format: &'a str,
                out: &'a Path,
                story: &'a str,
                duration_s: f64,
                tiers: Vec<(String, usize)>,
            }
            let s = TextgridSummary {
                format: "textgrid",
                out: &a.out,
                story: &a.story,
                duration_s: grid.xmax,
                tiers: grid
                    .tiers
                    .iter()
                    .map(|t| (t.name.clone(), t.intervals.len()))
                    .collect(),
            };
            if a.json {
                super::print_json(&s)
            } else {
                eprintln!(
                    "wrote {} ({} tiers, {:.2} s)",
                    a.out.display(),
                    s.tiers.len(),
                    s.duration_s
                );
                Ok(())
            }
        }
        ExportTarget::Gltf(a) => {
            refuse_overwriting(&a.out, "--out", &a.mesh.inputs(&a.angles))?;
            let angles = read_angles(&a.angles)?;
            let m = a.mesh.load()?;
            gltf::write(&angles, &m, &a.out)?;
            report(
                a.json,
                Summary {
                    format: "glb",
                    out: &a.out,
                    frames: angles.len(),
                    rate_hz: angles.rate_hz,
                    duration_s: angles.duration_s(),
                    convention: "node Head rotation = quaternion of Rx(theta)*Ry(-phi)*Rz(-psi) in glTF axes (Y up, +Z forward)",
                    mesh: Some(m.name.clone()),
                    triangles: Some(m.triangle_count()),
                },
            )
        }
    }
}

fn report(json: bool, s: Summary<'_>) -> anyhow::Result<()> {
    if json {
        super::print_json(&s)
    } else {
        eprintln!(
            "wrote {} ({} frames at {} Hz, {:.2} s)",
            s.out.display(),
            s.frames,
            s.rate_hz,
            s.duration_s
        );
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triples_parse() {
        assert_eq!(parse_triple("1, -2.5,3").unwrap(), [1.0, -2.5, 3.0]);
        assert!(parse_triple("1,2").is_err());
        assert!(parse_triple("a,b,c").is_err());
        assert!(parse_triple("NaN,0,0").is_err());
        assert!(parse_triple("0,inf,0").is_err());
        assert!(parse_triple("0,0,400").is_err());
    }
}
