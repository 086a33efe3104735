//! Fleets (`run LOG... | DIR --out-dir OUT`, `wsnav.dask.run_logs`): which logs a fleet runs
//! ([`collect_logs`]), the names of their output folders ([`folder_names`]: collision-proof),
//! identical drives ([`duplicates`]: by content), the vehicle of a log ([`vehicle_of`]) and its
//! calibration files ([`calibration_file_name`]: collision-proof), and the fleet summary
//! ([`Summary`]: one row per log and filter, the same columns and bytes for the CLI and Dask).
//! The scheduling is the face's (the CLI's rayon pool, Dask's workers).

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use wsnav_core::Calibration;
use wsnav_core::session::FilterKind;

use crate::error::RunError;
use crate::report::{FilterReport, RunReport};
use crate::verdict::{Score, Verdict};

/// How one log of a fleet ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LogStatus {
    /// It ran through.
    Ok,
    /// It failed: the exit code `run LOG` would have given and the error line.
    Failed {
        /// The exit code.
        code: u8,
        /// The error.
        error: String,
    },
    /// The same content as an earlier log of the fleet: not run, not counted.
    Duplicate {
        /// The earlier log's path.
        of: PathBuf,
    },
}

/// A column's values, typed.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    /// Text (empty: none).
    Text(Vec<Option<String>>),
    /// Integers.
    Int(Vec<Option<i64>>),
    /// Floats (non-finite: none).
    Float(Vec<Option<f64>>),
}

impl Values {
    fn len(&self) -> usize {
        match self {
            Self::Text(v) => v.len(),
            Self::Int(v) => v.len(),
            Self::Float(v) => v.len(),
        }
    }
}

/// One named column.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Its name (the CSV header).
    pub name: String,
    /// Its values, one per row.
    pub values: Values,
}

/// What one log of the fleet gave, for its summary rows.
#[derive(Debug)]
pub struct LogRun<'a> {
    /// The log's stem.
    pub stem: &'a str,
    /// Its folder under `OUT` (the stem, made a safe and distinct name: see [`folder_names`]).
    pub folder: &'a str,
    /// The log file.
    pub path: &'a Path,
    /// The vehicle (config `[vehicle] id`, else the log's metadata).
    pub vehicle: Option<&'a str>,
    /// Per filter, where its warm start came from: the drive (stem) or the calibration file.
    pub warm_start: &'a [(FilterKind, String)],
    /// The run's report, when it ran (a log cut short by damage has one too).
    pub report: Option<&'a RunReport>,
    /// How it ended.
    pub status: &'a LogStatus,
    /// Its warnings, as the CLI prints them (counted in the summary).
    pub warnings: usize,
    /// Wall time of the log's run (s).
    pub wall_s: f64,
}

/// The fleet summary: one row per log and filter (one row for a log that gave no filter).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// With the outage metrics (`--gnss-outage` was given).
    pub with_outage: bool,
    /// The columns, all of one length.
    pub columns: Vec<Column>,
}

/// Outage metric columns: `outage_` and the metric's name.
fn outage_names() -> Vec<String> {
    let zero = wsnav_core::metrics::OutageMetrics {
        duration_s: 0.0,
        path_length_m: 0.0,
        heading_change_rad: 0.0,
        position_error_m: 0.0,
        position_error_rate_mps: 0.0,
        position_error_pct: 0.0,
        heading_error_rad: 0.0,
        heading_error_rate_radps: 0.0,
        heading_error_pct: 0.0,
    };
    zero.fields().iter().map(|(n, _)| format!("outage_{n}")).collect()
}

const TEXT: [&str; 8] = ["log", "folder", "path", "vehicle", "filter", "status", "error", "warm_start"];
const INTS: [&str; 15] = [
    "recommended",
    "exit_code",
    "warnings",
    "start_ns",
    "messages",
    "estimates",
    "fixes_used",
    "fixes_gated",
    "fixes_withheld",
    "fixes_ignored",
    "fixes_refused",
    "velocities_used",
    "velocities_gated",
    "reacquisitions",
    "calibration_reopened",
];
const FLOATS: [&str; 15] = [
    "duration_s",
    "distance_m",
    "radius_left_m",
    "radius_left_sigma_m",
    "radius_right_m",
    "radius_right_sigma_m",
    "gyro_scale",
    "gyro_scale_sigma",
    "gyro_bias_radps",
    "gyro_bias_sigma_radps",
    "track_m",
    "track_sigma_m",
    "gnss_latency_s",
    "gnss_latency_sigma_s",
    "time_offset_s",
];

