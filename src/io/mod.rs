//! Files out: every output is written to a temporary name beside its target and renamed
//! into place, so an interrupted run never leaves half a file; a report folder is staged
//! whole and swapped into place in one rename ([`Staged`]). No output may be one of the
//! run's inputs, and only regular files are replaced: a device, FIFO, socket or symbolic
//! link as an output is refused.

pub mod driven;
pub mod mat;
pub mod model_file;
pub mod rig;
pub mod slider;
pub mod tomlfile;

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Refuse an output path that exists as anything but a regular file: renaming a
/// temporary file over a device or a FIFO would replace the node (as root, destroy a
/// system device), and over a symbolic link would replace the link, not its target.
pub fn check_output(path: &Path) -> Result<()> {
    let Ok(meta) = std::fs::symlink_metadata(path) else { return Ok(()) };
    let kind = meta.file_type();
    let what = if kind.is_symlink() {
        "a symbolic link (give the path it points to)"
    } else if kind.is_file() {
        return Ok(());
    } else if kind.is_dir() {
        "a folder"
    } else {
        "not a regular file (a device, FIFO or socket)"
    };
    Err(Error::Usage(format!("refusing to write {}: it is {what}", path.display())))
}

/// Write `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    check_output(path)?;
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

/// Names a report folder holds; an existing `--out` with anything else in it is not an
/// earlier report and is not replaced.
fn is_report_file(name: &str) -> bool {
    matches!(
        name,
        "model.toml" | "model_base.toml" | "summary.json" | "report.md" | "report.html" | "sweep.csv"
    ) || name.ends_with(".png")
}

/// A report folder written as one unit: its files go into a fresh staging folder beside
/// the target (`.NAME.PID.tmp`), and [`Staged::commit`] swaps the two in one rename
/// (Linux `renameat2` with `RENAME_EXCHANGE`), the previous report then removed from the
/// staging name. A run that fails or is killed before the swap leaves the previous report
/// whole; its staging folder is removed when the `Staged` is dropped, or, after a kill,
/// by the next run beside it.
pub struct Staged {
    target: PathBuf,
    dir: PathBuf,
    done: bool,
}

