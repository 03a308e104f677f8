//! Wavefront OBJ meshes: one mesh per file, and a folder of OBJ files as the frames of a
//! sequence (in natural name order).
//!
//! The reader keeps vertices exactly in file order, including vertices no face uses, because
//! vertex i of every frame must be the same point of the face. (General OBJ loaders such as
//! `tobj` reorder vertices by first use in a face and drop unused ones, which would break that
//! one-to-one correspondence, so this module parses the `v` and `f` records itself.) Texture
//! and normal references in `f` records are accepted and ignored; other records are skipped.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use super::mesh::{Mesh, Polygons};

/// Why an OBJ file or folder could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    /// The file or folder could not be read or written.
    #[error("{path}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A record could not be parsed.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A folder holds no `.obj` file.
    #[error("{path}: folder holds no .obj files")]
    EmptyFolder {
        /// The folder.
        path: PathBuf,
    },
    /// Frames in a folder have different vertex counts.
    #[error("{path}: {found} vertices, but the first frame ({first}) has {expected}")]
    VertexCount {
        /// The offending frame file.
        path: PathBuf,
        /// Its vertex count.
        found: usize,
        /// The first frame's file.
        first: PathBuf,
        /// The first frame's vertex count.
        expected: usize,
    },
}

fn parse_err(path: &Path, line: usize, message: String) -> ObjError {
    ObjError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    }
}

/// Parses OBJ text; `path` only names the source in errors.
pub fn parse_obj(text: &str, path: &Path) -> Result<Mesh, ObjError> {
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<(usize, Vec<i64>)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("").trim();
        let mut parts = line.split_whitespace();
        match parts.next() {
            Some("v") => {
                let mut xyz = [0.0; 3];
                for (k, c) in xyz.iter_mut().enumerate() {
                    let tok = parts.next().ok_or_else(|| {
                        parse_err(path, line_no, format!("vertex has {k} coordinates, need 3"))
                    })?;
                    let value: f64 = tok.parse().map_err(|_| {
                        parse_err(path, line_no, format!("{tok:?} is not a number"))
                    })?;
                    if !value.is_finite() {
                        return Err(parse_err(path, line_no, format!("non-finite {tok:?}")));
                    }
                    *c = value;
                }
                vertices.push(xyz);
            }
            Some("f") => {
                let mut idx = Vec::new();
                for tok in parts {
                    let first = tok.split('/').next().unwrap_or("");
                    let v: i64 = first.parse().map_err(|_| {
                        parse_err(path, line_no, format!("{tok:?} is not a vertex reference"))
                    })?;
                    idx.push(v);
                }
                if idx.len() < 3 {
                    return Err(parse_err(
                        path,
                        line_no,
                        format!("face has {} vertices, need at least 3", idx.len()),
                    ));
                }
                faces.push((line_no, idx));
            }
            _ => {}
        }
    }
    let n = vertices.len() as i64;
    let mut polygons: Polygons = Vec::with_capacity(faces.len());
    for (line_no, idx) in faces {
        let mut poly = Vec::with_capacity(idx.len());
        for v in idx {
            // OBJ indices are 1-based; negative ones count back from the last vertex so far.
            let zero_based = if v > 0 { v - 1 } else { n + v };
            if v == 0 || zero_based < 0 || zero_based >= n {
                return Err(parse_err(
                    path,
                    line_no,
                    format!("vertex reference {v} out of range (file has {n} vertices)"),
                ));
            }
            poly.push(zero_based as u32);
        }
        polygons.push(poly);
    }
    Ok(Mesh::new(vertices, polygons))
}

/// Reads one OBJ mesh (vertices in file order, polygons as written).
pub fn read_obj(path: &Path) -> Result<Mesh, ObjError> {
    let text = fs::read_to_string(path).map_err(|source| ObjError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_obj(&text, path)
}

/// OBJ text for `mesh`, coordinates multiplied by `scale` (e.g. mm -> file units).
pub fn obj_text(mesh: &Mesh, scale: f64) -> String {
    let mut s = String::with_capacity(mesh.len() * 40 + mesh.polygons.len() * 24);
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {} {} {}", v[0] * scale, v[1] * scale, v[2] * scale);
    }
    for p in &mesh.polygons {
        s.push('f');
        for &i in p {
            let _ = write!(s, " {}", i + 1);
        }
        s.push('\n');
    }
    s
}

/// Writes `mesh` as OBJ (coordinates as given).
pub fn write_obj(path: &Path, mesh: &Mesh) -> Result<(), ObjError> {
    write_obj_scaled(path, mesh, 1.0)
}