impl Summary {
    /// An empty summary; `with_outage` adds the outage metric columns.
    pub fn new(with_outage: bool) -> Self {
        let mut names: Vec<(String, u8)> = Vec::new();
        // The order of the CSV: who, what happened, then the numbers.
        for n in [
            "log",
            "folder",
            "path",
            "vehicle",
            "filter",
            "status",
            "exit_code",
            "error",
            "warnings",
            "warm_start",
            "start_ns",
        ] {
            names.push((n.to_owned(), kind_of(n)));
        }
        for n in FLOATS[..2].iter().chain(&INTS[4..]).chain(&FLOATS[2..]) {
            names.push(((*n).to_owned(), kind_of(n)));
        }
        if with_outage {
            names.extend(outage_names().into_iter().map(|n| (n, 2)));
            // 1 on the row of the filter the log's verdict recommends (by the outage's error).
            names.push(("recommended".to_owned(), 1));
        }
        names.push(("wall_s".to_owned(), 2));
        let columns = names
            .into_iter()
            .map(|(name, k)| Column {
                name,
                values: match k {
                    0 => Values::Text(Vec::new()),
                    1 => Values::Int(Vec::new()),
                    _ => Values::Float(Vec::new()),
                },
            })
            .collect();
        Self { with_outage, columns }
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    /// The column named `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// Add the rows of one log.
    pub fn push(&mut self, run: &LogRun<'_>) {
        let filters: Vec<Option<&FilterReport>> = match run.report {
            Some(o) if !o.filters.is_empty() => o.filters.iter().map(Some).collect(),
            _ => vec![None],
        };
        let verdict = run.report.and_then(RunReport::verdict).map(|v| v.kind);
        for f in filters {
            let mut row = Row::of(run, f, self.with_outage);
            row.recommended = verdict.map(|k| f.is_some_and(|f| f.kind() == k));
            for c in &mut self.columns {
                match &mut c.values {
                    Values::Text(v) => v.push(row.text(&c.name)),
                    Values::Int(v) => v.push(row.int(&c.name)),
                    Values::Float(v) => v.push(row.float(&c.name).filter(|x| x.is_finite())),
                }
            }
        }
    }

    /// The summary as CSV: a header row, then one line per row; text fields with a comma, a
    /// quote or a line break are quoted (quotes doubled); floats in shortest round-trip form;
    /// none is an empty field.
    pub fn write_csv(&self, out: &mut dyn Write) -> std::io::Result<()> {
        let header: Vec<&str> = self.columns.iter().map(|c| c.name.as_str()).collect();
        writeln!(out, "{}", header.join(","))?;
        for r in 0..self.rows() {
            let fields: Vec<String> = self
                .columns
                .iter()
                .map(|c| match &c.values {
                    Values::Text(v) => v[r].as_deref().map_or_else(String::new, quote),
                    Values::Int(v) => v[r].map_or_else(String::new, |x| x.to_string()),
                    Values::Float(v) => v[r].map_or_else(String::new, |x| format!("{x:?}")),
                })
                .collect();
            writeln!(out, "{}", fields.join(","))?;
        }
        Ok(())
    }
}

fn kind_of(name: &str) -> u8 {
    if TEXT.contains(&name) {
        0
    } else if INTS.contains(&name) {
        1
    } else {
        2
    }
}

fn quote(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_owned() }
}

/// One row's values, by column name.
struct Row<'a> {
    run: &'a LogRun<'a>,
    filter: Option<&'a FilterReport>,
    outage: Vec<(String, f64)>,
    /// This row's filter is the log's verdict (None: the log has none).
    recommended: Option<bool>,
}

