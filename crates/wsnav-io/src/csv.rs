//! The estimate CSV (`run --csv`, Python's `Result.to_csv`); ground truth is [`crate::truth`]'s.
//!
//! Estimate and truth files start with one comment line `# origin lat_deg=.. lon_deg=.. alt_m=..` naming the
//! ENU origin of their `east_m`/`north_m` columns, then a header row. Numbers are written in the
//! shortest form that reads back to the same f64 (zmij; an exponent for very large or small
//! values, `1e-7`); non-finite values as empty fields.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use wsnav_core::geo::Geodetic;
use wsnav_core::session::{FilterKind, Output};

use crate::Error;

/// The leading columns of the estimate CSV, in order.
pub const ESTIMATE_COLUMNS: [&str; 14] = [
    "stamp_ns",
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
    out.push(',');
    if v.is_finite() {
        out.push_str(zmij::Buffer::new().format_finite(v));
    }
}

/// Writes one line per estimate; the header is written with the first row (when the ENU origin
/// is known) or at [`EstimateCsv::finish`].
///
/// Columns: [`ESTIMATE_COLUMNS`], then the covariance diagonal as `var_<state>` for the union of
/// the filters' states (first-seen order; empty where a filter has no such state), in a smoothed
/// file the same again with a `fwd_` prefix for the forward estimate of the epoch, and with more
/// than one filter a `filter` column.
#[derive(Debug)]
pub struct EstimateCsv<W: Write = File> {
    file: PathBuf,
    out: BufWriter<W>,
    /// Covariance columns `var_<state>`: the union of the kinds' states, in first-seen order.
    variances: Vec<&'static str>,
    /// Per kind, for each covariance column, the state index that fills it.
    index: Vec<(FilterKind, Vec<Option<usize>>)>,
    with_filter: bool,
    /// Smoothed rows: the forward estimate beside each, in `fwd_` columns.
    with_forward: bool,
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
    /// others (but `filter`), rows written with [`EstimateCsv::write`]'s `forward`.
    pub fn new(file: &Path, out: W, kinds: &[FilterKind], smoothed: bool) -> Self {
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
        Self {
            file: file.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, out),
            variances,
            index,
            with_filter: kinds.len() > 1,
            with_forward: smoothed,
            started: false,
            line: String::with_capacity(512),
        }
    }

    fn start(&mut self, origin: Option<Geodetic>) -> Result<(), Error> {
        self.started = true;
        let mut head = origin_line(origin);
        head.push_str(&ESTIMATE_COLUMNS.join(","));
        for v in &self.variances {
            head.push_str(",var_");
            head.push_str(v);
        }
        if self.with_forward {
            for c in &ESTIMATE_COLUMNS[1..] {
                head.push_str(",fwd_");
                head.push_str(c);
            }
            for v in &self.variances {
                head.push_str(",fwd_var_");
                head.push_str(v);
            }
        }
        if self.with_filter {
            head.push_str(",filter");
        }
        head.push('\n');
        self.out.write_all(head.as_bytes()).map_err(write_err(&self.file))
    }

    fn fields(line: &mut String, index: &[Option<usize>], o: &Output) {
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
            num(line, v);
        }
        line.push_str(if e.gnss_used { ",1" } else { ",0" });
        num(line, e.gyro_scale.unwrap_or(f64::NAN));
        num(line, e.gyro_bias_radps.unwrap_or(f64::NAN));
        num(line, e.track_and_sigma_m.map_or(f64::NAN, |t| t.0));
        let variances = o.state.variances();
        for i in index {
            num(line, i.and_then(|i| variances.get(i).copied()).unwrap_or(f64::NAN));
        }
    }

    /// Write one estimate of `kind` (its east/north in the frame at `output.origin`, which the
    /// first row's origin line names); in a smoothed file, `forward` is the forward estimate of
    /// the same epoch (empty fields without one).
    pub fn write(
        &mut self,
        kind: FilterKind,
        output: &Output,
        forward: Option<&Output>,
    ) -> Result<(), Error> {
        if !self.started {
            self.start(Some(output.origin))?;
        }
        let Some(k) = self.index.iter().position(|(k, _)| *k == kind) else {
            return Err(Error::Write {
                file: self.file.clone(),
                topic: None,
                what: format!("an estimate of {}, which the file has no columns for", kind.name()),
            });
        };
        let mut line = core::mem::take(&mut self.line);
        line.clear();
        let _ = write!(line, "{}", output.estimate.stamp_ns);
        Self::fields(&mut line, &self.index[k].1, output);
        if self.with_forward {
            match forward {
                Some(f) => Self::fields(&mut line, &self.index[k].1, f),
                None => {
                    for _ in 0..ESTIMATE_COLUMNS.len() - 1 + self.variances.len() {
                        line.push(',');
                    }
                }
            }
        }
        if self.with_filter {
            line.push(',');
            line.push_str(kind.name());
        }
        line.push('\n');
        let r = self.out.write_all(line.as_bytes()).map_err(write_err(&self.file));
        self.line = line;
        r
    }

    /// Flush (writing the header if no row came); the writer back.
    pub fn finish(mut self) -> Result<W, Error> {
        if !self.started {
            self.start(None)?;
        }
        let file = self.file;
        self.out.into_inner().map_err(|e| Error::Io { file, action: "write", source: e.into_error() })
    }
}