impl Staged {
    /// Stage a report for `target`, a new folder or an earlier report: created before
    /// any work, so an unwritable place is found at once.
    pub fn new(target: &Path) -> Result<Staged> {
        let usage = |m: String| Err(Error::Usage(m));
        if let Ok(meta) = std::fs::symlink_metadata(target) {
            if meta.file_type().is_symlink() {
                return usage(format!(
                    "--out {} is a symbolic link; give the folder it points to",
                    target.display()
                ));
            }
            if !meta.is_dir() {
                return usage(format!("--out {} is a file; it must name a report folder", target.display()));
            }
            let io = |source| Error::Io { path: target.to_path_buf(), source };
            for entry in std::fs::read_dir(target).map_err(io)? {
                let entry = entry.map_err(io)?;
                let name = entry.file_name().to_string_lossy().into_owned();
                if !(is_report_file(&name) && entry.file_type().is_ok_and(|t| t.is_file())) {
                    return usage(format!(
                        "--out {} holds `{name}`, which is not a file a report writes: give a new folder or an earlier report's",
                        target.display()
                    ));
                }
            }
        }
        let absolute =
            std::path::absolute(target).map_err(|source| Error::Io { path: target.to_path_buf(), source })?;
        let (Some(parent), Some(name)) = (absolute.parent(), absolute.file_name()) else {
            return usage(format!("--out {} cannot be a report folder", target.display()));
        };
        let name = name.to_string_lossy().into_owned();
        let io = |source| Error::Io { path: parent.to_path_buf(), source };
        std::fs::create_dir_all(parent).map_err(io)?;
        remove_stale(parent, &name);
        let dir = parent.join(format!(".{name}.{}.tmp", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).map_err(|source| Error::Io { path: dir.clone(), source })?;
        Ok(Staged { target: absolute, dir, done: false })
    }

    /// The staging folder the report's files are written into.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where a file of the staging folder ends up.
    pub fn final_path(&self, staged: &Path) -> PathBuf {
        staged.file_name().map_or_else(|| self.target.clone(), |n| self.target.join(n))
    }

    /// Put the staged report in place of the target in one rename.
    pub fn commit(mut self) -> Result<()> {
        let io = |source| Error::Io { path: self.target.clone(), source };
        if std::fs::symlink_metadata(&self.target).is_err() {
            std::fs::rename(&self.dir, &self.target).map_err(io)?;
        } else if exchange(&self.dir, &self.target).is_ok() {
            let _ = std::fs::remove_dir_all(&self.dir);
        } else {
            // A file system without the exchange: the old report steps aside first.
            let old = self.dir.with_extension("old");
            std::fs::rename(&self.target, &old).map_err(io)?;
            if let Err(e) = std::fs::rename(&self.dir, &self.target) {
                let _ = std::fs::rename(&old, &self.target);
                return Err(io(e));
            }
            let _ = std::fs::remove_dir_all(&old);
        }
        self.done = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Swap two paths in one rename.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::os::unix::ffi::OsStrExt;
    let c = |p: &Path| std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(std::io::Error::other);
    let (ca, cb) = (c(a)?, c(b)?);
    // SAFETY: two valid NUL-terminated paths, relative to the working directory.
    let rc = unsafe {
        libc::renameat2(libc::AT_FDCWD, ca.as_ptr(), libc::AT_FDCWD, cb.as_ptr(), libc::RENAME_EXCHANGE)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::Error::from(std::io::ErrorKind::Unsupported))
}

/// Remove the staging folders of report `name` in `parent` that runs no longer alive
/// left behind (killed before their swap).
fn remove_stale(parent: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    let prefix = format!(".{name}.");
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else { continue };
        let Some(pid) = rest.strip_suffix(".tmp").or_else(|| rest.strip_suffix(".old")) else { continue };
        let alive = pid.parse::<u32>().is_ok_and(|p| Path::new(&format!("/proc/{p}")).exists());
        if pid.parse::<u32>().is_ok() && !alive {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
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
/// a UTF-8 BOM and CRLF line ends. Every field must be a finite number. A MATLAB .mat
/// file (told by its header) is read as the table of its vectors ([`mat`]).
pub fn read_table(path: &Path) -> Result<Table> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let file = path.display().to_string();
    if mat::is_mat(&bytes) {
        return Ok(mat::parse_mat(&bytes, &file)?);
    }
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

/// Memory this process can still get, if the system says: the lower of what the
/// system can give (Linux's MemAvailable) and what is left of the process's
/// address-space limit (`ulimit -v`) beyond the space it maps already.
pub fn available_memory() -> Option<u64> {
    let kb = |text: &str, key: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        Some(line.split_whitespace().nth(1)?.parse::<u64>().ok()? * 1024)
    };
    let free = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| kb(&t, "MemAvailable:"));
    let left = address_space_limit().map(|limit| {
        let mapped = std::fs::read_to_string("/proc/self/status").ok().and_then(|t| kb(&t, "VmSize:"));
        limit.saturating_sub(mapped.unwrap_or(0))
    });
    match (free, left) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// The process's address-space limit in bytes, if one is set.
#[cfg(unix)]
fn address_space_limit() -> Option<u64> {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes the struct it is given.
    let rc = unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) };
    (rc == 0 && lim.rlim_cur != libc::RLIM_INFINITY).then_some(lim.rlim_cur)
}

#[cfg(not(unix))]
fn address_space_limit() -> Option<u64> {
    None
}

/// Refuse two inputs that are one file (by any path: the same path twice, a `./` alias,
/// a symbolic link): fitted twice, a recording would count double and its standard
/// errors shrink by 1/sqrt(2). Recordings must also differ in their names (file name
/// without extension), which name their figures.
pub fn check_distinct(paths: &[PathBuf]) -> Result<()> {
    let mut seen: Vec<(PathBuf, &Path)> = Vec::new();
    for p in paths {
        let canon = std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
        if let Some((_, first)) = seen.iter().find(|(c, _)| *c == canon) {
            return Err(Error::Usage(format!(
                "{} and {} are the same file: give each recording once",
                first.display(),
                p.display()
            )));
        }
        seen.push((canon, p));
    }
    for (i, a) in paths.iter().enumerate() {
        for b in &paths[..i] {
            if a.file_stem() == b.file_stem() {
                return Err(Error::Usage(format!(
                    "{} and {} share the name `{}`, which names each recording's figures: rename one",
                    b.display(),
                    a.display(),
                    a.file_stem().unwrap_or_default().to_string_lossy()
                )));
            }
        }
    }
    Ok(())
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

/// A field as an error quotes it: at most 40 characters, and the length of the rest
/// (a line of 10 MB is named, not printed).
pub fn excerpt(field: &str) -> String {
    match field.char_indices().nth(40) {
        None => field.to_string(),
        Some((cut, _)) => format!("{}... ({} bytes)", &field[..cut], field.len()),
    }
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
                err(Some(line), Some(excerpt(&header[j])), format!("`{}` is not a number", excerpt(field)))
            })?;
            if !v.is_finite() {
                return Err(err(
                    Some(line),
                    Some(header[j].clone()),
                    format!("`{}` is not a finite number", excerpt(field)),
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

    /// A write that fails while a report is staged (injected: a file where a folder is
    /// needed, as a full disk fails a write) drops the stage: the previous report is
    /// whole and nothing is left beside it; a commit replaces it whole.
    #[test]
    fn a_staged_report_is_whole_or_absent() {
        let d = std::env::temp_dir().join(format!("frictionid-staged-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let out = d.join("report");
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("model.toml"), "old").unwrap();
        std::fs::write(out.join("old.png"), "old").unwrap();
        let listing = |p: &Path| {
            let mut v: Vec<String> = std::fs::read_dir(p)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        };
        let failed = (|| {
            let staged = Staged::new(&out)?;
            write_atomic(&staged.dir().join("model.toml"), b"new")?;
            write_atomic(&staged.dir().join("model.toml").join("figure.png"), b"new")?;
            staged.commit()
        })();
        assert!(failed.is_err());
        assert_eq!(listing(&d), ["report"]);
        assert_eq!(listing(&out), ["model.toml", "old.png"]);
        assert_eq!(std::fs::read_to_string(out.join("model.toml")).unwrap(), "old");
        let staged = Staged::new(&out).unwrap();
        write_atomic(&staged.dir().join("model.toml"), b"new").unwrap();
        staged.commit().unwrap();
        assert_eq!(listing(&d), ["report"]);
        assert_eq!(listing(&out), ["model.toml"]);
        assert_eq!(std::fs::read_to_string(out.join("model.toml")).unwrap(), "new");
        let _ = std::fs::remove_dir_all(&d);
    }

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