impl<'a> Row<'a> {
    fn of(run: &'a LogRun<'a>, filter: Option<&'a FilterReport>, with_outage: bool) -> Self {
        let outage = match (with_outage, filter.and_then(|f| f.summary.metrics)) {
            (true, Some(m)) => m.fields().iter().map(|(n, x)| (format!("outage_{n}"), *x)).collect(),
            _ => Vec::new(),
        };
        Self { run, filter, outage, recommended: None }
    }

    fn calibration(&self) -> Option<&Calibration> {
        self.filter.and_then(|f| f.summary.calibration.as_ref())
    }

    fn text(&self, name: &str) -> Option<String> {
        let r = self.run;
        match name {
            "log" => Some(r.stem.to_owned()),
            "folder" => Some(r.folder.to_owned()),
            "path" => Some(r.path.display().to_string()),
            "vehicle" => r.vehicle.map(str::to_owned),
            "filter" => self.filter.map(|f| f.summary.kind.name().to_owned()),
            "status" => Some(
                match r.status {
                    LogStatus::Ok => "ok",
                    LogStatus::Failed { .. } => "failed",
                    LogStatus::Duplicate { .. } => "duplicate",
                }
                .to_owned(),
            ),
            "error" => match r.status {
                LogStatus::Ok => None,
                LogStatus::Failed { error, .. } => Some(error.clone()),
                LogStatus::Duplicate { of } => {
                    Some(format!("the same content as {}: counted once", of.display()))
                }
            },
            "warm_start" => {
                let kind = self.filter.map(FilterReport::kind);
                r.warm_start.iter().find(|(k, _)| Some(*k) == kind).map(|(_, from)| from.clone())
            }
            _ => None,
        }
    }

    fn int(&self, name: &str) -> Option<i64> {
        let o = self.run.report;
        let s = self.filter.map(|f| &f.summary);
        let n = |x: u64| i64::try_from(x).ok();
        match name {
            "exit_code" => Some(i64::from(match self.run.status {
                LogStatus::Failed { code, .. } => *code,
                _ => 0,
            })),
            "warnings" => n(self.run.warnings as u64),
            "recommended" => self.recommended.map(i64::from),
            "start_ns" => o.and_then(|o| o.span_ns).map(|s| s.0),
            "messages" => o.and_then(|o| n(o.read.values().sum())),
            "estimates" => s.and_then(|s| n(s.estimates)),
            "fixes_used" => s.and_then(|s| n(s.fixes.used)),
            "fixes_gated" => s.and_then(|s| n(s.fixes.gated)),
            "fixes_withheld" => s.and_then(|s| n(s.fixes.withheld)),
            "fixes_ignored" => s.and_then(|s| n(s.fixes.ignored)),
            "fixes_refused" => s.and_then(|s| n(s.fixes.refused)),
            "velocities_used" => s.and_then(|s| n(s.stats.velocities_used)),
            "velocities_gated" => s.and_then(|s| n(s.stats.velocities_gated)),
            "reacquisitions" => s.and_then(|s| n(s.stats.reacquisitions)),
            "calibration_reopened" => s.and_then(|s| n(s.stats.calibration_reopened)),
            _ => None,
        }
    }

