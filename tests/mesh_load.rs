//! Mesh loading: the shared meshes (skipped with a printed reason when `../shared/data` is absent), the
//! placement options (forward axis, centring, scaling) and clear errors naming corrupt files.

use std::path::PathBuf;

use headgesture::mesh::{self, Axis, MeshError, Placement};

fn shared(name: &str) -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/meshes")
        .join(name);
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: {} is absent", p.display());
        None
    }
}

fn extent(m: &mesh::Mesh) -> [f32; 3] {
    let (lo, hi) = m.bounds();
    std::array::from_fn(|a| hi[a] - lo[a])
}

#[test]
fn lee_perry_smith_loads_centred_and_scaled() {
    let Some(p) = shared("LeePerrySmith.glb") else {
        return;
    };
    let m = mesh::load(&p, &Placement::default()).unwrap();
    // As stated in SOURCES.md: 9,279 vertices with normals.
    assert_eq!(m.positions.len(), 9279);
    assert_eq!(m.normals.len(), 9279);
    assert!(m.triangle_count() > 10_000);
    let e = extent(&m);
    let max = e.iter().cloned().fold(0.0, f32::max);
    assert!((max - 1.0).abs() < 1e-5, "largest extent {max}");
    // The pivot (origin) lies inside the bounding box, on the mid-sagittal plane.
    let (lo, hi) = m.bounds();
    for a in 0..3 {
        assert!(lo[a] < 0.0 && hi[a] > 0.0);
    }
    assert!((lo[0] + hi[0]).abs() < 1e-4);
    // The file's normals are unit length, and around the face front they point forward (+Z).
    let front = (0..m.positions.len())
        .max_by(|&a, &b| m.positions[a][2].total_cmp(&m.positions[b][2]))
        .unwrap();
    assert!(
        m.normals[front][2] > 0.5,
        "normal at the most forward vertex {:?}",
        m.normals[front]
    );
    // A bust: the neck is found between the shoulders and the head. The shoulders (the lowest fifth)
    // stay still, the pivot is above the bend, the nose (most forward vertex) turns fully.
    let [base, top] = m.neck.expect("the bust's neck is found");
    eprintln!(
        "Lee Perry-Smith: neck bends from y = {base:.3} to {top:.3}, pivot at 0, y from {:.3} to {:.3}",
        lo[1], hi[1]
    );
    let h = hi[1] - lo[1];
    assert!(
        base > lo[1] + 0.2 * h && top < 0.0 && base < top,
        "neck {base}..{top}"
    );
    assert!(m.positions[front][1] > top);
    assert_eq!(mesh::neck_weight(m.neck, lo[1] + 0.1 * h), 0.0);
}

