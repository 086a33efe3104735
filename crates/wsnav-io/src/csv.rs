//! The estimate CSV (`run --csv`, Python's `Result.to_csv`) and the column layout the other
//! table outputs share (the CLI's `run --parquet`, Python's `Result.to_parquet`); ground truth
//! is [`crate::truth`]'s.
//!
//! An estimate file is a header row, then one line per estimate: it reads with a plain
//! `pandas.read_csv("estimates.csv")`. Beside `stamp_ns` (integer nanoseconds), `time_utc` is the
//! same instant in ISO 8601 UTC to the millisecond (`2023-11-14T22:13:20.100Z`, truncated); the
//! ENU origin of the `east_m`/`north_m` columns is in every row (`origin_lat_deg`,
//! `origin_lon_deg`, `origin_alt_m`). Numbers are written in the shortest form that reads back
//! to the same f64 (zmij; an exponent for very large or small values, `1e-7`); non-finite values
//! as empty fields. Truth files written by `simulate` still start with a `# origin` line (see
//! [`crate::truth`]).

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use wsnav_core::geo::Geodetic;
use wsnav_core::session::{FilterKind, Output};

use crate::Error;

/// The leading columns of the estimate CSV, in order.
pub const ESTIMATE_COLUMNS: [&str; 15] = [
    "stamp_ns",
    "time_utc",
    "lat_deg",
    "lon_deg",
    "east_m",
    "north_m",
    "yaw_rad",
    "speed_mps",
    "yaw_rate_radps",
    "radius_left_m",
    "radius_right_m",
    "gnss_used",
    "gyro_scale",
    "gyro_bias_radps",
    "track_m",
];

/// The columns of one estimate's values (after `stamp_ns` and `time_utc`), which a smoothed file
/// repeats with a `fwd_` prefix for the forward estimate.
const VALUE_COLUMNS: core::ops::Range<usize> = 2..ESTIMATE_COLUMNS.len();

/// The origin columns, after the values (and the forward ones).
pub const ORIGIN_COLUMNS: [&str; 3] = ["origin_lat_deg", "origin_lon_deg", "origin_alt_m"];

/// The type of a column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellType {
    /// Integer nanoseconds (`stamp_ns`).
    Stamp,
    /// The stamp as ISO 8601 UTC (`time_utc`): text in the CSV, a UTC timestamp in Parquet.
    Time,
    /// A float (empty when not finite).
    Float,
    /// 0 or 1 (`gnss_used`).
    Bool,
    /// Text (`filter`).
    Text,
}

/// One cell of a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cell {
    /// `stamp_ns`.
    Stamp(i64),
    /// `time_utc` (its stamp, ns).
    Time(i64),
    /// A float; NaN for an empty cell.
    Float(f64),
    /// A flag.
    Bool(Option<bool>),
    /// A filter's name.
    Text(&'static str),
}

/// `stamp_ns` as ISO 8601 UTC to the millisecond, truncated: `2023-11-14T22:13:20.100Z`.
pub fn iso_utc(stamp_ns: i64) -> String {
    let ms = stamp_ns.div_euclid(1_000_000);
    let (secs, milli) = (ms.div_euclid(1000), ms.rem_euclid(1000));
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (year, month, day) = crate::nmea::civil_from_days(days);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{milli:03}Z",
        sod / 3600,
        sod % 3600 / 60,
        sod % 60
    )
}

/// The columns of an estimate table (CSV, Parquet) for estimates of some filters: their names
/// and types, and each row's cells ([`EstimateLayout::row`]).
///
/// Columns: [`ESTIMATE_COLUMNS`], then the covariance diagonal as `var_<state>` for the union of
/// the filters' states (first-seen order; empty where a filter has no such state), in a smoothed
/// table the values and variances again with a `fwd_` prefix for the forward estimate of the
/// epoch, then [`ORIGIN_COLUMNS`], and with more than one filter a `filter` column.
#[derive(Clone, Debug)]
pub struct EstimateLayout {
    /// Covariance columns `var_<state>`: the union of the kinds' states, in first-seen order.
    variances: Vec<&'static str>,
    /// Per kind, for each covariance column, the state index that fills it.
    index: Vec<(FilterKind, Vec<Option<usize>>)>,
    with_filter: bool,
    with_forward: bool,
}

