//! Reading Wavefront OBJ files into a [`RawMesh`] with `tobj` (triangulated, one index per vertex; all
//! objects of the file; normals and vertex colours when present; materials ignored).

use std::path::Path;

use super::{MeshError, RawMesh};

/// Reads the triangles of an OBJ file.
pub fn read(path: &Path) -> Result<RawMesh, MeshError> {
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    // tobj's errors name no line: the vertex and face lines are checked here first.
    check_lines(&String::from_utf8_lossy(&bytes)).map_err(|(line, message)| MeshError::Obj {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    })?;
    let mut reader = std::io::Cursor::new(bytes);
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    // Materials are not needed; a missing .mtl must not fail the load.
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed)).map_err(
            |e| MeshError::Obj {
                path: path.to_path_buf(),
                message: e.to_string(),
            },
        )?;
    let mut out = RawMesh::default();
    for model in models {
        let m = model.mesh;
        let positions: Vec<[f32; 3]> = m
            .positions
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let normals: Vec<[f32; 3]> = m
            .normals
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let colors: Vec<[f32; 3]> = m
            .vertex_color
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]].map(super::srgb_to_linear))
            .collect();
        out.append(RawMesh {
            positions,
            normals,
            colors,
            indices: m.indices,
        });
    }
    if out.indices.is_empty() {
        return Err(MeshError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// Checks the `v`, `vt`, `vn` and `f` lines of an OBJ text: numbers where numbers belong, faces of at
/// least three vertices, and indices (1-based, or negative = relative to the vertices read so far) that
/// name existing vertices. The error is the 1-based line number and what is wrong.
fn check_lines(text: &str) -> Result<(), (usize, String)> {
    // Totals first: a positive index may name a vertex defined further down.
    let mut total = [0usize; 3];
    for line in text.lines() {
        match line.split_whitespace().next() {
            Some("v") => total[0] += 1,
            Some("vt") => total[1] += 1,
            Some("vn") => total[2] += 1,
            _ => {}
        }
    }
    const KINDS: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    let mut seen = [0usize; 3];
    for (i, line) in text.lines().enumerate() {
        let no = i + 1;
        let line = line.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        let values: Vec<&str> = words.collect();
        // Positions must be finite; texture coordinates and normals only numbers (some exporters write
        // `vn nan nan nan` for degenerate faces, and the loader recomputes bad normals).
        let numbers = |need: usize, what: &str, finite: bool| -> Result<(), (usize, String)> {
            if values.len() < need {
                return Err((
                    no,
                    format!("{what} needs {need} numbers, the line has {}", values.len()),
                ));
            }
            let bad = |v: &&&str| match v.parse::<f32>() {
                Ok(x) => finite && !x.is_finite(),
                Err(_) => true,
            };
            if let Some(v) = values.iter().find(bad) {
                let kind = if finite {
                    "a finite number"
                } else {
                    "a number"
                };
                return Err((no, format!("{what} value `{v}` is not {kind}")));
            }
            Ok(())
        };
        match key {
            "v" => {
                numbers(3, "a vertex position (v)", true)?;
                seen[0] += 1;
            }
            "vt" => {
                numbers(1, "a texture coordinate (vt)", false)?;
                seen[1] += 1;
            }
            "vn" => {
                numbers(3, "a normal (vn)", false)?;
                seen[2] += 1;
            }
            "f" => {
                // Faces of one or two corners are off-spec but were always read (as degenerate
                // triangles): they are not refused here.
                for corner in &values {
                    for (k, part) in corner.split('/').enumerate().take(3) {
                        if part.is_empty() && k > 0 {
                            continue; // `1//3`: no texture coordinate
                        }
                        if k > 0 && total[k] == 0 {
                            continue; // tobj ignores vt/vn indices of a file without vt/vn lines
                        }
                        let Ok(idx) = part.parse::<i64>() else {
                            return Err((
                                no,
                                format!("face corner `{corner}`: `{part}` is not an index"),
                            ));
                        };
                        let ok = if idx > 0 {
                            idx as u64 <= total[k] as u64
                        } else {
                            idx < 0 && idx.unsigned_abs() <= seen[k] as u64
                        };
                        if !ok {
                            return Err((
                                no,
                                format!(
                                    "face corner `{corner}`: {} index {idx} names no {} (the file has \
                                     {}; indices start at 1)",
                                    KINDS[k], KINDS[k], total[k]
                                ),
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::check_lines;

    #[test]
    fn bad_lines_are_found_by_number() {
        let ok = "# a square\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\nf -4 -2 -1\n";
        assert_eq!(check_lines(ok), Ok(()));
        // What tobj reads and the check must let through: vt/vn indices in a file without vt/vn lines,
        // faces of two corners, non-finite normals, w components, colours, tabs, other line kinds.
        for fine in [
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1/1/1 2/2/2 3/3/3\n",
            "v 0 0 0\nv 1 0 0\nf 1 2\n",
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nvn nan nan nan\nf 1//1 2//1 3//1\n",
            "v 0 0 0 1.0\nv 1 0 0 0.5 0.5 0.5\nv\t1 1 0\nl 1 2\np 3\nvp 0.5\nf 1 2 3\n",
        ] {
            assert_eq!(check_lines(fine), Ok(()), "{fine:?}");
        }
        let cases = [
            ("v 0 0 0\nv 1 0\n", 2, "needs 3 numbers"),
            ("v 0 0 0\nv a b c\n", 2, "`a`"),
            ("v 0 0 nan\n", 1, "`nan`"),
            ("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 4\n", 4, "index 4"),
            ("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 0 1 2\n", 4, "index 0"),
            ("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 x\n", 4, "`x`"),
            (
                "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/5 2/1 3/1\n",
                5,
                "texture coordinate index 5",
            ),
            ("v 0 0 0\nf -1 -2 -3\nv 1 0 0\nv 1 1 0\n", 2, "index -2"),
        ];
        for (text, line, words) in cases {
            let (no, msg) = check_lines(text).unwrap_err();
            assert_eq!(no, line, "{text:?}: {msg}");
            assert!(msg.contains(words), "{text:?}: {msg}");
        }
    }
}
