//! Metric tables as CSV: a writer (header from field names, fixed
//! round-trippable float format, append mode for `--resume`) and a reader
//! (for resuming and for merging sweep shards).
//!
//! Format: RFC 4180, `,` separator, `\n` line ends, every row terminated.
//! Floats are written as the shortest decimal that parses back to the same
//! bits (Rust's `{}` for 1e−5 ≤ |v| < 1e16, `{:e}` outside), `NaN`, `inf`,
//! `-inf`; so the same values always give the same bytes. Strings containing
//! `,`, `"` or a line break are quoted with `"` doubled.

use super::files::atomic_write;
use std::fmt::{Display, LowerExp, Write as _};
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

/// One value that can be written as a CSV field.
pub trait CsvField {
    /// Append this value's field text (quoted if needed) to `out`.
    fn write_field(&self, out: &mut String);
}

/// Append the round-trippable text of `v` (see the module doc) to `out`.
pub fn format_f64(v: f64, out: &mut String) {
    format_float(v, v, (1e-5, 1e16), out);
}

/// Like [`format_f64`] for `f32` (shortest text that parses back as the same f32).
pub fn format_f32(v: f32, out: &mut String) {
    format_float(v, v as f64, (1e-5f32 as f64, 1e16f32 as f64), out);
}

/// Both formats: `x` is `v` widened to f64 (exact), `(lo, hi)` the plain-notation
/// range `[lo, hi)` of `|v|` in `v`'s own type, widened (so the test is the same).
fn format_float<T: Display + LowerExp>(v: T, x: f64, (lo, hi): (f64, f64), out: &mut String) {
    if x.is_nan() {
        out.push_str("NaN");
    } else if x.is_infinite() {
        out.push_str(if x > 0.0 { "inf" } else { "-inf" });
    } else if x == 0.0 || (lo..hi).contains(&x.abs()) {
        let _ = write!(out, "{v}");
    } else {
        let _ = write!(out, "{v:e}");
    }
}

impl CsvField for f64 {
    fn write_field(&self, out: &mut String) {
        format_f64(*self, out)
    }
}

impl CsvField for f32 {
    fn write_field(&self, out: &mut String) {
        format_f32(*self, out)
    }
}

macro_rules! int_field {
    ($($t:ty),*) => {$(
        impl CsvField for $t {
            fn write_field(&self, out: &mut String) {
                let _ = write!(out, "{self}");
            }
        }
    )*};
}
int_field!(i8, i16, i32, i64, u8, u16, u32, u64, usize, isize, bool);

impl CsvField for str {
    fn write_field(&self, out: &mut String) {
        if self.contains([',', '"', '\n', '\r']) {
            out.push('"');
            for c in self.chars() {
                if c == '"' {
                    out.push('"');
                }
                out.push(c);
            }
            out.push('"');
        } else {
            out.push_str(self);
        }
    }
}

impl CsvField for String {
    fn write_field(&self, out: &mut String) {
        self.as_str().write_field(out)
    }
}

impl<T: CsvField + ?Sized> CsvField for &T {
    fn write_field(&self, out: &mut String) {
        (**self).write_field(out)
    }
}

/// A row type with fixed, named columns. Implement it with [`csv_record!`](crate::csv_record)
/// (the header is then the struct's field names, in order).
pub trait CsvRecord {
    /// Column names, in order.
    const FIELDS: &'static [&'static str];
    /// Append the row's fields, comma-separated, without a line end.
    fn write_row(&self, out: &mut String);
}

/// Define a struct and its [`CsvRecord`] impl; the CSV header is the field
/// names. Every field type must implement [`CsvField`].
///
/// ```
/// uavmec::csv_record! {
///     /// One episode.
///     #[derive(Clone, Debug)]
///     pub struct Row { pub episode: usize, pub reward: f64 }
/// }
/// use uavmec::report::csv::CsvRecord;
/// assert_eq!(Row::FIELDS, &["episode", "reward"]);
/// ```
#[macro_export]
macro_rules! csv_record {
    ($(#[$m:meta])* $vis:vis struct $name:ident {
        $($(#[$fm:meta])* $fvis:vis $field:ident : $ty:ty),* $(,)?
    }) => {
        $(#[$m])* $vis struct $name { $($(#[$fm])* $fvis $field: $ty),* }
        impl $crate::report::csv::CsvRecord for $name {
            const FIELDS: &'static [&'static str] = &[$(stringify!($field)),*];
            fn write_row(&self, out: &mut String) {
                let mut _first = true;
                $(
                    if !_first { out.push(','); }
                    _first = false;
                    $crate::report::csv::CsvField::write_field(&self.$field, out);
                )*
            }
        }
    };
}

fn header_line(header: &[&str]) -> String {
    let mut s = String::new();
    for (i, h) in header.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        h.write_field(&mut s);
    }
    s.push('\n');
    s
}

fn invalid(msg: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg)
}

