//! Recordings in MATLAB's .mat format (level 5, what MATLAB's default `save` and SciPy's
//! `savemat` write, compressed or not), read with the `matfile` crate: each numeric
//! vector (N x 1 or 1 x N, N > 1) becomes a column named by its variable, as a CSV
//! column is by its header; scalars, text and other arrays are left out. A v7.3 file is
//! HDF5, which this reader does not read: it is refused with that reason.

use super::Table;
use crate::error::InputError;

/// The text at the start of every MAT file's 128-byte header.
const MAGIC: &[u8] = b"MATLAB";

/// Whether `bytes` start like a MAT file.
pub fn is_mat(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC) && bytes.len() >= 128
}

/// The numeric vectors of a MAT file as a table; `file` names it in errors (where a
/// row is meant, the sample's number stands for the line).
pub fn parse_mat(bytes: &[u8], file: &str) -> Result<Table, InputError> {
    let fail = |message: String| InputError { file: file.to_string(), line: None, field: None, message };
    let header = String::from_utf8_lossy(&bytes[..bytes.len().min(116)]).into_owned();
    if header.starts_with("MATLAB 7.3") || header.contains("HDF5") {
        return Err(fail(
            "a MATLAB v7.3 file (HDF5), which frictionid does not read: save it with `save(name, '-v7')`, \
             or as CSV"
                .into(),
        ));
    }
    if let Some(at) = cut_short(bytes) {
        return Err(fail(format!(
            "not a readable MATLAB level-5 file: it is cut short (the variable at byte {at} runs past its end, \
             {} bytes)",
            bytes.len()
        )));
    }
    let mf = matfile::MatFile::parse(bytes)
        .map_err(|e| fail(format!("not a readable MATLAB level-5 file: {e:?}")))?;
    let mut header = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    for a in mf.arrays() {
        let size = a.size();
        let n: usize = size.iter().product();
        let vector = size.iter().filter(|&&d| d > 1).count() == 1 && n > 1;
        if !vector {
            continue;
        }
        let values = real_values(a.data()).ok_or_else(|| {
            fail(format!("variable `{}` is complex: a recording holds real numbers", a.name()))
        })?;
        if let Some(first) = columns.first() {
            if first.len() != values.len() {
                return Err(InputError {
                    file: file.to_string(),
                    line: None,
                    field: Some(a.name().to_string()),
                    message: format!(
                        "{} samples, where `{}` has {}: every vector of a recording has one value a sample",
                        values.len(),
                        header[0],
                        first.len()
                    ),
                });
            }
        }
        header.push(a.name().to_string());
        columns.push(values);
    }
    if columns.is_empty() {
        return Err(fail(
            "no numeric vector in this file (structs and cells are not read: save their fields as variables)"
                .into(),
        ));
    }
    let n = columns[0].len();
    Ok(Table { file: file.to_string(), header, columns, lines: (1..=n).collect(), header_line: 0 })
}

/// Where a variable of a level-5 file runs past the file's end, if one does (the
/// reader skips a variable it cannot finish, and a cut file would pass for one without
/// it). Each top-level element is an 8-byte tag (type, byte count) and its data, padded
/// to 8 bytes unless compressed (type 15).
fn cut_short(bytes: &[u8]) -> Option<usize> {
    let little = bytes.get(126..128) == Some(b"IM");
    let word = |at: usize| -> Option<u32> {
        let b: [u8; 4] = bytes.get(at..at + 4)?.try_into().ok()?;
        Some(if little { u32::from_le_bytes(b) } else { u32::from_be_bytes(b) })
    };
    let mut at = 128;
    while at < bytes.len() {
        let (Some(kind), Some(n)) = (word(at), word(at + 4)) else { return Some(at) };
        let end = at + 8 + n as usize;
        if end > bytes.len() {
            return Some(at);
        }
        at = if kind == 15 { end } else { end.div_ceil(8) * 8 };
    }
    None
}

/// The values of a real array as doubles; `None` if it is complex.
fn real_values(d: &matfile::NumericData) -> Option<Vec<f64>> {
    use matfile::NumericData as D;
    macro_rules! widen {
        ($real:expr, $imag:expr) => {
            if $imag.is_some() {
                None
            } else {
                Some($real.iter().map(|&v| v as f64).collect())
            }
        };
    }
    match d {
        D::Double { real, imag } => widen!(real, imag),
        D::Single { real, imag } => widen!(real, imag),
        D::Int8 { real, imag } => widen!(real, imag),
        D::UInt8 { real, imag } => widen!(real, imag),
        D::Int16 { real, imag } => widen!(real, imag),
        D::UInt16 { real, imag } => widen!(real, imag),
        D::Int32 { real, imag } => widen!(real, imag),
        D::UInt32 { real, imag } => widen!(real, imag),
        D::Int64 { real, imag } => widen!(real, imag),
        D::UInt64 { real, imag } => widen!(real, imag),
    }
}
