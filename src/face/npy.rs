//! NumPy `.npy` / `.npz` arrays of face data: frame stacks `[T, N, 3]` (float32 or float64,
//! C order) and rigid head poses `[T, 4, 4]`, read and written through the `npyz` crate.
//!
//! Everything read is returned as `f64`; nothing is converted between units here (the
//! manifest does that).

use std::fs::File;
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use npyz::{DType, NpyFile, TypeChar, WriterBuilder};

/// Float width of an array on disk.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Precision {
    /// 32-bit floats (`<f4`), the usual choice for mesh data.
    #[default]
    F32,
    /// 64-bit floats (`<f8`).
    F64,
}

/// A float array read from a `.npy` file (or one member of a `.npz`), widened to `f64`.
#[derive(Clone, Debug, PartialEq)]
pub struct FloatArray {
    /// The array's shape, outermost first.
    pub shape: Vec<usize>,
    /// The values in C (row-major) order.
    pub data: Vec<f64>,
    /// What the file stored.
    pub precision: Precision,
}

/// Why an array could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    /// The file could not be opened, read or written.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The element type is not float32/float64.
    #[error("{path}: dtype {dtype} is not supported (expected float32 <f4 or float64 <f8)")]
    DType {
        /// The file.
        path: PathBuf,
        /// The dtype found.
        dtype: String,
    },
    /// The array is stored in Fortran order.
    #[error("{path}: Fortran-order arrays are not supported (save with C order)")]
    FortranOrder {
        /// The file.
        path: PathBuf,
    },
    /// The array's shape is not what the caller needs.
    #[error("{path}: array has shape {found:?}, expected {expected}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// The shape found.
        found: Vec<usize>,
        /// What was expected, in words.
        expected: String,
    },
    /// An `.npz` archive lacks the requested array.
    #[error("{path}: no array named {name:?} (archive holds {available:?})")]
    MissingArray {
        /// The archive.
        path: PathBuf,
        /// The requested name.
        name: String,
        /// The names present.
        available: Vec<String>,
    },
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> NpyError + '_ {
    move |source| NpyError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Decodes fixed-width floats; done here rather than through `npyz`'s generic readers,
/// which would be compiled (slowly, unoptimised) into this crate for every element.
fn decode_floats(raw: &[u8], width: usize, big: bool, count: usize) -> Option<Vec<f64>> {
    let raw = raw.get(..count.checked_mul(width)?)?;
    Some(match (width, big) {
        (4, false) => raw
            .chunks_exact(4)
            .map(|c| f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
            .collect(),
        (4, true) => raw
            .chunks_exact(4)
            .map(|c| f64::from(f32::from_be_bytes([c[0], c[1], c[2], c[3]])))
            .collect(),
        (8, big) => raw
            .chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                if big {
                    f64::from_be_bytes(a)
                } else {
                    f64::from_le_bytes(a)
                }
            })
            .collect(),
        _ => return None,
    })
}

/// Reads a whole float array from the bytes of a `.npy` file.
fn read_float(bytes: &[u8], path: &Path) -> Result<FloatArray, NpyError> {
    let npy = NpyFile::new(bytes).map_err(io_err(path))?;
    if npy.order() == npyz::Order::Fortran {
        return Err(NpyError::FortranOrder {
            path: path.to_path_buf(),
        });
    }
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let count = shape
        .iter()
        .try_fold(1usize, |a, &b| a.checked_mul(b))
        .ok_or_else(|| NpyError::Shape {
            path: path.to_path_buf(),
            found: shape.clone(),
            expected: "a shape whose size fits in memory".into(),
        })?;
    let dtype = npy.dtype();
    let (width, big) = match &dtype {
        DType::Plain(ts) if ts.type_char() == TypeChar::Float => (
            ts.size_field() as usize,
            ts.endianness() == npyz::Endianness::Big,
        ),
        _ => (0, false),
    };
    let precision = match width {
        4 => Precision::F32,
        8 => Precision::F64,
        _ => {
            return Err(NpyError::DType {
                path: path.to_path_buf(),
                dtype: dtype.descr(),
            });
        }
    };
    let raw = npy.into_inner();
    let data = decode_floats(raw, width, big, count).ok_or_else(|| NpyError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::UnexpectedEof,
            format!(
                "file holds {} data bytes, shape {shape:?} needs {}",
                raw.len(),
                count.saturating_mul(width)
            ),
        ),
    })?;
    Ok(FloatArray {
        shape,
        data,
        precision,
    })
}