    fn float(&self, name: &str) -> Option<f64> {
        let o = self.run.report;
        let s = self.filter.map(|f| &f.summary);
        let c = self.calibration();
        let last = s.and_then(|s| s.last.as_ref());
        let latency = o.and_then(|o| o.latency.as_ref()).and_then(|l| l.as_ref().ok());
        let gyro = c.and_then(|c| c.gyro.as_ref());
        match name {
            "duration_s" => o.and_then(|o| o.span_ns).map(|(a, b)| (b - a) as f64 * 1e-9),
            "distance_m" => s.map(|s| s.distance_m),
            "radius_left_m" => c.map(|c| c.radius_left_m).or(last.map(|e| e.radius_left_m)),
            "radius_right_m" => c.map(|c| c.radius_right_m).or(last.map(|e| e.radius_right_m)),
            "radius_left_sigma_m" => c.map(|c| c.radius_covariance_m2[1][1].max(0.0).sqrt()),
            "radius_right_sigma_m" => c.map(|c| c.radius_covariance_m2[0][0].max(0.0).sqrt()),
            "gyro_scale" => gyro.map(|g| g.scale),
            "gyro_bias_radps" => gyro.map(|g| g.bias_radps),
            "gyro_scale_sigma" => gyro.map(|g| g.scale_and_bias_sigmas().0),
            "gyro_bias_sigma_radps" => gyro.map(|g| g.scale_and_bias_sigmas().1),
            "track_m" => c.and_then(|c| c.track).map(|t| t.track_m),
            "track_sigma_m" => c.and_then(|c| c.track).map(|t| t.variance_m2.max(0.0).sqrt()),
            "gnss_latency_s" => latency.map(wsnav_io::clock::OffsetEstimate::offset_s),
            "gnss_latency_sigma_s" => latency.map(|l| l.sigma_s),
            "time_offset_s" => o.and_then(|o| o.alignment.as_ref()).map(|a| a.offset_ns as f64 * 1e-9),
            "wall_s" => Some(self.run.wall_s),
            _ => self.outage.iter().find(|(n, _)| n == name).map(|(_, x)| *x),
        }
    }
}

impl Summary {
    /// The text of column `name` at `row` (None: empty, or not a text column).
    pub fn text_at(&self, name: &str, row: usize) -> Option<&str> {
        match self.column(name).map(|c| &c.values) {
            Some(Values::Text(v)) => v.get(row)?.as_deref(),
            _ => None,
        }
    }

    /// The number of column `name` at `row` (integers as floats; None: empty, or text).
    pub fn float_at(&self, name: &str, row: usize) -> Option<f64> {
        match self.column(name).map(|c| &c.values) {
            Some(Values::Float(v)) => v.get(row).copied().flatten(),
            Some(Values::Int(v)) => v.get(row).copied().flatten().map(|x| x as f64),
            _ => None,
        }
    }