/// Writes `mesh` as OBJ with coordinates multiplied by `scale`.
pub fn write_obj_scaled(path: &Path, mesh: &Mesh, scale: f64) -> Result<(), ObjError> {
    fs::write(path, obj_text(mesh, scale)).map_err(|source| ObjError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Compares file names naturally: digit runs compare as numbers ("f2" < "f10").
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let (mut x, mut y) = (a.as_bytes(), b.as_bytes());
    loop {
        match (x.first(), y.first()) {
            (None, None) => return a.cmp(b),
            (None, _) => return Ordering::Less,
            (_, None) => return Ordering::Greater,
            (Some(c), Some(d)) if c.is_ascii_digit() && d.is_ascii_digit() => {
                let lx = x.iter().take_while(|c| c.is_ascii_digit()).count();
                let ly = y.iter().take_while(|c| c.is_ascii_digit()).count();
                let (dx, dy) = (&x[..lx], &y[..ly]);
                let tx = dx.iter().skip_while(|&&c| c == b'0').count();
                let ty = dy.iter().skip_while(|&&c| c == b'0').count();
                let ord = tx.cmp(&ty).then_with(|| dx[lx - tx..].cmp(&dy[ly - ty..]));
                if ord != Ordering::Equal {
                    return ord;
                }
                x = &x[lx..];
                y = &y[ly..];
            }
            (Some(c), Some(d)) => {
                if c != d {
                    return c.cmp(d);
                }
                x = &x[1..];
                y = &y[1..];
            }
        }
    }
}

/// The `.obj` files of a folder in natural name order.
pub fn obj_files(dir: &Path) -> Result<Vec<PathBuf>, ObjError> {
    let io = |source| ObjError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = Vec::new();
    for entry in fs::read_dir(dir).map_err(io)? {
        let p = entry.map_err(io)?.path();
        let is_obj = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj"));
        if is_obj && p.is_file() {
            files.push(p);
        }
    }
    files.sort_by(|a, b| {
        let na = a
            .file_name()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default();
        let nb = b
            .file_name()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default();
        natural_cmp(&na, &nb)
    });
    if files.is_empty() {
        return Err(ObjError::EmptyFolder {
            path: dir.to_path_buf(),
        });
    }
    Ok(files)
}

/// Reads a folder of OBJ frames in natural name order; every frame must have the first
/// frame's vertex count. Returns the meshes and their file paths.
pub fn read_obj_folder(dir: &Path) -> Result<(Vec<Mesh>, Vec<PathBuf>), ObjError> {
    let files = obj_files(dir)?;
    let mut meshes: Vec<Mesh> = Vec::with_capacity(files.len());
    for f in &files {
        let m = read_obj(f)?;
        if let Some(first) = meshes.first()
            && first.len() != m.len()
        {
            return Err(ObjError::VertexCount {
                path: f.clone(),
                found: m.len(),
                first: files[0].clone(),
                expected: first.len(),
            });
        }
        meshes.push(m);
    }
    Ok((meshes, files))
}

/// Writes frames (flat vertex-major) as `frame_0000.obj`, ... into `dir` (created if
/// needed), each with `polygons`, coordinates multiplied by `scale`.
pub fn write_obj_folder(
    dir: &Path,
    frames: &[Vec<f64>],
    polygons: &Polygons,
    scale: f64,
) -> Result<(), ObjError> {
    fs::create_dir_all(dir).map_err(|source| ObjError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let width = frames.len().saturating_sub(1).to_string().len().max(4);
    for (t, f) in frames.iter().enumerate() {
        let mesh = Mesh::from_flat(f, polygons.clone());
        let path = dir.join(format!("frame_{t:0width$}.obj"));
        write_obj_scaled(&path, &mesh, scale)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_slashes_and_negative_indices() {
        let m = parse_obj(
            "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 9 9 9 # unused\nf 1/1/1 2//2 -2\n",
            Path::new("x.obj"),
        )
        .unwrap();
        assert_eq!(m.len(), 4);
        assert_eq!(m.polygons, vec![vec![0, 1, 2]]);
    }

    #[test]
    fn bad_records_name_the_line() {
        let e = parse_obj("v 0 0 0\nv 1 x 0\n", Path::new("b.obj")).unwrap_err();
        assert!(e.to_string().starts_with("b.obj:2:"), "{e}");
        let e = parse_obj("v 0 0 0\nf 1 2 3\n", Path::new("c.obj")).unwrap_err();
        assert!(e.to_string().contains("c.obj:2: vertex reference 2"), "{e}");
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["f10.obj", "f2.obj", "f1.obj", "f02b.obj"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, vec!["f1.obj", "f2.obj", "f02b.obj", "f10.obj"]);
    }
}
