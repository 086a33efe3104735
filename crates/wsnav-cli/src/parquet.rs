//! `run --parquet FILE`: the estimates as Parquet, the CSV's columns in the CSV's order
//! ([`wsnav_io::csv::EstimateTable`]) with their types: `stamp_ns` int64, `time_utc`
//! timestamp[ns, UTC], `gnss_used` (and `fwd_gnss_used`) boolean, `filter` UTF-8, the rest double,
//! empty cells null. Python's `Result.to_parquet` writes the same columns through pyarrow.

use wsnav_core::session::{FilterKind, Output};
use wsnav_io::csv::{CellType, ColumnData, EstimateTable};
use wsnav_run::sink::{Sink, SinkError, SinkEstimate};
use wsnav_run::{RunReport, RunSpec};

/// Holds a run's estimates; at the end of the run, [`ParquetSink::write`] writes them.
#[derive(Debug, Default)]
pub struct ParquetSink {
    rows: Vec<(FilterKind, Output, Option<Output>)>,
    table: Option<EstimateTable>,
}

impl Sink for ParquetSink {
    fn estimate(&mut self, e: &SinkEstimate<'_>) -> Result<(), SinkError> {
        self.rows.push((e.kind, *e.output, e.forward.copied()));
        Ok(())
    }

    /// The table, once the run's filters (the columns' union of states) are known.
    fn finish(&mut self, report: &RunReport) -> Result<(), SinkError> {
        let kinds: Vec<FilterKind> = report.filters.iter().map(wsnav_run::FilterReport::kind).collect();
        let mut table = EstimateTable::new(&kinds, report.smoothed);
        for (kind, output, forward) in core::mem::take(&mut self.rows) {
            table.push(kind, &output, forward.as_ref());
        }
        self.table = Some(table);
        Ok(())
    }
}

impl ParquetSink {
    /// Write the table to `path` (staged and renamed into place), with the command line in its
    /// metadata.
    pub fn write(&self, path: &std::path::Path, _spec: &RunSpec) -> anyhow::Result<()> {
        let table = self.table.as_ref().ok_or_else(|| anyhow::anyhow!("--parquet: the run gave no table"))?;
        let mut bytes = Vec::new();
        write_table(table, &mut bytes, &metadata())
            .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
        wsnav_run::output::write_file(path, &bytes)?;
        Ok(())
    }
}

/// What wrote the file.
fn metadata() -> Vec<(String, String)> {
    vec![
        ("wsnav.command".to_owned(), std::env::args().collect::<Vec<_>>().join(" ")),
        ("wsnav.version".to_owned(), env!("CARGO_PKG_VERSION").to_owned()),
    ]
}

/// `table` as one row group of a Parquet file (uncompressed).
pub fn write_table(
    table: &EstimateTable,
    out: &mut Vec<u8>,
    metadata: &[(String, String)],
) -> Result<(), String> {
    use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};

    let fields: Vec<String> = table
        .columns
        .iter()
        .map(|(name, ty, _)| match ty {
            CellType::Stamp => format!("REQUIRED INT64 {name};"),
            CellType::Time => format!("REQUIRED INT64 {name} (TIMESTAMP(NANOS,true));"),
            CellType::Float => format!("OPTIONAL DOUBLE {name};"),
            CellType::Bool => format!("OPTIONAL BOOLEAN {name};"),
            CellType::Text => format!("REQUIRED BYTE_ARRAY {name} (UTF8);"),
        })
        .collect();
    let mut writer = file_writer("estimates", &fields, metadata, out)?;
    let err = |e: parquet::errors::ParquetError| e.to_string();
    let mut group = writer.next_row_group().map_err(err)?;
    for (name, _, data) in &table.columns {
        let Some(mut col) = group.next_column().map_err(err)? else {
            return Err(format!("parquet: no column for {name}"));
        };
        match data {
            ColumnData::Stamps(v) => {
                col.typed::<Int64Type>().write_batch(v, None, None).map_err(err)?;
            }
            ColumnData::Floats(v) => {
                let values: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
                let defs: Vec<i16> = v.iter().map(|x| i16::from(x.is_finite())).collect();
                col.typed::<DoubleType>().write_batch(&values, Some(&defs), None).map_err(err)?;
            }
            ColumnData::Flags(v) => {
                let values: Vec<bool> = v.iter().flatten().copied().collect();
                let defs: Vec<i16> = v.iter().map(|x| i16::from(x.is_some())).collect();
                col.typed::<BoolType>().write_batch(&values, Some(&defs), None).map_err(err)?;
            }
            ColumnData::Texts(v) => {
                let values: Vec<ByteArray> =
                    v.iter().map(|s| ByteArray::from(s.as_bytes().to_vec())).collect();
                col.typed::<ByteArrayType>().write_batch(&values, None, None).map_err(err)?;
            }
        }
        col.close().map_err(err)?;
    }
    group.close().map_err(err)?;
    writer.close().map_err(err)?;
    Ok(())
}

/// A Parquet writer into `out` for the message `name` with `fields` (the schema's lines, e.g.
/// `OPTIONAL DOUBLE x;`), made by wsnav-cli, with `metadata` as its key-value metadata: the
/// estimates' and the fleet summary's.
pub(crate) fn file_writer<W: std::io::Write + Send>(
    name: &str,
    fields: &[String],
    metadata: &[(String, String)],
    out: W,
) -> Result<parquet::file::writer::SerializedFileWriter<W>, String> {
    use parquet::file::metadata::KeyValue;
    use parquet::file::properties::WriterProperties;
    use std::sync::Arc;

    let schema =
        parquet::schema::parser::parse_message_type(&format!("message {name} {{ {} }}", fields.join(" ")))
            .map_err(|e| format!("parquet schema: {e}"))?;
    let props = WriterProperties::builder()
        .set_created_by(concat!("wsnav-cli ", env!("CARGO_PKG_VERSION")).to_owned())
        .set_key_value_metadata(Some(
            metadata.iter().map(|(k, v)| KeyValue::new(k.clone(), v.clone())).collect(),
        ))
        .build();
    parquet::file::writer::SerializedFileWriter::new(out, Arc::new(schema), Arc::new(props))
        .map_err(|e| e.to_string())
}