    /// One row per vehicle and filter over the logs that ran through, in time order: the
    /// drives, the last drive's calibration, and the fleet's estimate, the mean of the drives'
    /// final values since the last drive that reopened its calibration (a tyre changed: the
    /// GNSS contradicted the warm start) with its standard error from their scatter
    /// (`sd / sqrt(n)`, taking the drives' errors as independent; fewer than 2 drives: none).
    #[must_use]
    pub fn vehicles(&self) -> Summary {
        let mut groups: BTreeMap<(String, String), Vec<usize>> = BTreeMap::new();
        for r in 0..self.rows() {
            if let (Some(v), Some(f), Some("ok")) =
                (self.text_at("vehicle", r), self.text_at("filter", r), self.text_at("status", r))
            {
                groups.entry((v.to_owned(), f.to_owned())).or_default().push(r);
            }
        }
        let mut t = Summary { with_outage: false, columns: Vec::new() };
        let text = |t: &mut Summary, name: &str, v: Vec<Option<String>>| {
            t.columns.push(Column { name: name.to_owned(), values: Values::Text(v) });
        };
        let mut keys = Vec::new();
        let mut rows_of = Vec::new();
        for ((v, f), mut rows) in groups {
            rows.sort_by_key(|&r| {
                (self.float_at("start_ns", r).map(|x| x as i64), self.text_at("log", r).map(str::to_owned))
            });
            keys.push((v, f));
            rows_of.push(rows);
        }
        text(&mut t, "vehicle", keys.iter().map(|k| Some(k.0.clone())).collect());
        text(&mut t, "filter", keys.iter().map(|k| Some(k.1.clone())).collect());
        let ints = |f: &dyn Fn(&[usize]) -> i64| Values::Int(rows_of.iter().map(|r| Some(f(r))).collect());
        let since_reopen = |rows: &[usize]| -> Vec<usize> {
            let from =
                rows.iter().rposition(|&r| self.float_at("calibration_reopened", r).unwrap_or(0.0) > 0.0);
            rows[from.unwrap_or(0)..].to_vec()
        };
        t.columns.push(Column { name: "drives".into(), values: ints(&|r| r.len() as i64) });
        t.columns
            .push(Column { name: "drives_in_mean".into(), values: ints(&|r| since_reopen(r).len() as i64) });
        let logs = |first: bool| -> Vec<Option<String>> {
            rows_of
                .iter()
                .map(|r| {
                    let at = if first { r.first() } else { r.last() };
                    at.and_then(|&i| self.text_at("log", i)).map(str::to_owned)
                })
                .collect()
        };
        text(&mut t, "first_log", logs(true));
        text(&mut t, "last_log", logs(false));
        let mut floats = |name: &str, f: &dyn Fn(&[usize]) -> Option<f64>| {
            let v = rows_of.iter().map(|r| f(r).filter(|x| x.is_finite())).collect();
            t.columns.push(Column { name: name.to_owned(), values: Values::Float(v) });
        };
        floats("distance_m", &|r| Some(r.iter().filter_map(|&i| self.float_at("distance_m", i)).sum()));
        floats("duration_s", &|r| Some(r.iter().filter_map(|&i| self.float_at("duration_s", i)).sum()));
        for c in [
            "radius_left_m",
            "radius_left_sigma_m",
            "radius_right_m",
            "radius_right_sigma_m",
            "gyro_scale",
            "gyro_bias_radps",
        ] {
            floats(&format!("last_{c}"), &|r| r.last().and_then(|&i| self.float_at(c, i)));
        }
        for (c, mean, sem) in [
            ("radius_left_m", "radius_left_mean_m", "radius_left_sem_m"),
            ("radius_right_m", "radius_right_mean_m", "radius_right_sem_m"),
            ("gyro_scale", "gyro_scale_mean", "gyro_scale_sem"),
            ("gyro_bias_radps", "gyro_bias_mean_radps", "gyro_bias_sem_radps"),
        ] {
            let values = |r: &[usize]| -> Vec<f64> {
                since_reopen(r).iter().filter_map(|&i| self.float_at(c, i)).collect()
            };
            floats(mean, &|r| {
                let v = values(r);
                (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
            });
            floats(sem, &|r| {
                let v = values(r);
                let n = v.len() as f64;
                (v.len() >= 2).then(|| {
                    let m = v.iter().sum::<f64>() / n;
                    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
                })
            });
        }
        if self.with_outage {
            let verdicts = self.vehicle_verdicts();
            let medians: Vec<Option<f64>> = keys
                .iter()
                .map(|(v, f)| {
                    let verdict =
                        verdicts.iter().find(|(name, _)| name == v).and_then(|(_, x)| x.as_ref())?;
                    verdict.value_of(FilterKind::from_name(f)?).filter(|x| x.is_finite())
                })
                .collect();
            let recommended: Vec<Option<i64>> = keys
                .iter()
                .map(|(v, f)| {
                    let verdict =
                        verdicts.iter().find(|(name, _)| name == v).and_then(|(_, x)| x.as_ref())?;
                    Some(i64::from(verdict.kind.name() == f))
                })
                .collect();
            t.columns.push(Column {
                name: "outage_position_error_pct_median".into(),
                values: Values::Float(medians),
            });
            t.columns.push(Column { name: "recommended".into(), values: Values::Int(recommended) });
        }
        t
    }

    /// Each vehicle's verdict (by name), by the median over its drives that ran through of each
    /// filter's outage error (% of the distance driven without GNSS); None for a vehicle without
    /// an outage figure, and for every vehicle without an outage.
    pub fn vehicle_verdicts(&self) -> Vec<(String, Option<Verdict>)> {
        let mut groups: BTreeMap<String, Vec<(String, Vec<f64>)>> = BTreeMap::new();
        for r in 0..self.rows() {
            let (Some(v), Some(f), Some("ok")) =
                (self.text_at("vehicle", r), self.text_at("filter", r), self.text_at("status", r))
            else {
                continue;
            };
            let filters = groups.entry(v.to_owned()).or_default();
            let i = filters.iter().position(|(name, _)| name == f).unwrap_or_else(|| {
                filters.push((f.to_owned(), Vec::new()));
                filters.len() - 1
            });
            if let Some(x) = self.float_at("outage_position_error_pct", r) {
                filters[i].1.push(x);
            }
        }
        groups
            .into_iter()
            .map(|(v, filters)| {
                let scores: Vec<Score> = filters
                    .into_iter()
                    .filter_map(|(f, x)| {
                        Some(Score { kind: FilterKind::from_name(&f)?, value: median(x).unwrap_or(f64::NAN) })
                    })
                    .collect();
                let verdict = if self.with_outage {
                    Verdict::new(&scores, VEHICLE_FIGURE, " %", FLEET_REFERENCE)
                } else {
                    None
                };
                (v, verdict)
            })
            .collect()
    }

    /// The verdict of each log (in the summary's order), by its outage's error at the end against
    /// the withheld GNSS fixes ([`crate::verdict::of_run`]): `(log, filter recommended or None)`.
    pub fn log_verdicts(&self) -> Vec<(String, Option<FilterKind>)> {
        let mut out: Vec<(String, Option<FilterKind>)> = Vec::new();
        for r in 0..self.rows() {
            let Some(log) = self.text_at("log", r) else { continue };
            if out.last().is_none_or(|(l, _)| l != log) {
                out.push((log.to_owned(), None));
            }
            if self.float_at("recommended", r) == Some(1.0)
                && let (Some(last), Some(f)) = (out.last_mut(), self.text_at("filter", r))
            {
                last.1 = FilterKind::from_name(f);
            }
        }
        out
    }

    /// The verdict over a set of this summary's rows (the whole fleet: every log that ran), by
    /// the median of each filter's outage error (% of distance); None without an outage.
    pub fn verdict(&self) -> Option<Verdict> {
        if !self.with_outage {
            return None;
        }
        let mut by_filter: BTreeMap<String, Vec<f64>> = BTreeMap::new();
        let mut order: Vec<String> = Vec::new();
        let mut logs = std::collections::BTreeSet::new();
        for r in 0..self.rows() {
            let (Some(f), Some("ok")) = (self.text_at("filter", r), self.text_at("status", r)) else {
                continue;
            };
            if !order.iter().any(|o| o == f) {
                order.push(f.to_owned());
            }
            if let Some(x) = self.float_at("outage_position_error_pct", r) {
                by_filter.entry(f.to_owned()).or_default().push(x);
                logs.insert(self.text_at("log", r).unwrap_or_default().to_owned());
            }
        }
        let scores: Vec<Score> = order
            .iter()
            .filter_map(|f| {
                let value = median(by_filter.get(f).cloned().unwrap_or_default()).unwrap_or(f64::NAN);
                Some(Score { kind: FilterKind::from_name(f)?, value })
            })
            .collect();
        let figure = format!(
            "median over {} logs of the position error at the outage's end, % of the distance driven without GNSS,",
            logs.len()
        );
        Verdict::new(&scores, &figure, " %", FLEET_REFERENCE)
    }
}

/// What a vehicle's verdict ranks (`vehicles.csv`'s `recommended`).
pub const VEHICLE_FIGURE: &str = "median over its drives of the position error at the outage's end, % of the distance driven without GNSS,";

/// What a fleet's figures are scored against (a fleet has no truth file).
pub const FLEET_REFERENCE: &str = "against the withheld GNSS fixes";

/// The median of `v` (None when empty).
fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) })
}

