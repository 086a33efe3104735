//! The fleet summary (`run LOG... | DIR --out-dir OUT`): one row per log and filter, as typed
//! columns written to `OUT/summary.csv`; and the vehicle a log belongs to from its MCAP
//! metadata. The scheduling (rayon) is the binary's (`commands/fleet.rs`).

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::Path;

use wsnav_core::Calibration;
use wsnav_core::session::FilterKind;

use crate::pipeline::RunOutcome;

/// The MCAP metadata record that names the vehicle (its `id` entry), as `simulate --vehicle-id`
/// writes it.
pub const VEHICLE_METADATA: &str = "vehicle";

/// Largest summary section read for the metadata index (bytes).
const MAX_SUMMARY: u64 = 64 << 20;
/// Largest metadata record read (bytes).
const MAX_METADATA: u64 = 1 << 20;
/// The footer record (opcode, length, summary start, summary offset start, CRC) and the magic.
const FOOTER_AND_MAGIC: u64 = 1 + 8 + 20 + 8;

/// The vehicle id of an MCAP log from its metadata: the `id` entry of the record named
/// [`VEHICLE_METADATA`], found through the summary's metadata index. `Ok(None)` when the log
/// has no summary, no such record or no `id`; `Err` names what is wrong and where.
pub fn vehicle_from_metadata(path: &Path) -> Result<Option<String>, String> {
    let at = |what: String| format!("{}: {what}", path.display());
    let mut file = std::fs::File::open(path).map_err(|e| at(format!("cannot open: {e}")))?;
    let len = file.metadata().map_err(|e| at(format!("cannot stat: {e}")))?.len();
    if len < 8 + FOOTER_AND_MAGIC {
        return Ok(None);
    }
    let mut read_at = |offset: u64, n: u64| -> Result<Vec<u8>, String> {
        let mut buf = vec![0; usize::try_from(n).map_err(|_| at("length out of range".into()))?];
        file.seek(SeekFrom::Start(offset))
            .and_then(|_| file.read_exact(&mut buf))
            .map_err(|e| at(format!("cannot read {n} bytes at byte {offset}: {e}")))?;
        Ok(buf)
    };
    let footer = read_at(len - FOOTER_AND_MAGIC, FOOTER_AND_MAGIC)?;
    if footer[0] != 0x02 || &footer[29..] != b"\x89MCAP0\r\n" {
        return Ok(None); // no footer (a file cut short): no summary to look in
    }
    let summary_start = u64::from_le_bytes(footer[9..17].try_into().unwrap_or_default());
    let summary_end = len - FOOTER_AND_MAGIC;
    if summary_start == 0 || summary_start > summary_end {
        return Ok(None);
    }
    if summary_end - summary_start > MAX_SUMMARY {
        return Err(at(format!(
            "summary section of {} bytes: larger than 64 MiB",
            summary_end - summary_start
        )));
    }
    let summary = read_at(summary_start, summary_end - summary_start)?;
    let mut index = None;
    for record in mcap::read::LinearReader::sans_magic(&summary) {
        match record {
            Ok(mcap::records::Record::MetadataIndex(m)) if m.name == VEHICLE_METADATA => {
                index = Some((m.offset, m.length));
            }
            Ok(_) => {}
            Err(e) => return Err(at(format!("summary section: {e}"))),
        }
    }
    let Some((offset, length)) = index else {
        return Ok(None);
    };
    if length > MAX_METADATA || offset.checked_add(length).is_none_or(|end| end > summary_start) {
        return Err(at(format!(
            "metadata index '{VEHICLE_METADATA}': {length} bytes at byte {offset}, outside the data section"
        )));
    }
    let bytes = read_at(offset, length)?;
    match mcap::read::LinearReader::sans_magic(&bytes).next() {
        Some(Ok(mcap::records::Record::Metadata(m))) => {
            Ok(m.metadata.get("id").filter(|s| !s.is_empty()).cloned())
        }
        Some(Err(e)) => Err(at(format!("metadata '{VEHICLE_METADATA}' at byte {offset}: {e}"))),
        _ => Err(at(format!(
            "metadata index '{VEHICLE_METADATA}' points at byte {offset}, not at a metadata record"
        ))),
    }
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
    /// The log's stem (its folder under `OUT`).
    pub stem: &'a str,
    /// The log file.
    pub path: &'a Path,
    /// The vehicle (config `[vehicle] id`, else the log's metadata).
    pub vehicle: Option<&'a str>,
    /// The drive whose calibration this one started from (its stem), or the file.
    pub warm_start: Option<&'a str>,
    /// The pipeline's outcome, when it ran (a log cut short by damage has one too).
    pub outcome: Option<&'a RunOutcome>,
    /// The exit code and the error, when the log failed.
    pub error: Option<(u8, &'a str)>,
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

const TEXT: [&str; 7] = ["log", "path", "vehicle", "filter", "status", "error", "warm_start"];
const INTS: [&str; 13] = [
    "exit_code",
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
const FLOATS: [&str; 13] = [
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
    "gnss_latency_s",
    "gnss_latency_sigma_s",
    "time_offset_s",
];

impl Summary {
    /// An empty summary; `with_outage` adds the outage metric columns.
    pub fn new(with_outage: bool) -> Self {
        let mut names: Vec<(String, u8)> = Vec::new();
        // The order of the CSV: who, what happened, then the numbers.
        for n in
            ["log", "path", "vehicle", "filter", "status", "exit_code", "error", "warm_start", "start_ns"]
        {
            names.push((n.to_owned(), kind_of(n)));
        }
        for n in FLOATS[..2].iter().chain(&INTS[2..]).chain(&FLOATS[2..]) {
            names.push(((*n).to_owned(), kind_of(n)));
        }
        if with_outage {
            names.extend(outage_names().into_iter().map(|n| (n, 2)));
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
        let filters: Vec<Option<&crate::pipeline::FilterOutcome>> = match run.outcome {
            Some(o) if !o.filters.is_empty() => o.filters.iter().map(Some).collect(),
            _ => vec![None],
        };
        for f in filters {
            let row = Row::of(run, f, self.with_outage);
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
    filter: Option<&'a crate::pipeline::FilterOutcome>,
    outage: Vec<(String, f64)>,
}

impl<'a> Row<'a> {
    fn of(
        run: &'a LogRun<'a>,
        filter: Option<&'a crate::pipeline::FilterOutcome>,
        with_outage: bool,
    ) -> Self {
        let outage = match (with_outage, filter.and_then(|f| f.summary.metrics)) {
            (true, Some(m)) => m.fields().iter().map(|(n, x)| (format!("outage_{n}"), *x)).collect(),
            _ => Vec::new(),
        };
        Self { run, filter, outage }
    }

    fn calibration(&self) -> Option<&Calibration> {
        self.filter.and_then(|f| f.summary.calibration.as_ref())
    }

    fn text(&self, name: &str) -> Option<String> {
        let r = self.run;
        match name {
            "log" => Some(r.stem.to_owned()),
            "path" => Some(r.path.display().to_string()),
            "vehicle" => r.vehicle.map(str::to_owned),
            "filter" => self.filter.map(|f| f.summary.kind.name().to_owned()),
            "status" => Some(if r.error.is_some() { "failed" } else { "ok" }.to_owned()),
            "error" => r.error.map(|(_, e)| e.to_owned()),
            "warm_start" => r.warm_start.map(str::to_owned),
            _ => None,
        }
    }

    fn int(&self, name: &str) -> Option<i64> {
        let o = self.run.outcome;
        let s = self.filter.map(|f| &f.summary);
        let n = |x: u64| i64::try_from(x).ok();
        match name {
            "exit_code" => Some(i64::from(self.run.error.map_or(0, |(c, _)| c))),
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
        let o = self.run.outcome;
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
            "gnss_latency_s" => latency.map(wsnav_io::clock::OffsetEstimate::offset_s),
            "gnss_latency_sigma_s" => latency.map(|l| l.sigma_s),
            "time_offset_s" => o.and_then(|o| o.alignment.as_ref()).map(|a| a.offset_ns as f64 * 1e-9),
            "wall_s" => Some(self.run.wall_s),
            _ => self.outage.iter().find(|(n, _)| n == name).map(|(_, x)| *x),
        }
    }
}

impl Summary {
    fn text_at(&self, name: &str, row: usize) -> Option<&str> {
        match self.column(name).map(|c| &c.values) {
            Some(Values::Text(v)) => v.get(row)?.as_deref(),
            _ => None,
        }
    }

    fn float_at(&self, name: &str, row: usize) -> Option<f64> {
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
        t
    }
}

/// A nullable column as its values and definition levels (1: present, 0: null).
#[cfg(feature = "parquet")]
fn split<T: Clone>(v: &[Option<T>]) -> (Vec<T>, Vec<i16>) {
    (v.iter().flatten().cloned().collect(), v.iter().map(|x| i16::from(x.is_some())).collect())
}

/// Key-value metadata of the Parquet file: what wrote it and the command's options.
pub type KeyValues = Vec<(String, String)>;

impl Summary {
    /// The summary as Parquet (uncompressed: a summary is small): text columns as UTF-8 byte
    /// arrays, integers as int64 (`start_ns` as timestamp[ns, UTC]), floats as double, none as
    /// null; `metadata` as the file's key-value metadata.
    #[cfg(feature = "parquet")]
    pub fn write_parquet(&self, file: std::fs::File, metadata: &KeyValues) -> Result<(), String> {
        use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};
        use parquet::file::metadata::KeyValue;
        use parquet::file::properties::WriterProperties;
        use parquet::file::writer::SerializedFileWriter;

        let fields: Vec<String> = self
            .columns
            .iter()
            .map(|c| match (&c.values, c.name.as_str()) {
                (Values::Text(_), n) => format!("OPTIONAL BYTE_ARRAY {n} (UTF8);"),
                (Values::Int(_), n @ "start_ns") => format!("OPTIONAL INT64 {n} (TIMESTAMP(NANOS,true));"),
                (Values::Int(_), n) => format!("OPTIONAL INT64 {n};"),
                (Values::Float(_), n) => format!("OPTIONAL DOUBLE {n};"),
            })
            .collect();
        let schema = parquet::schema::parser::parse_message_type(&format!(
            "message summary {{ {} }}",
            fields.join(" ")
        ))
        .map_err(|e| format!("parquet schema: {e}"))?;
        let props = WriterProperties::builder()
            .set_created_by(concat!("wsnav-cli ", env!("CARGO_PKG_VERSION")).to_owned())
            .set_key_value_metadata(Some(
                metadata.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect(),
            ))
            .build();
        let err = |e: parquet::errors::ParquetError| e.to_string();
        let mut writer =
            SerializedFileWriter::new(file, std::sync::Arc::new(schema), std::sync::Arc::new(props))
                .map_err(err)?;
        let mut group = writer.next_row_group().map_err(err)?;
        for c in &self.columns {
            let Some(mut col) = group.next_column().map_err(err)? else {
                return Err(format!("parquet: no column for {}", c.name));
            };
            match &c.values {
                Values::Text(v) => {
                    let (values, defs) = split(v);
                    let values: Vec<ByteArray> =
                        values.into_iter().map(|s| ByteArray::from(s.into_bytes())).collect();
                    col.typed::<ByteArrayType>().write_batch(&values, Some(&defs), None).map_err(err)?;
                }
                Values::Int(v) => {
                    let (values, defs) = split(v);
                    col.typed::<Int64Type>().write_batch(&values, Some(&defs), None).map_err(err)?;
                }
                Values::Float(v) => {
                    let (values, defs) = split(v);
                    col.typed::<DoubleType>().write_batch(&values, Some(&defs), None).map_err(err)?;
                }
            }
            col.close().map_err(err)?;
        }
        group.close().map_err(err)?;
        writer.close().map_err(err)?;
        Ok(())
    }
}

/// The filter named in a calibration file name `<vehicle>.<filter>.json` of `--calibration-dir`.
pub fn calibration_file_name(vehicle: &str, kind: FilterKind) -> String {
    format!("{}.{}.json", sanitize(vehicle), kind.name())
}

/// A vehicle id as a file name: characters other than letters, digits, `-`, `_` and `.`
/// become `_` (a VIN stays as it is).
pub fn sanitize(id: &str) -> String {
    id.chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quotes_and_types() {
        let mut s = Summary::new(false);
        let run = LogRun {
            stem: "a,b",
            path: Path::new("/x/a,b.mcap"),
            vehicle: None,
            warm_start: None,
            outcome: None,
            error: Some((3, "bad \"file\"")),
            wall_s: 0.5,
        };
        s.push(&run);
        let mut out = Vec::new();
        s.write_csv(&mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let mut lines = text.lines();
        let header = lines.next().unwrap();
        assert!(
            header
                .starts_with("log,path,vehicle,filter,status,exit_code,error,warm_start,start_ns,duration_s")
        );
        assert!(header.ends_with(",wall_s"));
        assert_eq!(
            lines.next().unwrap().split(',').count(),
            header.split(',').count() + 2,
            "two quoted commas"
        );
        assert!(text.contains("\"a,b\""));
        assert!(text.contains("\"bad \"\"file\"\"\""));
    }

    #[test]
    fn outage_columns_when_asked() {
        assert!(Summary::new(true).column("outage_position_error_m").is_some());
        assert!(Summary::new(false).column("outage_position_error_m").is_none());
    }

    #[test]
    fn names_are_files() {
        assert_eq!(sanitize("WVW ZZZ/1"), "WVW_ZZZ_1");
        assert_eq!(calibration_file_name("car-7", FilterKind::Gyro), "car-7.gyro.json");
    }
}