/// Writes rows to a CSV file, flushing after every row (rows are per episode,
/// so a crash loses at most the row being written).
pub struct CsvWriter {
    out: BufWriter<File>,
    columns: usize,
    line: String,
}

impl CsvWriter {
    /// Create (truncate) `path` and write the header.
    pub fn create(path: &Path, header: &[&str]) -> io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        out.write_all(header_line(header).as_bytes())?;
        out.flush()?;
        Ok(Self {
            out,
            columns: header.len(),
            line: String::new(),
        })
    }

    /// Open `path` for appending (for `--resume`). A missing or empty file is
    /// created with the header; otherwise its header must equal `header`
    /// (else `InvalidData`). A torn final line (no `\n`, from a crash) is cut.
    pub fn append(path: &Path, header: &[&str]) -> io::Result<Self> {
        let want = header_line(header);
        let mut f = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(path)?;
        let mut text = String::new();
        f.read_to_string(&mut text)?;
        if text.is_empty() {
            f.write_all(want.as_bytes())?;
        } else {
            if !text.starts_with(&want) {
                let got = text.lines().next().unwrap_or("");
                return Err(invalid(format!(
                    "{}: header `{}` differs from the expected `{}`",
                    path.display(),
                    got,
                    want.trim_end()
                )));
            }
            if !text.ends_with('\n') {
                let keep = text.rfind('\n').map_or(0, |i| i + 1);
                f.set_len(keep as u64)?;
            }
            f.seek(SeekFrom::End(0))?;
        }
        let mut out = BufWriter::new(f);
        out.flush()?;
        Ok(Self {
            out,
            columns: header.len(),
            line: String::new(),
        })
    }

    /// Number of columns in the header.
    pub fn columns(&self) -> usize {
        self.columns
    }

    /// Write one row of loosely typed fields; must match the header length.
    pub fn write_fields(&mut self, fields: &[&dyn CsvField]) -> io::Result<()> {
        if fields.len() != self.columns {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "CSV row has {} fields, header has {}",
                    fields.len(),
                    self.columns
                ),
            ));
        }
        self.line.clear();
        for (i, f) in fields.iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            f.write_field(&mut self.line);
        }
        self.finish_line()
    }

    /// Write one typed row (its columns must be this file's header).
    pub fn write_record<R: CsvRecord>(&mut self, row: &R) -> io::Result<()> {
        debug_assert_eq!(R::FIELDS.len(), self.columns);
        self.line.clear();
        row.write_row(&mut self.line);
        self.finish_line()
    }

    fn finish_line(&mut self) -> io::Result<()> {
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.out.flush()
    }
}

/// Keep the header and the first `keep` rows of `path`, dropping the rest
/// (resuming from a checkpoint older than the last logged row). Atomic.
pub fn truncate_rows(path: &Path, keep: usize) -> io::Result<()> {
    let mut table = CsvTable::read(path)?;
    if table.rows.len() < keep {
        return Err(invalid(format!(
            "{}: has {} rows, cannot keep {keep}",
            path.display(),
            table.rows.len()
        )));
    }
    table.rows.truncate(keep);
    table.write(path)
}