/// The logs a fleet runs: files as given; a directory's entries named `*.mcap` in name order
/// (not its subdirectories). An entry that cannot be read (a dangling or looping link, no
/// permission) is kept, so that it fails as a row of the summary instead of going missing.
pub fn collect_logs(paths: &[PathBuf]) -> Result<Vec<PathBuf>, RunError> {
    let mut logs = Vec::new();
    for p in paths {
        if p.is_dir() {
            let entries = std::fs::read_dir(p).map_err(|source| {
                RunError::Source(wsnav_io::Error::Io { file: p.clone(), action: "list", source })
            })?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .filter(|e| e.file_name().to_string_lossy().ends_with(".mcap"))
                .map(|e| e.path())
                // A directory named *.mcap is no log; anything else is tried.
                .filter(|f| !f.is_dir())
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(RunError::Usage(format!("{}: no *.mcap logs in this directory", p.display())));
            }
            logs.extend(found);
        } else {
            logs.push(p.clone());
        }
    }
    if logs.is_empty() {
        return Err(RunError::Usage("no logs: give LOG... or a directory of *.mcap logs".into()));
    }
    Ok(logs)
}

/// The stem of a log (its name without `.mcap`; the whole name when that leaves nothing).
pub fn stem_of(p: &Path) -> String {
    let name = p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned());
    match name.strip_suffix(".mcap") {
        Some(stem) => stem.to_owned(),
        None => p.file_stem().map_or(name.clone(), |s| s.to_string_lossy().into_owned()),
    }
}