impl EstimateLayout {
    /// The layout for estimates of `kinds` (a `filter` column for more than one); `smoothed`
    /// adds the forward estimate's `fwd_` columns.
    pub fn new(kinds: &[FilterKind], smoothed: bool) -> Self {
        let mut variances: Vec<&'static str> = Vec::new();
        for &kind in kinds {
            for name in kind.state_names() {
                if !variances.contains(name) {
                    variances.push(name);
                }
            }
        }
        let index = kinds
            .iter()
            .map(|&k| (k, variances.iter().map(|v| k.state_names().iter().position(|s| s == v)).collect()))
            .collect();
        Self { variances, index, with_filter: kinds.len() > 1, with_forward: smoothed }
    }

    /// The columns, names and types, in order.
    pub fn columns(&self) -> Vec<(String, CellType)> {
        let ty = |c: &str| match c {
            "stamp_ns" => CellType::Stamp,
            "time_utc" => CellType::Time,
            "gnss_used" => CellType::Bool,
            _ => CellType::Float,
        };
        let mut out: Vec<(String, CellType)> =
            ESTIMATE_COLUMNS.iter().map(|c| ((*c).to_owned(), ty(c))).collect();
        out.extend(self.variances.iter().map(|v| (format!("var_{v}"), CellType::Float)));
        if self.with_forward {
            for c in &ESTIMATE_COLUMNS[VALUE_COLUMNS] {
                out.push((format!("fwd_{c}"), ty(c)));
            }
            out.extend(self.variances.iter().map(|v| (format!("fwd_var_{v}"), CellType::Float)));
        }
        out.extend(ORIGIN_COLUMNS.iter().map(|c| ((*c).to_owned(), CellType::Float)));
        if self.with_filter {
            out.push(("filter".to_owned(), CellType::Text));
        }
        out
    }

    /// The header row (without its line break).
    pub fn header(&self) -> String {
        self.columns().into_iter().map(|(n, _)| n).collect::<Vec<_>>().join(",")
    }

    fn values(index: &[Option<usize>], o: Option<&Output>, cell: &mut impl FnMut(Cell)) {
        let Some(o) = o else {
            for _ in VALUE_COLUMNS {
                cell(Cell::Float(f64::NAN));
            }
            for _ in index {
                cell(Cell::Float(f64::NAN));
            }
            return;
        };
        let (e, position) = (&o.estimate, &o.position);
        for v in [
            position.lat_deg,
            position.lon_deg,
            e.east_m,
            e.north_m,
            e.yaw_rad,
            e.speed_mps,
            e.yaw_rate_radps,
            e.radius_left_m,
            e.radius_right_m,
        ] {
            cell(Cell::Float(v));
        }
        cell(Cell::Bool(Some(e.gnss_used)));
        cell(Cell::Float(e.gyro_scale.unwrap_or(f64::NAN)));
        cell(Cell::Float(e.gyro_bias_radps.unwrap_or(f64::NAN)));
        cell(Cell::Float(e.track_and_sigma_m.map_or(f64::NAN, |t| t.0)));
        let variances = o.state.variances();
        for i in index {
            cell(Cell::Float(i.and_then(|i| variances.get(i).copied()).unwrap_or(f64::NAN)));
        }
    }

    /// The cells of one estimate of `kind`, in column order, handed to `cell`; in a smoothed
    /// table, `forward` is the forward estimate of the same epoch (empty cells without one).
    /// False (and no cell) for a kind the layout has no columns for.
    pub fn row(
        &self,
        kind: FilterKind,
        output: &Output,
        forward: Option<&Output>,
        mut cell: impl FnMut(Cell),
    ) -> bool {
        let Some((_, index)) = self.index.iter().find(|(k, _)| *k == kind) else {
            return false;
        };
        let stamp_ns = output.estimate.stamp_ns;
        cell(Cell::Stamp(stamp_ns));
        cell(Cell::Time(stamp_ns));
        Self::values(index, Some(output), &mut cell);
        if self.with_forward {
            Self::values(index, forward, &mut cell);
        }
        let o = output.origin;
        for v in [o.lat_deg, o.lon_deg, o.alt_m] {
            cell(Cell::Float(v));
        }
        if self.with_filter {
            cell(Cell::Text(kind.name()));
        }
        true
    }
}

