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

use wsnav_core::Estimate;
use wsnav_core::geo::Geodetic;
use wsnav_core::session::FilterKind;

use crate::Error;

/// The leading columns of the estimate CSV, in order.
pub const ESTIMATE_COLUMNS: [&str; 13] = [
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
#[derive(Debug)]
pub struct EstimateCsv {
    file: PathBuf,
    out: BufWriter<File>,
    /// Covariance columns `var_<state>`: the union of the kinds' states, in first-seen order.
    variances: Vec<&'static str>,
    with_filter: bool,
    /// Smoothed rows: the forward estimate beside each, in `fwd_` columns.
    with_forward: bool,
    started: bool,
    line: String,
}

/// One row's estimate: the estimate, its geodetic position and its covariance diagonal (in
/// `estimate.state_names` order).
#[derive(Clone, Copy, Debug)]
pub struct Row<'a> {
    /// The estimate.
    pub estimate: &'a Estimate,
    /// Its geodetic position.
    pub position: &'a Geodetic,
    /// Its covariance diagonal.
    pub covariance_diagonal: &'a [f64],
}

impl EstimateCsv {
    /// Create `path` for estimates of `kinds`; a `filter` column is added for more than one kind.
    pub fn create(path: &Path, kinds: &[FilterKind]) -> Result<Self, Error> {
        let f = File::create(path).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "create",
            source,
        })?;
        let mut variances: Vec<&'static str> = Vec::new();
        for &kind in kinds {
            for name in kind.state_names() {
                if !variances.contains(name) {
                    variances.push(name);
                }
            }
        }
        Ok(Self {
            file: path.to_path_buf(),
            out: BufWriter::with_capacity(1 << 16, f),
            variances,
            with_filter: kinds.len() > 1,
            with_forward: false,
            started: false,
            line: String::with_capacity(512),
        })
    }

    /// Create `path` for smoothed estimates of `kinds` with the forward ones beside them: after
    /// the columns of [`EstimateCsv::create`] (but `filter`), the same columns but `stamp_ns`
    /// again with a `fwd_` prefix (`fwd_east_m`, ..., `fwd_var_yaw`), then `filter`. Rows are
    /// written with [`EstimateCsv::write_smoothed`].
    pub fn create_smoothed(path: &Path, kinds: &[FilterKind]) -> Result<Self, Error> {
        let mut csv = Self::create(path, kinds)?;
        csv.with_forward = true;
        Ok(csv)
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

    /// Write one estimate of `kind` at `position` (the estimate's geodetic position) in the frame
    /// at `origin`, with its covariance diagonal (in `estimate.state_names` order).
    pub fn write(
        &mut self,
        kind: FilterKind,
        estimate: &Estimate,
        position: &Geodetic,
        origin: Geodetic,
        covariance_diagonal: &[f64],
    ) -> Result<(), Error> {
        self.write_row(kind, origin, &Row { estimate, position, covariance_diagonal }, None)
    }

    /// Write one smoothed estimate of `kind` with the forward one of the same epoch (a file made
    /// by [`EstimateCsv::create_smoothed`]).
    pub fn write_smoothed(
        &mut self,
        kind: FilterKind,
        origin: Geodetic,
        smoothed: &Row<'_>,
        forward: &Row<'_>,
    ) -> Result<(), Error> {
        self.write_row(kind, origin, smoothed, Some(forward))
    }

    fn fields(&self, line: &mut String, row: &Row<'_>) {
        let (e, position) = (row.estimate, row.position);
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
        for v in &self.variances {
            let value = e
                .state_names
                .iter()
                .position(|s| s == v)
                .and_then(|i| row.covariance_diagonal.get(i).copied())
                .unwrap_or(f64::NAN);
            num(line, value);
        }
    }

    fn write_row(
        &mut self,
        kind: FilterKind,
        origin: Geodetic,
        row: &Row<'_>,
        forward: Option<&Row<'_>>,
    ) -> Result<(), Error> {
        if !self.started {
            self.start(Some(origin))?;
        }
        let mut line = core::mem::take(&mut self.line);
        line.clear();
        let _ = write!(line, "{}", row.estimate.stamp_ns);
        self.fields(&mut line, row);
        if self.with_forward {
            match forward {
                Some(f) => self.fields(&mut line, f),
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

    /// Flush and close (writing the header if no row came).
    pub fn finish(mut self) -> Result<(), Error> {
        if !self.started {
            self.start(None)?;
        }
        self.out.flush().map_err(write_err(&self.file))
    }
}