/// Reads a float32/float64 `.npy` file of any shape.
pub fn read_array(path: &Path) -> Result<FloatArray, NpyError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    read_float(&bytes, path)
}

/// Names of the arrays in an `.npz` archive.
pub fn npz_names(path: &Path) -> Result<Vec<String>, NpyError> {
    let archive = npyz::npz::NpzArchive::open(path).map_err(io_err(path))?;
    Ok(archive.array_names().map(str::to_string).collect())
}

/// The raw `.npy` bytes of member `name` (read whole: parsing from memory is much faster
/// than element by element through the decompressor).
fn member_bytes(path: &Path, name: &str) -> Result<Vec<u8>, NpyError> {
    let mut archive = npyz::npz::NpzArchive::open(path).map_err(io_err(path))?;
    let available: Vec<String> = archive.array_names().map(str::to_string).collect();
    if !available.iter().any(|a| a == name) {
        return Err(NpyError::MissingArray {
            path: path.to_path_buf(),
            name: name.to_string(),
            available,
        });
    }
    let file = npyz::npz::file_name_from_array_name(name);
    let mut member = archive
        .zip_archive()
        .by_name(&file)
        .map_err(|e| NpyError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
    let mut bytes = Vec::with_capacity(member.size() as usize);
    member.read_to_end(&mut bytes).map_err(io_err(path))?;
    Ok(bytes)
}

fn open_member<'b>(bytes: &'b [u8], path: &Path) -> Result<NpyFile<&'b [u8]>, NpyError> {
    NpyFile::new(bytes).map_err(io_err(path))
}

/// Reads the float array `name` from an `.npz` archive.
pub fn read_npz_array(path: &Path, name: &str) -> Result<FloatArray, NpyError> {
    let bytes = member_bytes(path, name)?;
    read_float(&bytes, path)
}

/// Reads the int32/int64 array `name` from an `.npz` archive, with its shape.
pub fn read_npz_ints(path: &Path, name: &str) -> Result<(Vec<usize>, Vec<i64>), NpyError> {
    let bytes = member_bytes(path, name)?;
    let npy = open_member(&bytes, path)?;
    let shape: Vec<usize> = npy.shape().iter().map(|&s| s as usize).collect();
    let dtype = npy.dtype();
    let data = match &dtype {
        DType::Plain(ts) if ts.type_char() == TypeChar::Int && ts.size_field() == 4 => {
            let v: Vec<i32> = npy.into_vec().map_err(io_err(path))?;
            v.into_iter().map(i64::from).collect()
        }
        DType::Plain(ts) if ts.type_char() == TypeChar::Int && ts.size_field() == 8 => {
            npy.into_vec::<i64>().map_err(io_err(path))?
        }
        _ => {
            return Err(NpyError::DType {
                path: path.to_path_buf(),
                dtype: dtype.descr(),
            });
        }
    };
    Ok((shape, data))
}

/// Reads the unicode string array `name` (numpy `<U..`) from an `.npz` archive.
pub fn read_npz_strings(path: &Path, name: &str) -> Result<Vec<String>, NpyError> {
    let bytes = member_bytes(path, name)?;
    let npy = open_member(&bytes, path)?;
    let dtype = npy.dtype();
    npy.into_vec::<String>().map_err(|_| NpyError::DType {
        path: path.to_path_buf(),
        dtype: dtype.descr(),
    })
}

/// Checks that `a` has shape `[T, N, 3]` and returns `(T, N)`.
pub fn frames_shape(a: &FloatArray, path: &Path) -> Result<(usize, usize), NpyError> {
    match a.shape[..] {
        [t, n, 3] => Ok((t, n)),
        _ => Err(NpyError::Shape {
            path: path.to_path_buf(),
            found: a.shape.clone(),
            expected: "[T, N, 3] (frames x vertices x xyz)".into(),
        }),
    }
}