/// A parsed CSV file: header and rows of raw field text.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CsvTable {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each with `header.len()` fields.
    pub rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// The table as CSV text with columns `header`, in that order; a column
    /// the table lacks is filled with `fill` (e.g. a column added since a
    /// file was written). None if the table has a column `header` lacks.
    pub fn to_csv_with(&self, header: &[&str], fill: &str) -> Option<String> {
        if self.header.iter().any(|h| !header.contains(&h.as_str())) {
            return None;
        }
        let idx: Vec<Option<usize>> = header
            .iter()
            .map(|h| self.header.iter().position(|x| x == h))
            .collect();
        let mut out = header_line(header);
        for row in &self.rows {
            for (i, j) in idx.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                match j {
                    Some(j) => row[*j].as_str().write_field(&mut out),
                    None => fill.write_field(&mut out),
                }
            }
            out.push('\n');
        }
        Some(out)
    }

    /// Read and parse `path`.
    pub fn read(path: &Path) -> io::Result<Self> {
        let text = fs::read_to_string(path)?;
        Self::parse(&text).map_err(|e| invalid(format!("{}: {e}", path.display())))
    }

    /// Parse CSV text (RFC 4180; `\n` or `\r\n`). Every row must have the
    /// header's field count. A final unterminated line is accepted if complete.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut records: Vec<Vec<String>> = Vec::new();
        let mut field = String::new();
        let mut record: Vec<String> = Vec::new();
        let mut chars = text.chars().peekable();
        let mut in_quotes = false;
        let mut line = 1usize;
        let mut any = false;
        while let Some(c) = chars.next() {
            if in_quotes {
                match c {
                    '"' if chars.peek() == Some(&'"') => {
                        chars.next();
                        field.push('"');
                    }
                    '"' => in_quotes = false,
                    _ => {
                        if c == '\n' {
                            line += 1;
                        }
                        field.push(c);
                    }
                }
                continue;
            }
            match c {
                '"' if field.is_empty() => in_quotes = true,
                ',' => record.push(std::mem::take(&mut field)),
                '\r' if chars.peek() == Some(&'\n') => {}
                '\n' => {
                    record.push(std::mem::take(&mut field));
                    records.push(std::mem::take(&mut record));
                    line += 1;
                    any = false;
                    continue;
                }
                _ => field.push(c),
            }
            any = true;
        }
        if in_quotes {
            return Err(format!("line {line}: unterminated quoted field"));
        }
        if any || !field.is_empty() || !record.is_empty() {
            record.push(field);
            records.push(record);
        }
        let mut it = records.into_iter();
        let header = it.next().ok_or("empty file: no header")?;
        let rows: Vec<Vec<String>> = it.collect();
        for (i, r) in rows.iter().enumerate() {
            if r.len() != header.len() {
                return Err(format!(
                    "row {} has {} fields, header has {}",
                    i + 1,
                    r.len(),
                    header.len()
                ));
            }
        }
        Ok(Self { header, rows })
    }

    /// Index of column `name`.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// Column `name` parsed as f64 (`NaN`, `inf` accepted).
    pub fn column_f64(&self, name: &str) -> io::Result<Vec<f64>> {
        let c = self
            .column_index(name)
            .ok_or_else(|| invalid(format!("no column `{name}`")))?;
        self.rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                r[c].parse::<f64>().map_err(|_| {
                    invalid(format!(
                        "row {}: `{name}` = `{}` is not a number",
                        i + 1,
                        r[c]
                    ))
                })
            })
            .collect()
    }

    /// Append `other`'s rows (merging sweep shards); headers must be equal.
    pub fn extend(&mut self, other: CsvTable) -> io::Result<()> {
        if self.header.is_empty() && self.rows.is_empty() {
            *self = other;
            return Ok(());
        }
        if self.header != other.header {
            return Err(invalid(format!(
                "cannot merge tables with headers {:?} and {:?}",
                self.header, other.header
            )));
        }
        self.rows.extend(other.rows);
        Ok(())
    }

    /// Serialise (fields re-quoted as needed; every line terminated).
    pub fn to_csv_string(&self) -> String {
        let mut s = String::new();
        for r in std::iter::once(&self.header).chain(&self.rows) {
            for (i, f) in r.iter().enumerate() {
                if i > 0 {
                    s.push(',');
                }
                f.write_field(&mut s);
            }
            s.push('\n');
        }
        s
    }

    /// Write to `path` atomically.
    pub fn write(&self, path: &Path) -> io::Result<()> {
        atomic_write(path, self.to_csv_string().as_bytes())
    }
}