/// A column of an [`EstimateTable`].
#[derive(Clone, Debug, PartialEq)]
pub enum ColumnData {
    /// Integer nanoseconds (`stamp_ns`, and `time_utc` as the same stamps).
    Stamps(Vec<i64>),
    /// Floats, NaN for an empty cell.
    Floats(Vec<f64>),
    /// Flags, None for an empty cell.
    Flags(Vec<Option<bool>>),
    /// Text (`filter`).
    Texts(Vec<&'static str>),
}

/// Estimates as typed columns, the CSV's columns in the CSV's order ([`EstimateLayout`]): what the
/// CLI's `run --parquet` and Python's `Result.to_parquet` write.
#[derive(Clone, Debug)]
pub struct EstimateTable {
    layout: EstimateLayout,
    /// `(name, type, values)` per column.
    pub columns: Vec<(String, CellType, ColumnData)>,
}

impl EstimateTable {
    /// An empty table for estimates of `kinds` (see [`EstimateLayout::new`]).
    pub fn new(kinds: &[FilterKind], smoothed: bool) -> Self {
        let layout = EstimateLayout::new(kinds, smoothed);
        let columns = layout
            .columns()
            .into_iter()
            .map(|(name, ty)| {
                let data = match ty {
                    CellType::Stamp | CellType::Time => ColumnData::Stamps(Vec::new()),
                    CellType::Float => ColumnData::Floats(Vec::new()),
                    CellType::Bool => ColumnData::Flags(Vec::new()),
                    CellType::Text => ColumnData::Texts(Vec::new()),
                };
                (name, ty, data)
            })
            .collect();
        Self { layout, columns }
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        match self.columns.first().map(|c| &c.2) {
            Some(ColumnData::Stamps(v)) => v.len(),
            _ => 0,
        }
    }

    /// Add one estimate (as [`EstimateCsv::write`] writes a row); false for a kind the table has
    /// no columns for.
    pub fn push(&mut self, kind: FilterKind, output: &Output, forward: Option<&Output>) -> bool {
        let mut i = 0;
        let columns = &mut self.columns;
        self.layout.row(kind, output, forward, |c| {
            if let Some((_, _, data)) = columns.get_mut(i) {
                match (data, c) {
                    (ColumnData::Stamps(v), Cell::Stamp(t) | Cell::Time(t)) => v.push(t),
                    (ColumnData::Floats(v), Cell::Float(x)) => v.push(x),
                    (ColumnData::Flags(v), Cell::Bool(b)) => v.push(b),
                    (ColumnData::Flags(v), Cell::Float(_)) => v.push(None),
                    (ColumnData::Texts(v), Cell::Text(t)) => v.push(t),
                    (ColumnData::Floats(v), _) => v.push(f64::NAN),
                    _ => {}
                }
            }
            i += 1;
        })
    }
}

pub(crate) fn write_err(file: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io { file: file.to_path_buf(), action: "write", source }
}

pub(crate) fn origin_line(origin: Option<Geodetic>) -> String {
    match origin {
        Some(o) => format!("# origin lat_deg={} lon_deg={} alt_m={}\n", o.lat_deg, o.lon_deg, o.alt_m),
        None => "# origin unknown (no filter initialised)\n".to_owned(),
    }
}

fn num(out: &mut String, v: f64) {
    if v.is_finite() {
        out.push_str(zmij::Buffer::new().format_finite(v));
    }
}

/// Writes one line per estimate, the columns of an [`EstimateLayout`]; the header is written
/// with the first row, or at [`EstimateCsv::finish`] when no row came.
#[derive(Debug)]
pub struct EstimateCsv<W: Write = File> {
    file: PathBuf,
    out: BufWriter<W>,
    layout: EstimateLayout,
    started: bool,
    line: String,
}

impl EstimateCsv<File> {
    /// Create (truncate) `path` for estimates of `kinds` (see [`EstimateCsv::new`]).
    pub fn create(path: &Path, kinds: &[FilterKind], smoothed: bool) -> Result<Self, Error> {
        let f = File::create(path).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "create",
            source,
        })?;
        Ok(Self::new(path, f, kinds, smoothed))
    }
}