/// Checks that `a` has shape `[T, 4, 4]` and returns `T`.
pub fn poses_shape(a: &FloatArray, path: &Path) -> Result<usize, NpyError> {
    match a.shape[..] {
        [t, 4, 4] => Ok(t),
        _ => Err(NpyError::Shape {
            path: path.to_path_buf(),
            found: a.shape.clone(),
            expected: "[T, 4, 4] (one rigid transform per frame)".into(),
        }),
    }
}

/// Reads a `[T, N, 3]` frame stack; returns the array and `(T, N)`.
pub fn read_frames(path: &Path) -> Result<(FloatArray, usize, usize), NpyError> {
    let a = read_array(path)?;
    let (t, n) = frames_shape(&a, path)?;
    Ok((a, t, n))
}

/// Reads a `[T, 4, 4]` pose stack as row-major 4x4 blocks.
pub fn read_poses(path: &Path) -> Result<(FloatArray, usize), NpyError> {
    let a = read_array(path)?;
    let t = poses_shape(&a, path)?;
    Ok((a, t))
}

fn dtype_of(precision: Precision) -> DType {
    let ts: npyz::TypeStr = match precision {
        Precision::F32 => "<f4",
        Precision::F64 => "<f8",
    }
    .parse()
    .expect("static type strings parse");
    DType::Plain(ts)
}

/// The data bytes of `data` at `precision`, little endian.
fn encode(data: &[f64], precision: Precision) -> Vec<u8> {
    match precision {
        Precision::F32 => data
            .iter()
            .flat_map(|&x| (x as f32).to_le_bytes())
            .collect(),
        Precision::F64 => data.iter().flat_map(|&x| x.to_le_bytes()).collect(),
    }
}

/// Writes an npy header (through `npyz`) then the raw little-endian data to `w`.
fn write_npy_to<W: Write>(
    w: W,
    shape: &[usize],
    data: &[f64],
    precision: Precision,
) -> std::io::Result<()> {
    let count: usize = shape.iter().product();
    if count != data.len() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("shape {shape:?} needs {count} values, {} given", data.len()),
        ));
    }
    let shape64: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
    let mut w = npyz::WriteOptions::new_header_only()
        .dtype(dtype_of(precision))
        .shape(&shape64)
        .writer(w)
        .write_header_only()?;
    w.write_all(&encode(data, precision))?;
    w.flush()
}

/// Writes `data` (C order) with `shape` to a `.npy` file.
pub fn write_array(
    path: &Path,
    shape: &[usize],
    data: &[f64],
    precision: Precision,
) -> Result<(), NpyError> {
    let file = File::create(path).map_err(io_err(path))?;
    write_npy_to(BufWriter::new(file), shape, data, precision).map_err(io_err(path))
}

/// Writes named float arrays `(name, shape, data)` into one `.npz` archive (deflated).
pub fn write_npz(
    path: &Path,
    arrays: &[(&str, &[usize], &[f64])],
    precision: Precision,
) -> Result<(), NpyError> {
    let zip_err = |e: npyz::zip::result::ZipError| NpyError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    };
    let file = File::create(path).map_err(io_err(path))?;
    let mut zip = npyz::zip::ZipWriter::new(BufWriter::new(file));
    for (name, shape, data) in arrays {
        let options = npyz::zip::write::FileOptions::default()
            .compression_method(npyz::zip::CompressionMethod::Deflated);
        zip.start_file(npyz::npz::file_name_from_array_name(name), options)
            .map_err(zip_err)?;
        write_npy_to(&mut zip, shape, data, precision).map_err(io_err(path))?;
    }
    zip.finish().map_err(zip_err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_and_f64_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let data: Vec<f64> = (0..2 * 3 * 3).map(|i| i as f64 * 0.5 - 3.0).collect();
        for p in [Precision::F32, Precision::F64] {
            let path = dir.path().join("a.npy");
            write_array(&path, &[2, 3, 3], &data, p).unwrap();
            let (a, t, n) = read_frames(&path).unwrap();
            assert_eq!((t, n, a.precision), (2, 3, p));
            assert_eq!(a.data, data);
        }
    }

    #[test]
    fn wrong_shape_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.npy");
        write_array(&path, &[4, 2], &[0.0; 8], Precision::F32).unwrap();
        let e = read_frames(&path).unwrap_err().to_string();
        assert!(e.contains("bad.npy") && e.contains("[4, 2]"), "{e}");
    }
}
