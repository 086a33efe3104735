//! Estimates as columns, per filter: what Python turns into numpy arrays (`wsnav.Result`), and
//! back into the CLI's CSV byte for byte ([`write_csv`]).

use std::path::Path;

use wsnav_core::Estimate;
use wsnav_core::geo::Geodetic;
use wsnav_core::metrics::PoseError;
use wsnav_core::session::{FilterKind, Output, StateSnapshot};
use wsnav_core::tyre::TyreEvent;
use wsnav_io::csv::{EstimateCsv, EstimateTable};

use crate::output::{OutputError, Staged};
use crate::sink::{Sink, SinkError, SinkEstimate, staged_error};

/// One filter's estimates as columns.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Columns {
    /// Stamp (ns).
    pub stamp_ns: Vec<i64>,
    /// Latitude (deg).
    pub lat_deg: Vec<f64>,
    /// Longitude (deg).
    pub lon_deg: Vec<f64>,
    /// Height (m).
    pub alt_m: Vec<f64>,
    /// East (m), in the output frame.
    pub east_m: Vec<f64>,
    /// North (m).
    pub north_m: Vec<f64>,
    /// Yaw (rad).
    pub yaw_rad: Vec<f64>,
    /// Speed (m/s).
    pub speed_mps: Vec<f64>,
    /// Yaw rate (rad/s).
    pub yaw_rate_radps: Vec<f64>,
    /// Left radius (m).
    pub radius_left_m: Vec<f64>,
    /// Right radius (m).
    pub radius_right_m: Vec<f64>,
    /// Gyro scale (NaN without a gyro).
    pub gyro_scale: Vec<f64>,
    /// Gyro bias (rad/s; NaN without a gyro).
    pub gyro_bias_radps: Vec<f64>,
    /// GNSS used.
    pub gnss_used: Vec<bool>,
    /// East and north sigmas (m).
    pub sigma_east_north_m: Vec<[f64; 2]>,
    /// Yaw sigma (rad).
    pub sigma_yaw_rad: Vec<f64>,
    /// NIS of the last GNSS position update (NaN before one).
    pub nis: Vec<f64>,
    /// The full state, row after row (`state_len` each).
    pub state: Vec<f64>,
    /// The covariance diagonal, same layout.
    pub covariance_diagonal: Vec<f64>,
}

impl Columns {
    /// Append one output.
    pub fn push(&mut self, o: &Output) {
        let e = &o.estimate;
        self.stamp_ns.push(e.stamp_ns);
        self.lat_deg.push(o.position.lat_deg);
        self.lon_deg.push(o.position.lon_deg);
        self.alt_m.push(o.position.alt_m);
        self.east_m.push(e.east_m);
        self.north_m.push(e.north_m);
        self.yaw_rad.push(e.yaw_rad);
        self.speed_mps.push(e.speed_mps);
        self.yaw_rate_radps.push(e.yaw_rate_radps);
        self.radius_left_m.push(e.radius_left_m);
        self.radius_right_m.push(e.radius_right_m);
        self.gyro_scale.push(e.gyro_scale.unwrap_or(f64::NAN));
        self.gyro_bias_radps.push(e.gyro_bias_radps.unwrap_or(f64::NAN));
        self.gnss_used.push(e.gnss_used);
        self.sigma_east_north_m.push(e.sigma_east_north_m);
        self.sigma_yaw_rad.push(e.sigma_yaw_rad);
        self.nis.push(o.nis.unwrap_or(f64::NAN));
        self.state.extend_from_slice(o.state.state());
        self.covariance_diagonal.extend_from_slice(o.state.variances());
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.stamp_ns.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.stamp_ns.is_empty()
    }

    /// Row `i` as an output of `kind` in the frame at `origin` (`None` past the end).
    pub fn output(&self, kind: FilterKind, origin: Geodetic, i: usize) -> Option<Output> {
        let n = kind.state_names().len();
        let opt = |v: f64| (!v.is_nan()).then_some(v);
        let state = StateSnapshot::from_slices(
            self.state.get(i * n..(i + 1) * n)?,
            self.covariance_diagonal.get(i * n..(i + 1) * n)?,
        );
        Some(Output {
            estimate: Estimate {
                stamp_ns: *self.stamp_ns.get(i)?,
                east_m: self.east_m[i],
                north_m: self.north_m[i],
                yaw_rad: self.yaw_rad[i],
                speed_mps: self.speed_mps[i],
                yaw_rate_radps: self.yaw_rate_radps[i],
                radius_left_m: self.radius_left_m[i],
                radius_right_m: self.radius_right_m[i],
                gyro_scale: opt(self.gyro_scale[i]),
                gyro_bias_radps: opt(self.gyro_bias_radps[i]),
                track_and_sigma_m: state.named(kind.state_names(), "track_m"),
                gnss_used: self.gnss_used[i],
                sigma_east_north_m: self.sigma_east_north_m[i],
                sigma_yaw_rad: self.sigma_yaw_rad[i],
                state_names: kind.state_names(),
            },
            position: Geodetic { lat_deg: self.lat_deg[i], lon_deg: self.lon_deg[i], alt_m: self.alt_m[i] },
            origin,
            nis: opt(self.nis[i]),
            state,
        })
    }
}