#[test]
fn canonical_face_gets_computed_normals_and_honours_the_forward_axis() {
    let Some(p) = shared("canonical_face_model.obj") else {
        return;
    };
    let m = mesh::load(&p, &Placement::default()).unwrap();
    assert_eq!(m.positions.len(), 468);
    assert_eq!(m.triangle_count(), 898);
    // The file has no normals: computed ones are unit and, at the nose tip (most forward vertex), point
    // forward; averaged over the face, they point forward too.
    let tip = (0..468)
        .max_by(|&a, &b| m.positions[a][2].total_cmp(&m.positions[b][2]))
        .unwrap();
    assert!(
        m.normals[tip][2] > 0.8,
        "nose tip normal {:?}",
        m.normals[tip]
    );
    assert!(m.neck.is_none(), "a face mask has no shoulders");
    let mean_z: f32 = m.normals.iter().map(|n| n[2]).sum::<f32>() / 468.0;
    assert!(mean_z > 0.5, "mean normal z {mean_z}");
    for n in &m.normals {
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!((l - 1.0).abs() < 1e-4);
    }
    // Declaring the face forward along −Z mirrors it front to back (and left to right, to stay a
    // rotation): the nose tip becomes the rearmost point.
    let back = mesh::load(
        &p,
        &Placement {
            forward: Axis::NegZ,
            ..Default::default()
        },
    )
    .unwrap();
    let (lo, _) = back.bounds();
    assert!((back.positions[tip][2] - lo[2]).abs() < 1e-6);
    // A neutral offset is carried through to the mesh.
    let tilted = mesh::load(
        &p,
        &Placement {
            neutral_deg: [5.0, 0.0, 0.0],
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(tilted.neutral_deg, [5.0, 0.0, 0.0]);
}

#[test]
fn corrupt_and_unknown_files_give_errors_naming_them() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<(PathBuf, Vec<u8>)> = vec![
        (
            dir.path().join("garbage.glb"),
            b"this is not a mesh at all".to_vec(),
        ),
        (dir.path().join("half.glb"), {
            let mut v = b"glTF".to_vec();
            v.extend_from_slice(&2u32.to_le_bytes());
            v.extend_from_slice(&1000u32.to_le_bytes());
            v
        }),
        (
            dir.path().join("broken.gltf"),
            b"{\"asset\": {\"version\": ".to_vec(),
        ),
        (
            dir.path().join("broken.obj"),
            b"v 1 2\nv x y z\nf 1 2 3\n".to_vec(),
        ),
        (
            dir.path().join("nothing.obj"),
            b"# just a comment\n".to_vec(),
        ),
        (dir.path().join("head.stl"), b"solid x\n".to_vec()),
    ];
    for (path, bytes) in &cases {
        std::fs::write(path, bytes).unwrap();
        let e = mesh::load(path, &Placement::default()).unwrap_err();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let msg = e.to_string();
        eprintln!("{msg}");
        assert!(
            msg.contains(&name),
            "error for {name} does not name it: {msg}"
        );
    }
    // A truncated copy of a real GLB.
    if let Some(p) = shared("LeePerrySmith.glb") {
        let bytes = std::fs::read(&p).unwrap();
        let cut = dir.path().join("cut.glb");
        std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
        let e = mesh::load(&cut, &Placement::default()).unwrap_err();
        assert!(e.to_string().contains("cut.glb"), "{e}");
    }
    let missing = dir.path().join("missing.obj");
    let e = mesh::load(&missing, &Placement::default()).unwrap_err();
    assert!(matches!(e, MeshError::Io { .. }) && e.to_string().contains("missing.obj"));
}

#[test]
fn gltf_with_node_transform_and_no_normals() {
    // A hand-made glTF: one triangle pair (a unit square in the xz plane) under a node that scales it by 2
    // and lifts it by 3, no normals, no indices. The square faces +y, so computed normals are +y.
    let dir = tempfile::tempdir().unwrap();
    let pos: [[f32; 3]; 6] = [
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 1.0],
    ];
    let bytes: Vec<u8> = pos.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.path().join("sq.bin"), &bytes).unwrap();
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "scale": [2.0, 2.0, 2.0], "translation": [0.0, 3.0, 0.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 6, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 1.0]}],
        "bufferViews": [{"buffer": 0, "byteLength": bytes.len()}],
        "buffers": [{"byteLength": bytes.len(), "uri": "sq.bin"}]
    });
    let p = dir.path().join("sq.gltf");
    std::fs::write(&p, serde_json::to_vec(&json).unwrap()).unwrap();
    let raw = mesh::gltf_load::read(&p).unwrap();
    assert_eq!(raw.positions[5], [2.0, 3.0, 2.0]);
    assert!(raw.normals.is_empty());
    let m = mesh::load(&p, &Placement::default()).unwrap();
    for n in &m.normals {
        assert!((n[1] - 1.0).abs() < 1e-6, "{n:?}");
    }
}

#[test]
fn gltf_with_a_stride_shorter_than_its_elements_is_refused() {
    // Valid glTF JSON (byteStride 4 is within the schema's 4..=252) whose positions would overlap:
    // the gltf reader would assert on it, the loader must say what is wrong instead.
    let dir = tempfile::tempdir().unwrap();
    let bytes: Vec<u8> = (0..18).flat_map(|i| (i as f32).to_le_bytes()).collect();
    std::fs::write(dir.path().join("s.bin"), &bytes).unwrap();
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"name": "strided", "primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [17.0, 17.0, 17.0]}],
        "bufferViews": [{"buffer": 0, "byteLength": bytes.len(), "byteStride": 4}],
        "buffers": [{"byteLength": bytes.len(), "uri": "s.bin"}]
    });
    let p = dir.path().join("strided.gltf");
    std::fs::write(&p, serde_json::to_vec(&json).unwrap()).unwrap();
    let e = mesh::gltf_load::read(&p).unwrap_err().to_string();
    assert!(
        e.contains("strided.gltf") && e.contains("byte stride of 4"),
        "{e}"
    );
}

/// A unit-square glTF whose buffer is `bin` and which lists a texture image `image` (never read).
fn square_gltf(dir: &std::path::Path, name: &str, bin: &str, image: &str) -> PathBuf {
    let pos: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
    let bytes: Vec<u8> = pos.iter().flatten().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.join("sq.bin"), &bytes).unwrap();
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [0.0, 0.0, 0.0], "max": [1.0, 0.0, 1.0]}],
        "bufferViews": [{"buffer": 0, "byteLength": bytes.len()}],
        "buffers": [{"byteLength": bytes.len(), "uri": bin}],
        "images": [{"uri": image}],
        "textures": [{"source": 0}]
    });
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_vec(&json).unwrap()).unwrap();
    p
}

#[test]
fn a_gltf_whose_buffer_file_is_missing_names_that_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = square_gltf(dir.path(), "head.gltf", "gone.bin", "skin.png");
    let e = mesh::gltf_load::read(&p).unwrap_err().to_string();
    // It used to say only "reading mesh head.gltf: No such file or directory", of a file that exists.
    assert!(
        e.contains("head.gltf") && e.contains("gone.bin") && e.contains("buffer 0"),
        "{e}"
    );
    // A missing texture does not matter: only the geometry is read.
    let p = square_gltf(dir.path(), "textured.gltf", "sq.bin", "no-such-skin.png");
    let raw = mesh::gltf_load::read(&p).unwrap();
    assert_eq!(raw.positions.len(), 3);
}
