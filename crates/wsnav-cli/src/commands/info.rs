//! `wsnav-cli info LOG.mcap`: what is in a log and which sensor each channel feeds.

use std::path::PathBuf;

use anyhow::Context as _;
use wsnav_io::TopicConfig;
use wsnav_io::source::{LogInfo, Sensor};

use super::Context;

/// Arguments of `info`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MCAP log.
    pub log: PathBuf,
    /// A vehicle/topic configuration (TOML) whose [topics] decide the sensor mapping (every key: docs/config.md).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

fn time_s(ns: Option<u64>) -> String {
    ns.map_or("-".to_owned(), |t| format!("{:.3}", t as f64 * 1e-9))
}

/// Print the log's summary.
pub fn run(_ctx: Context, args: &Args) -> anyhow::Result<()> {
    let topics = match &args.config {
        Some(p) => wsnav_io::config::load(p)?.topics,
        None => TopicConfig::default(),
    };
    // The sensor mapping needs an opened source; when it fails (ambiguous channels, say) still list
    // the channels and say why.
    let (info, mapping_problem): (LogInfo, Option<String>) = match wsnav_io::source::open(&args.log, &topics)
    {
        Ok(source) => (source.info().clone(), None),
        Err(
            e @ (wsnav_io::Error::AmbiguousSensor { .. }
            | wsnav_io::Error::UnknownTopic { .. }
            | wsnav_io::Error::UnsupportedChannel { .. }),
        ) => (wsnav_io::source::info(&args.log).context("cannot read the log")?, Some(e.to_string())),
        Err(e) => return Err(e.into()),
    };
    println!("file:        {}", info.file.display());
    println!("size:        {} bytes", info.file_size);
    println!("profile:     {}", info.profile.as_deref().unwrap_or("-"));
    println!("library:     {}", info.library.as_deref().unwrap_or("-"));
    println!(
        "index:       {}",
        if info.indexed {
            "summary and chunk index".to_owned()
        } else {
            format!("none ({}); scanned", info.summary_problem.as_deref().unwrap_or("no summary"))
        }
    );
    if !info.compressions.is_empty() {
        let c: Vec<&str> =
            info.compressions.iter().map(|c| if c.is_empty() { "none" } else { c.as_str() }).collect();
        println!("compression: {}", c.join(", "));
    }
    println!("messages:    {}", info.message_count.map_or("-".to_owned(), |n| n.to_string()));
    println!(
        "log time:    {} .. {} s ({} s)",
        time_s(info.start_log_time_ns),
        time_s(info.end_log_time_ns),
        info.duration_s().map_or("-".to_owned(), |d| format!("{d:.3}"))
    );
    println!("channels:");
    let wt = info.channels.iter().map(|c| c.topic.len()).max().unwrap_or(5).max(5);
    let ws = info.channels.iter().map(|c| c.schema_name.len()).max().unwrap_or(4).max(4);
    println!(
        "  {:>3}  {:<wt$}  {:<ws$}  {:<8}  {:>9}  {:>9}  sensor",
        "id", "topic", "type", "encoding", "messages", "rate Hz"
    );
    for c in &info.channels {
        println!(
            "  {:>3}  {:<wt$}  {:<ws$}  {:<8}  {:>9}  {:>9}  {}",
            c.id,
            c.topic,
            c.schema_name,
            c.message_encoding,
            c.message_count.map_or("-".to_owned(), |n| n.to_string()),
            c.rate_hz().map_or("-".to_owned(), |r| format!("{r:.2}")),
            c.sensor.map_or("-", Sensor::name),
        );
    }
    let missing: Vec<&str> =
        Sensor::ALL.iter().filter(|s| info.channel_of(**s).is_none()).map(|s| s.name()).collect();
    if let Some(p) = mapping_problem {
        println!("sensor mapping: {p}");
    } else if !missing.is_empty() {
        println!("sensors without a channel: {}", missing.join(", "));
    }
    if let Some(e) = &info.scan_error {
        println!("scan stopped: {e}");
        // What could be read is listed above; the file itself is damaged (exit code 3).
        return Err(
            wsnav_io::Error::Corrupt { file: info.file.clone(), offset: None, what: e.clone() }.into()
        );
    }
    Ok(())
}
