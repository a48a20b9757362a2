//! NumPy `.npz` export: float64 arrays as `.npy` members of an uncompressed zip (NPY format 1.0).

use softpneu::error::{ArgumentError, OutputError};
use softpneu::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// One named array: shape and row-major data.
pub struct Array<'a> {
    /// Member name without `.npy`.
    pub name: &'a str,
    /// Shape.
    pub shape: Vec<usize>,
    /// Row-major values.
    pub data: &'a [f64],
}

/// The bytes of one `.npy` file holding little-endian float64 values.
pub fn npy_bytes(shape: &[usize], data: &[f64]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_txt}, }}");
    // Magic (6) + version (2) + header length (2) + header + newline, padded to 64 bytes.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 8 * data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for x in data {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

/// Writes arrays to an `.npz` file.
pub fn write_npz(path: &Path, arrays: &[Array]) -> Result<()> {
    let io = |e: &dyn std::fmt::Display| Error::Output(OutputError::write(path.display(), e));
    let mut staged = crate::files::Staged::new(path)?;
    let file = staged.take_file().expect("a new stage holds its file");
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for a in arrays {
        if a.shape.iter().product::<usize>() != a.data.len() {
            return Err(Error::Argument(ArgumentError::invalid(
                "npz::write",
                "arrays",
                format!("array {} has {} values for shape {:?}", a.name, a.data.len(), a.shape),
            )));
        }
        zip.start_file(format!("{}.npy", a.name), opts).map_err(|e| io(&e))?;
        zip.write_all(&npy_bytes(&a.shape, a.data)).map_err(|e| io(&e))?;
    }
    zip.finish().map_err(|e| io(&e))?.sync_all().map_err(|e| io(&e))?;
    staged.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_aligned_and_data_follows() {
        let b = npy_bytes(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hl]).unwrap();
        assert!(header.contains("'shape': (2, 3)") && header.ends_with('\n'));
        assert_eq!(b.len(), 10 + hl + 48);
        assert_eq!(f64::from_le_bytes(b[10 + hl + 40..].try_into().unwrap()), 6.0);
    }
}