/// A name as a file or folder name: characters other than ASCII letters, digits, `-`, `_` and
/// `.` become `_`; a leading `.` too (no hidden file, no `.` or `..`); an empty name is `_`.
pub fn sanitize(name: &str) -> String {
    let mut out: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect();
    if out.starts_with('.') {
        out.replace_range(..1, "_");
    }
    if out.is_empty() {
        out.push('_');
    }
    out
}

/// FNV-1a (64 bit) of `bytes`, continued from `hash`.
fn fnv1a(mut hash: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    hash
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// A name made safe ([`sanitize`]) that cannot collide with another: when sanitizing changed
/// it, 8 hex digits of a hash of the original follow a `~` (which [`sanitize`] never leaves),
/// so that `car/1` and `car_1` (and `car:1`) get three names.
pub fn safe_name(name: &str) -> String {
    let clean = sanitize(name);
    if clean == name { clean } else { format!("{clean}~{:08x}", fnv1a(FNV_OFFSET, name.as_bytes()) as u32) }
}

/// The output folders of logs under `OUT`: each stem made safe ([`safe_name`]), and two logs
/// whose names still meet (the same stem in two directories) told apart by `~2`, `~3`, ... in
/// the order given.
pub fn folder_names(logs: &[PathBuf]) -> Vec<String> {
    let mut taken: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = Vec::with_capacity(logs.len());
    for l in logs {
        let base = safe_name(&stem_of(l));
        let mut name = base.clone();
        let mut n = 1;
        while taken.contains_key(&name) {
            n += 1;
            name = format!("{base}~{n}");
        }
        taken.insert(name.clone(), 1);
        out.push(name);
    }
    out
}

/// The calibration file of a vehicle's filter in `--calibration-dir`: `<vehicle>.<filter>.json`,
/// the vehicle id made a safe and distinct name ([`safe_name`]).
pub fn calibration_file_name(vehicle: &str, kind: FilterKind) -> String {
    format!("{}.{}.json", safe_name(vehicle), kind.name())
}

/// For each log, the earlier log of the list with the same content (the same drive uploaded
/// twice), if any: logs of one size are hashed, equal hashes compared byte for byte. A log that
/// cannot be read is nobody's duplicate (it fails when it runs).
pub fn duplicates(logs: &[PathBuf]) -> Vec<Option<usize>> {
    let sizes: Vec<Option<u64>> = logs.iter().map(|p| std::fs::metadata(p).ok().map(|m| m.len())).collect();
    let mut hashes: Vec<Option<u64>> = vec![None; logs.len()];
    let mut out = vec![None; logs.len()];
    for i in 0..logs.len() {
        let Some(size) = sizes[i] else { continue };
        for j in 0..i {
            if sizes[j] != Some(size) || out[j].is_some() {
                continue;
            }
            for k in [i, j] {
                if hashes[k].is_none() {
                    hashes[k] = hash_file(&logs[k]);
                }
            }
            if hashes[i].is_some() && hashes[i] == hashes[j] && same_content(&logs[i], &logs[j]) {
                out[i] = Some(j);
                break;
            }
        }
    }
    out
}

fn hash_file(path: &Path) -> Option<u64> {
    let mut f = std::fs::File::open(path).ok()?;
    let mut buf = vec![0u8; 1 << 16];
    let mut hash = FNV_OFFSET;
    loop {
        let n = f.read(&mut buf).ok()?;
        if n == 0 {
            return Some(hash);
        }
        hash = fnv1a(hash, &buf[..n]);
    }
}

fn same_content(a: &Path, b: &Path) -> bool {
    let (Ok(mut fa), Ok(mut fb)) = (std::fs::File::open(a), std::fs::File::open(b)) else { return false };
    let (mut ba, mut bb) = (vec![0u8; 1 << 16], vec![0u8; 1 << 16]);
    loop {
        let Ok(na) = read_full(&mut fa, &mut ba) else { return false };
        let Ok(nb) = read_full(&mut fb, &mut bb) else { return false };
        if na != nb || ba[..na] != bb[..nb] {
            return false;
        }
        if na == 0 {
            return true;
        }
    }
}

fn read_full(f: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        let k = f.read(&mut buf[n..])?;
        if k == 0 {
            break;
        }
        n += k;
    }
    Ok(n)
}

