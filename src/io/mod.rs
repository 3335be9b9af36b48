//! Files out: every output is written to a temporary name beside its target and renamed
//! into place, so an interrupted run never leaves half a file, and no output may be one
//! of the run's inputs.

pub mod driven;
pub mod rig;
pub mod tomlfile;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Write `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| Error::Io { path: path.to_path_buf(), source };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let tmp = temp_name(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

fn temp_name(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Refuse an output path that is one of the inputs.
pub fn check_not_input(out: &Path, inputs: &[&Path]) -> Result<()> {
    let canon = |p: &Path| std::fs::canonicalize(p).ok();
    if let Some(o) = canon(out) {
        for i in inputs {
            if canon(i).as_ref() == Some(&o) {
                return Err(Error::Usage(format!(
                    "refusing to overwrite the input {} with an output",
                    i.display()
                )));
            }
        }
    }
    Ok(())
}

/// A table of named columns as CSV text, numbers with 17 significant digits so that a
/// reader gets back the same doubles.
pub fn csv_text(columns: &[(&str, &dyn Fn(usize) -> String)], rows: usize) -> String {
    let mut s = String::with_capacity(rows * columns.len() * 20);
    let header: Vec<&str> = columns.iter().map(|c| c.0).collect();
    s.push_str(&header.join(","));
    s.push('\n');
    for i in 0..rows {
        for (j, c) in columns.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            s.push_str(&(c.1)(i));
        }
        s.push('\n');
    }
    s
}

/// Shortest decimal that reads back as the same double.
pub fn num(v: f64) -> String {
    format!("{v:?}")
}

/// A numeric table read from a CSV file, with the source line of every row so that
/// later checks can point at the line.
#[derive(Clone, Debug)]
pub struct Table {
    pub file: String,
    pub header: Vec<String>,
    pub columns: Vec<Vec<f64>>,
    pub lines: Vec<usize>,
    pub header_line: usize,
}

impl Table {
    /// The column named `name`, or an error that lists the columns there are.
    pub fn column(&self, name: &str) -> std::result::Result<&[f64], InputError> {
        match self.header.iter().position(|h| h == name) {
            Some(i) => Ok(&self.columns[i]),
            None => Err(InputError {
                file: self.file.clone(),
                line: Some(self.header_line),
                field: Some(name.to_string()),
                message: format!("no such column (the header has: {})", self.header.join(", ")),
            }),
        }
    }
}

use crate::error::InputError;

/// Read a CSV table of numbers: comma, semicolon or tab delimited (told apart by the
/// header line), a decimal comma where the delimiter is not a comma, `#` comment lines,
/// a UTF-8 BOM and CRLF line ends. Every field must be a finite number.
pub fn read_table(path: &Path) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let file = path.display().to_string();
    let rows = bytes.iter().filter(|b| **b == b'\n').count() as u64;
    if let Some(free) = available_memory() {
        check_fits(rows, free, &file)?;
    }
    let text = String::from_utf8(bytes).map_err(|e| InputError {
        file: file.clone(),
        line: None,
        field: None,
        message: format!("not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()),
    })?;
    Ok(parse_table(&text, &file)?)
}

/// Peak memory per sample of the heaviest run (the belt rig's identify): 265 bytes
/// measured on 10^7 samples (README, Limits), with a margin for the refinement.
pub const BYTES_PER_SAMPLE: u64 = 400;

/// Memory the system can still give (Linux's MemAvailable), if it says.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// A recording of `rows` rows must fit in `free` bytes at [`BYTES_PER_SAMPLE`]: past
/// that, a clear error now instead of an allocation failure later.
pub fn check_fits(rows: u64, free: u64, file: &str) -> std::result::Result<(), InputError> {
    let need = rows.saturating_mul(BYTES_PER_SAMPLE);
    if need <= free {
        return Ok(());
    }
    let gb = |b: u64| b as f64 / 1e9;
    Err(InputError {
        file: file.into(),
        line: None,
        field: None,
        message: format!(
            "{rows} rows need about {:.1} GB to process, more than the {:.1} GB this machine has free: \
             split the recording, or decimate it to the rate its dynamics need",
            gb(need),
            gb(free)
        ),
    })
}

/// Parse the text of a CSV table; `file` names it in errors.
pub fn parse_table(text: &str, file: &str) -> std::result::Result<Table, InputError> {
    let err = |line: Option<usize>, field: Option<String>, message: String| InputError {
        file: file.to_string(),
        line,
        field,
        message,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let (header_line, header_text) = text
        .lines()
        .enumerate()
        .find(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|(i, l)| (i + 1, l))
        .ok_or_else(|| err(None, None, "no header line: the file is empty or only comments".into()))?;
    let delimiter = if header_text.contains('\t') {
        b'\t'
    } else if header_text.contains(';') {
        b';'
    } else {
        b','
    };
    let decimal_comma = delimiter != b',';
    let mut rdr = csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .has_headers(true)
        .from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| err(Some(header_line), None, e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    for (i, h) in header.iter().enumerate() {
        if h.is_empty() {
            return Err(err(Some(header_line), None, format!("column {} has an empty name", i + 1)));
        }
        if header[..i].contains(h) {
            return Err(err(Some(header_line), Some(h.clone()), "the column name appears twice".into()));
        }
    }
    let mut columns = vec![Vec::new(); header.len()];
    let mut lines = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize);
            err(line, None, e.to_string())
        })?;
        let line = rec.position().map(|p| p.line() as usize).unwrap_or(0);
        if rec.iter().all(|f| f.is_empty()) {
            continue;
        }
        if rec.len() != header.len() {
            return Err(err(
                Some(line),
                None,
                format!("{} fields where the header has {}", rec.len(), header.len()),
            ));
        }
        for (j, field) in rec.iter().enumerate() {
            let s = if decimal_comma { field.replace(',', ".") } else { field.to_string() };
            let v: f64 = s.parse().map_err(|_| {
                err(Some(line), Some(header[j].clone()), format!("`{field}` is not a number"))
            })?;
            if !v.is_finite() {
                return Err(err(
                    Some(line),
                    Some(header[j].clone()),
                    format!("`{field}` is not a finite number"),
                ));
            }
            columns[j].push(v);
        }
        lines.push(line);
    }
    if lines.is_empty() {
        return Err(err(Some(header_line), None, "no data rows after the header".into()));
    }
    Ok(Table { file: file.to_string(), header, columns, lines, header_line })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_recording_past_the_memory_is_refused_with_its_size() {
        assert!(check_fits(10_000_000, 24_000_000_000, "a.csv").is_ok());
        let e = check_fits(100_000_000, 24_000_000_000, "big.csv").unwrap_err().to_string();
        assert!(
            e.contains("big.csv") && e.contains("100000000 rows need about 40.0 GB") && e.contains("24.0 GB"),
            "{e}"
        );
        assert!(check_fits(u64::MAX, 1, "x.csv").is_err());
    }
}