/// One filter's columns and what came with them.
#[derive(Clone, Debug, PartialEq)]
pub struct FilterColumns {
    /// The filter.
    pub kind: FilterKind,
    /// Its estimates (smoothed in a smoothed run).
    pub columns: Columns,
    /// In a smoothed run, the forward estimates of the same epochs.
    pub forward: Option<Columns>,
    /// The origin of the output frame (the first estimate's).
    pub origin: Option<Geodetic>,
    /// Errors against the reference inside the outage.
    pub errors: Vec<PoseError>,
    /// Tyre events.
    pub events: Vec<TyreEvent>,
}

/// Collects every filter's estimates as columns.
#[derive(Debug, Default)]
pub struct ColumnsSink {
    /// Per filter, in the order they first gave something.
    pub filters: Vec<FilterColumns>,
}

impl ColumnsSink {
    /// A sink with a slot for each of `kinds`, in that order.
    pub fn new(kinds: &[FilterKind]) -> Self {
        let mut s = Self::default();
        for &k in kinds {
            s.slot(k);
        }
        s
    }

    fn slot(&mut self, kind: FilterKind) -> &mut FilterColumns {
        let i = if let Some(i) = self.filters.iter().position(|f| f.kind == kind) {
            i
        } else {
            self.filters.push(FilterColumns {
                kind,
                columns: Columns::default(),
                forward: None,
                origin: None,
                errors: Vec::new(),
                events: Vec::new(),
            });
            self.filters.len() - 1
        };
        &mut self.filters[i]
    }
}

impl Sink for ColumnsSink {
    fn estimate(&mut self, e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        let f = self.slot(e.kind);
        f.origin.get_or_insert(e.output.origin);
        f.columns.push(e.output);
        if let Some(fwd) = e.forward {
            f.forward.get_or_insert_with(Columns::default).push(fwd);
        }
        Ok(())
    }

    fn pose_error(&mut self, kind: FilterKind, error: &PoseError) -> Result<(), SinkError> {
        self.slot(kind).errors.push(*error);
        Ok(())
    }

    fn tyre_event(&mut self, kind: FilterKind, event: &TyreEvent) -> Result<(), SinkError> {
        self.slot(kind).events.push(*event);
        Ok(())
    }
}

/// The order every face writes the estimates of several filters in: by stamp, equal stamps in
/// filter order (each filter's own order kept). `stamps[f]` are filter `f`'s stamps; the result
/// is `(filter, row)` pairs.
pub fn merged_order(stamps: &[&[i64]]) -> Vec<(usize, usize)> {
    let mut next = vec![0usize; stamps.len()];
    let total = stamps.iter().map(|s| s.len()).sum();
    let mut out = Vec::with_capacity(total);
    loop {
        let mut best: Option<(i64, usize)> = None;
        for (f, s) in stamps.iter().enumerate() {
            if let Some(&t) = s.get(next[f])
                && best.is_none_or(|(bt, _)| t < bt)
            {
                best = Some((t, f));
            }
        }
        let Some((_, f)) = best else { break };
        out.push((f, next[f]));
        next[f] += 1;
    }
    out
}

/// Each row of `filters` in [`merged_order`]: `(kind, output, forward)` handed to `row`.
fn for_each_row(
    path: &Path,
    filters: &[&FilterColumns],
    mut row: impl FnMut(FilterKind, &Output, Option<&Output>) -> Result<(), SinkError>,
) -> Result<(), SinkError> {
    let stamps: Vec<&[i64]> = filters.iter().map(|f| f.columns.stamp_ns.as_slice()).collect();
    for (fi, i) in merged_order(&stamps) {
        let f = filters[fi];
        let origin = f.origin.ok_or_else(|| SinkError::Write {
            file: path.to_path_buf(),
            topic: None,
            what: format!("{} has estimates but no origin", f.kind.name()),
        })?;
        let bad = || SinkError::Write {
            file: path.to_path_buf(),
            topic: None,
            what: format!("{}: row {i} is incomplete (columns of different lengths)", f.kind.name()),
        };
        let output = f.columns.output(f.kind, origin, i).ok_or_else(bad)?;
        let forward = match &f.forward {
            Some(c) => Some(c.output(f.kind, origin, i).ok_or_else(bad)?),
            None => None,
        };
        row(f.kind, &output, forward.as_ref())?;
    }
    Ok(())
}

/// Write filters' columns as the CLI's `--csv` (the same bytes for the same estimates): the
/// rows of all filters in [`merged_order`], through a staged file.
pub fn write_csv(path: &Path, filters: &[&FilterColumns]) -> Result<(), SinkError> {
    let kinds: Vec<FilterKind> = filters.iter().map(|f| f.kind).collect();
    let smoothed = filters.iter().any(|f| f.forward.is_some());
    let staged = Staged::create(path).map_err(staged_error)?;
    let mut csv = EstimateCsv::new(path, staged.file().map_err(staged_error)?, &kinds, smoothed);
    for_each_row(path, filters, |kind, output, forward| csv.write(kind, output, forward))?;
    csv.finish()?;
    staged.commit().map_err(|e: OutputError| staged_error(e))
}

/// Filters' columns as the CSV's typed table ([`EstimateTable`]: the columns `run --parquet`
/// writes), the rows in [`merged_order`].
pub fn estimate_table(filters: &[&FilterColumns]) -> Result<EstimateTable, SinkError> {
    let kinds: Vec<FilterKind> = filters.iter().map(|f| f.kind).collect();
    let smoothed = filters.iter().any(|f| f.forward.is_some());
    let mut table = EstimateTable::new(&kinds, smoothed);
    for_each_row(Path::new("table"), filters, |kind, output, forward| {
        table.push(kind, output, forward);
        Ok(())
    })?;
    Ok(table)
}
