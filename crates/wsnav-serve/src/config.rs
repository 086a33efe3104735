//! The service's configuration: a wsnav configuration file (the CLI's TOML: `[vehicle]`,
//! `[tuning]`, `[output]`, `[can]`, ...; see docs/config.md) with one more table, `[service]`.
//! `[vehicle] id` is ignored: each vehicle's id is its topic's. Every key is optional.
//!
//! ```toml
//! [service]
//! broker = "mqtt://127.0.0.1:1883"  # --broker overrides
//! store = "state.db"                # --store overrides
//! client_id = "wsnav-serve"         # the MQTT client id of the persistent session
//! shared_group = ""                 # "g": subscribe $share/g/wsnav/+/in (several instances)
//! filter = "fused"                  # the filter kind of every vehicle
//! tyre_monitor = true               # tyre events on wsnav/<vehicle>/events
//! snapshot_interval_s = 1.0         # snapshots written (and batches acknowledged) this often
//! idle_after_s = 300.0              # a vehicle silent this long is snapshotted and dropped
//! health_interval_s = 10.0          # the metrics line and the wsnav/health message
//! shards = 4                        # tasks the vehicles are spread over
//! [output]
//! rate_hz = 10.0                    # estimates per second per vehicle
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Deserialize;
use wsnav_core::session::FilterKind;
use wsnav_io::config::RunConfig;

/// Everything the service is configured with.
#[derive(Clone, Debug)]
pub struct ServiceConfig {
    /// The `[service]` table.
    pub service: ServiceTable,
    /// The filter configuration template (the vehicle id replaced per vehicle), the output rate
    /// and the `[can]` mapping.
    pub run: RunConfig,
    /// The filter kind.
    pub kind: FilterKind,
}

/// The `[service]` table.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServiceTable {
    /// `mqtt://host:port`.
    pub broker: String,
    /// The SQLite file.
    pub store: PathBuf,
    /// MQTT client id.
    pub client_id: String,
    /// Shared-subscription group, empty for none.
    pub shared_group: String,
    /// Filter kind name.
    pub filter: String,
    /// Tyre monitor on.
    pub tyre_monitor: bool,
    /// Seconds between store writes.
    pub snapshot_interval_s: f64,
    /// Seconds of silence after which a vehicle is dropped from memory.
    pub idle_after_s: f64,
    /// Seconds between health reports.
    pub health_interval_s: f64,
    /// Shard tasks.
    pub shards: usize,
}

impl Default for ServiceTable {
    fn default() -> Self {
        Self {
            broker: "mqtt://127.0.0.1:1883".into(),
            store: "state.db".into(),
            client_id: "wsnav-serve".into(),
            shared_group: String::new(),
            filter: "fused".into(),
            tyre_monitor: true,
            snapshot_interval_s: 1.0,
            idle_after_s: 300.0,
            health_interval_s: 10.0,
            shards: 4,
        }
    }
}

impl ServiceConfig {
    /// Parses a configuration's text; `origin` names it in errors and relative paths (the DBC)
    /// are taken from `dir`.
    pub fn parse(text: &str, origin: &str, dir: Option<&Path>) -> Result<Self> {
        let mut table: toml::Table = toml::from_str(text).with_context(|| format!("{origin}: not TOML"))?;
        let service = match table.remove("service") {
            Some(v) => {
                ServiceTable::deserialize(v).map_err(|e| anyhow::anyhow!("{origin}: [service]: {e}"))?
            }
            None => ServiceTable::default(),
        };
        let mut run = wsnav_io::config::from_table(table, origin).map_err(|e| anyhow::anyhow!("{e}"))?;
        if let (Some(can), Some(dir)) = (run.topics.can.as_mut(), dir)
            && can.dbc.is_relative()
        {
            can.dbc = dir.join(&can.dbc);
        }
        let kind = FilterKind::from_name(&service.filter).with_context(|| {
            format!("{origin}: [service] filter \"{}\" is not a filter kind", service.filter)
        })?;
        if !(service.snapshot_interval_s > 0.0
            && service.idle_after_s > 0.0
            && service.health_interval_s > 0.0)
        {
            bail!("{origin}: [service] intervals must be positive");
        }
        if service.shards == 0 {
            bail!("{origin}: [service] shards must be at least 1");
        }
        Ok(Self { service, run, kind })
    }

    /// Reads the file at `path`.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, &path.display().to_string(), path.parent())
    }

    /// The defaults.
    ///
    /// # Panics
    /// Never: the defaults are valid (a unit test parses them).
    pub fn default_config() -> Self {
        Self::parse("", "defaults", None).expect("the defaults are valid")
    }
}

/// `mqtt://host:port` (or `host:port`, or `host`) as host and port.
pub fn broker_address(url: &str) -> Result<(String, u16)> {
    let rest = url.strip_prefix("mqtt://").or_else(|| url.strip_prefix("tcp://")).unwrap_or(url);
    let rest = rest.trim_end_matches('/');
    match rest.rsplit_once(':') {
        Some((host, port)) => Ok((
            host.to_owned(),
            port.parse().with_context(|| format!("broker {url}: port is not a number"))?,
        )),
        None if !rest.is_empty() => Ok((rest.to_owned(), 1883)),
        None => bail!("broker {url}: no host"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_table_and_wsnav_tables() {
        let c = ServiceConfig::parse(
            "[service]\nfilter = \"wheelspeed\"\nshards = 3\n[vehicle]\ntrack_m = 1.5\n[output]\nrate_hz = 5.0\n",
            "t",
            None,
        )
        .unwrap();
        assert_eq!(c.kind, FilterKind::Wheelspeed);
        assert_eq!(c.service.shards, 3);
        assert!((c.run.filter.vehicle.track_m - 1.5).abs() < 1e-12);
        assert_eq!(c.run.output_period_ns(), 200_000_000);
        assert!(ServiceConfig::parse("[service]\nnope = 1\n", "t", None).is_err());
        assert!(ServiceConfig::parse("[vehicle]\nnope = 1\n", "t", None).is_err());
        assert_eq!(broker_address("mqtt://127.0.0.1:1884").unwrap(), ("127.0.0.1".into(), 1884));
        assert_eq!(broker_address("localhost").unwrap(), ("localhost".into(), 1883));
    }
}
