//! The fleet summary as Parquet (`OUT/summary.parquet`, `OUT/vehicles.parquet`): the CLI's
//! (the `parquet` feature; Python writes Parquet through pyarrow). The summary itself, its
//! columns and its CSV are the run engine's ([`wsnav_run::fleet::Summary`]).

use wsnav_run::fleet::{Summary, Values};

/// Key-value metadata of the Parquet file: what wrote it and the command's options.
pub type KeyValues = Vec<(String, String)>;

/// A nullable column as its values and definition levels (1: present, 0: null).
#[cfg(feature = "parquet")]
fn split<T: Clone>(v: &[Option<T>]) -> (Vec<T>, Vec<i16>) {
    (v.iter().flatten().cloned().collect(), v.iter().map(|x| i16::from(x.is_some())).collect())
}

/// The summary as Parquet (uncompressed: a summary is small): text columns as UTF-8 byte
/// arrays, integers as int64 (`start_ns` as timestamp[ns, UTC]), floats as double, none as
/// null; `metadata` as the file's key-value metadata.
#[cfg(feature = "parquet")]
pub fn write_parquet(summary: &Summary, file: std::fs::File, metadata: &KeyValues) -> Result<(), String> {
    use parquet::data_type::{ByteArray, ByteArrayType, DoubleType, Int64Type};

    let fields: Vec<String> = summary
        .columns
        .iter()
        .map(|c| match (&c.values, c.name.as_str()) {
            (Values::Text(_), n) => format!("OPTIONAL BYTE_ARRAY {n} (UTF8);"),
            (Values::Int(_), n @ "start_ns") => format!("OPTIONAL INT64 {n} (TIMESTAMP(NANOS,true));"),
            (Values::Int(_), n) => format!("OPTIONAL INT64 {n};"),
            (Values::Float(_), n) => format!("OPTIONAL DOUBLE {n};"),
        })
        .collect();
    let mut writer = crate::parquet::file_writer("summary", &fields, metadata, file)?;
    let err = |e: parquet::errors::ParquetError| e.to_string();
    let mut group = writer.next_row_group().map_err(err)?;
    for c in &summary.columns {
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