/// The vehicle of a log: its config's `[vehicle] id`, else the `id` of its MCAP metadata record
/// `vehicle` ([`wsnav_io::metadata::vehicle_id`]); a metadata that cannot be read is no vehicle
/// (the log fails, if it is damaged, when it runs).
pub fn vehicle_of(path: &Path, config_id: &str) -> Option<String> {
    if !config_id.is_empty() {
        return Some(config_id.to_owned());
    }
    wsnav_io::metadata::vehicle_id(path).ok().flatten()
}

impl Summary {
    /// The summary as CSV bytes (see [`Summary::write_csv`]).
    pub fn csv_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let _ = self.write_csv(&mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_and_types() {
        let mut s = Summary::new(false);
        let status = LogStatus::Failed { code: 3, error: "bad \"file\"".into() };
        s.push(&LogRun {
            stem: "a,b",
            folder: "a_b~1",
            path: Path::new("/x/a,b.mcap"),
            vehicle: None,
            warm_start: &[],
            report: None,
            status: &status,
            warnings: 0,
            wall_s: 0.5,
        });
        let text = String::from_utf8(s.csv_bytes()).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with(
            "log,folder,path,vehicle,filter,status,exit_code,error,warnings,warm_start,start_ns,duration_s"
        ));
        assert!(header.ends_with(",wall_s"));
        assert_eq!(
            lines.next().unwrap().split(',').count(),
            header.split(',').count() + 2,
            "two quoted commas"
        );
        assert!(text.contains("\"a,b\"") && text.contains("\"bad \"\"file\"\"\""));
    }

    #[test]
    fn outage_columns_when_asked() {
        assert!(Summary::new(true).column("outage_position_error_m").is_some());
        assert!(Summary::new(false).column("outage_position_error_m").is_none());
    }

    #[test]
    fn names_never_collide_or_escape() {
        assert_eq!(sanitize("WVW ZZZ/1"), "WVW_ZZZ_1");
        assert_eq!(calibration_file_name("car-7", FilterKind::Gyro), "car-7.gyro.json");
        let (a, b) = (
            calibration_file_name("car/1", FilterKind::Gyro),
            calibration_file_name("car_1", FilterKind::Gyro),
        );
        assert_ne!(a, b);
        assert!(a.starts_with("car_1~") && b == "car_1.gyro.json", "{a} {b}");
        let logs: Vec<PathBuf> =
            ["d/...mcap", "d/..mcap", "d/.mcap", "e/a.mcap", "d/a.mcap", "d/a b.mcap", "d/a_b.mcap"]
                .map(PathBuf::from)
                .to_vec();
        let names = folder_names(&logs);
        let unique: std::collections::BTreeSet<&String> = names.iter().collect();
        assert_eq!(unique.len(), names.len(), "{names:?}");
        for n in &names {
            assert!(!n.is_empty() && !n.starts_with('.') && !n.contains('/'), "{n}");
        }
        assert_eq!(names[3], "a");
        assert_eq!(names[4], "a~2");
    }
}
