//! The `headgesture export` subcommands end to end: a CSV in, files out that parse, JSON on stdout, and
//! clear errors naming a bad input.

use std::process::Command;

use headgesture::gesture::angles::HeadAngles;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_headgesture"))
}

#[test]
fn export_bvh_and_gltf_from_a_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("a.csv");
    HeadAngles::new(
        30.0,
        (0..45)
            .map(|k| [k as f64 * 0.5, -(k as f64), 3.0])
            .collect(),
    )
    .write_csv(&csv)
    .unwrap();
    let bvh = dir.path().join("head.bvh");
    let out = bin()
        .args(["export", "bvh", "--json", "--angles"])
        .arg(&csv)
        .arg("--out")
        .arg(&bvh)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["frames"], 45);
    assert!(
        j["convention"]
            .as_str()
            .unwrap()
            .contains("Xrotation Yrotation Zrotation")
    );
    let text = std::fs::read_to_string(&bvh).unwrap();
    assert!(text.contains("Frames: 45"));
    // The last frame: θ = 22, φ = −44, ψ = 3 → Head channels 22, 44, −3.
    let last: Vec<f64> = text
        .lines()
        .last()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(&last[6..9], &[22.0, 44.0, -3.0]);

    let glb = dir.path().join("head.glb");
    let out = bin()
        .args(["export", "gltf", "--angles"])
        .arg(&csv)
        .arg("--out")
        .arg(&glb)
        .args(["--neutral", "2,0,-1"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (doc, _, _) = gltf::import(&glb).unwrap();
    assert_eq!(doc.animations().count(), 1);
}

#[test]
fn bad_inputs_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("broken.csv");
    std::fs::write(&csv, "time_s,theta_deg,phi_deg,psi_deg\n0,1,x,3\n").unwrap();
    let out = bin()
        .args(["export", "bvh", "--angles"])
        .arg(&csv)
        .arg("--out")
        .arg(dir.path().join("o.bvh"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.csv") && err.contains("phi_deg"),
        "{err}"
    );

    let good = dir.path().join("a.csv");
    HeadAngles::new(30.0, vec![[0.0; 3]; 3])
        .write_csv(&good)
        .unwrap();
    let mesh = dir.path().join("corrupt.glb");
    std::fs::write(&mesh, b"glTF garbage").unwrap();
    let out = bin()
        .args(["export", "gltf", "--angles"])
        .arg(&good)
        .arg("--mesh")
        .arg(&mesh)
        .arg("--out")
        .arg(dir.path().join("o.glb"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("corrupt.glb"), "{err}");
}

#[test]
fn mesh_axes_without_a_mesh_are_refused_not_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("a.csv");
    HeadAngles::new(30.0, vec![[1.0, 2.0, 3.0]; 30])
        .write_csv(&csv)
        .unwrap();
    let glb = dir.path().join("head.glb");
    for option in ["--forward", "--up"] {
        let out = bin()
            .args(["export", "gltf", "--angles"])
            .arg(&csv)
            .arg("--out")
            .arg(&glb)
            .args([option, "-x"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{option}: {stderr}");
        assert!(stderr.contains("--mesh"), "{option}: {stderr}");
        assert!(!glb.exists(), "{option}");
    }
}
