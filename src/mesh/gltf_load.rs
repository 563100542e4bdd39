//! Reading glTF 2.0 (`.gltf` with its buffers, or binary `.glb`) into a [`RawMesh`] with the `gltf`
//! crate: every triangle primitive of the default scene (or of the first scene, or of all meshes when
//! there is no scene), with node transforms applied, normals and `COLOR_0` when present.

use std::path::Path;

use super::{MeshError, RawMesh};

type Mat4 = [[f32; 4]; 4]; // column-major, as gltf gives it

fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut r = [[0.0f32; 4]; 4];
    for (c, col) in r.iter_mut().enumerate() {
        for (row, out) in col.iter_mut().enumerate() {
            *out = (0..4).map(|k| a[k][row] * b[c][k]).sum();
        }
    }
    r
}

const IDENTITY: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

fn transform_point(m: &Mat4, p: [f32; 3]) -> [f32; 3] {
    std::array::from_fn(|r| m[0][r] * p[0] + m[1][r] * p[1] + m[2][r] * p[2] + m[3][r])
}

/// Normals transform by the inverse transpose of the linear part; the cofactor matrix is that up to a
/// positive factor (for a positive determinant), and we re-normalise anyway.
fn transform_normal(m: &Mat4, n: [f32; 3]) -> [f32; 3] {
    let a = |r: usize, c: usize| m[c][r];
    let cof = [
        [
            a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1),
            a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2),
            a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0),
        ],
        [
            a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2),
            a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0),
            a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1),
        ],
        [
            a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1),
            a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2),
            a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0),
        ],
    ];
    let det = a(0, 0) * cof[0][0] + a(0, 1) * cof[0][1] + a(0, 2) * cof[0][2];
    let s = if det < 0.0 { -1.0 } else { 1.0 };
    let v: [f32; 3] =
        std::array::from_fn(|r| s * (cof[r][0] * n[0] + cof[r][1] * n[1] + cof[r][2] * n[2]));
    super::normalize(v)
}

/// The document and its buffers (images are not read: only the geometry is used, so a missing texture
/// does not stop the mesh from loading). A buffer that cannot be read is named by its URI and file.
fn import_geometry(path: &Path) -> Result<(gltf::Document, Vec<gltf::buffer::Data>), MeshError> {
    let invalid = |message: String| MeshError::Gltf {
        path: path.to_path_buf(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let gltf::Gltf { document, mut blob } = gltf::Gltf::from_reader(std::io::BufReader::new(file))
        .map_err(|e| match e {
            gltf::Error::Io(source) => MeshError::Io {
                path: path.to_path_buf(),
                source,
            },
            other => invalid(other.to_string()),
        })?;
    let base = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let what = match buffer.source() {
            gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                format!("buffer {} (embedded data URI)", buffer.index())
            }
            gltf::buffer::Source::Uri(uri) => format!(
                "buffer {} ({uri}, looked for at {})",
                buffer.index(),
                base.join(uri).display()
            ),
            gltf::buffer::Source::Bin => {
                format!("buffer {} (the GLB binary chunk)", buffer.index())
            }
        };
        let data = gltf::buffer::Data::from_source_and_blob(buffer.source(), Some(base), &mut blob)
            .map_err(|e| invalid(format!("{what} cannot be read: {e}")))?;
        if data.len() < buffer.length() {
            return Err(invalid(format!(
                "{what} holds {} bytes, the file declares {}",
                data.len(),
                buffer.length()
            )));
        }
        buffers.push(data);
    }
    Ok((document, buffers))
}

/// Reads the triangles of a glTF/GLB file.
pub fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let (doc, buffers) = import_geometry(path)?;
    let mut out = RawMesh::default();
    let mut add = |mesh: gltf::Mesh<'_>, m: &Mat4| -> Result<(), MeshError> {
        for prim in mesh.primitives() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            // The gltf reader asserts (panics) on a buffer view whose byte stride is shorter than
            // one element of its accessor; such a file is refused here instead.
            for acc in prim.attributes().map(|(_, a)| a).chain(prim.indices()) {
                if let Some(stride) = acc.view().and_then(|v| v.stride())
                    && stride < acc.size()
                {
                    return Err(MeshError::Invalid {
                        path: path.to_path_buf(),
                        reason: format!(
                            "mesh `{}`: accessor {} has a byte stride of {stride}, shorter than its \
                             {}-byte elements",
                            mesh.name().unwrap_or("?"),
                            acc.index(),
                            acc.size()
                        ),
                    });
                }
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
            let Some(pos) = reader.read_positions() else {
                continue;
            };
            let positions: Vec<[f32; 3]> = pos.map(|p| transform_point(m, p)).collect();
            let n = positions.len();
            let normals: Vec<[f32; 3]> = reader
                .read_normals()
                .map(|it| it.map(|v| transform_normal(m, v)).collect())
                .unwrap_or_default();
            let colors: Vec<[f32; 3]> = reader
                .read_colors(0)
                .map(|c| c.into_rgb_f32().collect())
                .unwrap_or_default();
            let indices: Vec<u32> = match reader.read_indices() {
                Some(ix) => ix.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if normals.len() != n && !normals.is_empty() || colors.len() != n && !colors.is_empty()
            {
                return Err(MeshError::Invalid {
                    path: path.to_path_buf(),
                    reason: format!(
                        "mesh `{}`: attribute counts differ from the {n} positions",
                        mesh.name().unwrap_or("?")
                    ),
                });
            }
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::Invalid {
                    path: path.to_path_buf(),
                    reason: format!(
                        "mesh `{}`: index {bad} out of range ({n} vertices)",
                        mesh.name().unwrap_or("?")
                    ),
                });
            }
            out.append(RawMesh {
                positions,
                normals,
                colors,
                indices,
            });
        }
        Ok(())
    };
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(scene) => {
            let mut stack: Vec<(gltf::Node<'_>, Mat4)> =
                scene.nodes().map(|n| (n, IDENTITY)).collect();
            let mut visited = 0usize;
            while let Some((node, parent)) = stack.pop() {
                visited += 1;
                if visited > 100_000 {
                    return Err(MeshError::Invalid {
                        path: path.to_path_buf(),
                        reason: "node hierarchy too deep or cyclic".into(),
                    });
                }
                let world = mul(&parent, &node.transform().matrix());
                if let Some(mesh) = node.mesh() {
                    add(mesh, &world)?;
                }
                stack.extend(node.children().map(|c| (c, world)));
            }
        }
        None => {
            for mesh in doc.meshes() {
                add(mesh, &IDENTITY)?;
            }
        }
    }
    if out.indices.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_helpers() {
        // Translation by (1,2,3) after a scale of 2 along x.
        let t: Mat4 = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [1.0, 2.0, 3.0, 1.0],
        ];
        let s: Mat4 = [
            [2.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let m = mul(&t, &s);
        assert_eq!(transform_point(&m, [1.0, 1.0, 1.0]), [3.0, 3.0, 4.0]);
        // A normal of the plane x + y = 0 scaled by 2 along x becomes ∝ (1, 2, 0).
        let n = transform_normal(&m, [1.0, 1.0, 0.0]);
        assert!((n[1] / n[0] - 2.0).abs() < 1e-6, "{n:?}");
    }
}