impl<W: Write> EstimateCsv<W> {
    /// Write estimates of `kinds` into `out` (named `file` in errors); a `filter` column is added
    /// for more than one kind; `smoothed` adds the forward estimate's `fwd_` columns after the
    /// variances, rows written with [`EstimateCsv::write`]'s `forward`.
    pub fn new(file: &Path, out: W, kinds: &[FilterKind], smoothed: bool) -> Self {
        Self {
            file: file.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, out),
            layout: EstimateLayout::new(kinds, smoothed),
            started: false,
            line: String::with_capacity(512),
        }
    }

    fn start(&mut self) -> Result<(), Error> {
        self.started = true;
        let head = self.layout.header() + "\n";
        self.out.write_all(head.as_bytes()).map_err(write_err(&self.file))
    }

    /// Write one estimate of `kind` (its east/north in the frame at `output.origin`, which the
    /// row's origin columns name); in a smoothed file, `forward` is the forward estimate of the
    /// same epoch (empty fields without one).
    pub fn write(
        &mut self,
        kind: FilterKind,
        output: &Output,
        forward: Option<&Output>,
    ) -> Result<(), Error> {
        if !self.started {
            self.start()?;
        }
        let mut line = core::mem::take(&mut self.line);
        line.clear();
        let mut first = true;
        let known = self.layout.row(kind, output, forward, |c| {
            if !first {
                line.push(',');
            }
            first = false;
            match c {
                Cell::Stamp(t) => {
                    let _ = write!(line, "{t}");
                }
                Cell::Time(t) => line.push_str(&iso_utc(t)),
                Cell::Float(v) => num(&mut line, v),
                Cell::Bool(Some(b)) => line.push(if b { '1' } else { '0' }),
                Cell::Bool(None) => {}
                Cell::Text(t) => line.push_str(t),
            }
        });
        if !known {
            self.line = line;
            return Err(Error::Write {
                file: self.file.clone(),
                topic: None,
                what: format!("an estimate of {}, which the file has no columns for", kind.name()),
            });
        }
        line.push('\n');
        let r = self.out.write_all(line.as_bytes()).map_err(write_err(&self.file));
        self.line = line;
        r
    }

    /// Flush (writing the header if no row came); the writer back.
    pub fn finish(mut self) -> Result<W, Error> {
        if !self.started {
            self.start()?;
        }
        let file = self.file;
        self.out.into_inner().map_err(|e| Error::Io { file, action: "write", source: e.into_error() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_has_the_csv_columns_and_types() {
        let table = EstimateTable::new(&[FilterKind::Fused, FilterKind::Gyro], true);
        let names: Vec<&str> = table.columns.iter().map(|c| c.0.as_str()).collect();
        let layout = EstimateLayout::new(&[FilterKind::Fused, FilterKind::Gyro], true);
        assert_eq!(names.join(","), layout.header());
        assert_eq!(names[..2], ["stamp_ns", "time_utc"]);
        assert!(names.contains(&"fwd_gnss_used") && names.last() == Some(&"filter"));
        let ty = |n: &str| table.columns.iter().find(|c| c.0 == n).unwrap().1;
        assert_eq!(
            (ty("time_utc"), ty("gnss_used"), ty("fwd_gnss_used")),
            (CellType::Time, CellType::Bool, CellType::Bool)
        );
        assert_eq!(table.rows(), 0);
    }

    #[test]
    fn iso_utc_is_the_civil_time_to_the_millisecond() {
        assert_eq!(iso_utc(0), "1970-01-01T00:00:00.000Z");
        assert_eq!(iso_utc(1_700_000_000_100_999_999), "2023-11-14T22:13:20.100Z");
        // Leap day, and the millisecond truncated (not rounded), before 1970 too.
        assert_eq!(iso_utc(951_782_400_000_000_000), "2000-02-29T00:00:00.000Z");
        assert_eq!(iso_utc(-1), "1969-12-31T23:59:59.999Z");
        assert_eq!(iso_utc(1_533_180_079_795_000_000), "2018-08-02T03:21:19.795Z");
    }
}
