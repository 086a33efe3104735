//! [`RunSpec`]: what to run, as every face builds it; and the rules of its options, written
//! once: the default filters ([`DEFAULT_FILTERS`]), `both` and `all`, the outage window's text,
//! the time offset, the configuration's precedence ([`resolve_config`]) and the option table
//! ([`OPTIONS`]) that the CLI's flags and Python's keywords are checked against.

use std::path::{Path, PathBuf};

use wsnav_core::Calibration;
use wsnav_core::session::FilterKind;
use wsnav_io::config::RunConfig;
use wsnav_io::recording::TimeOffset;
use wsnav_io::truth::TruthRow;

use crate::error::RunError;

/// The filters a run gets when none is named, by whether the input has a gyro.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DefaultFilters {
    /// With a gyro (an IMU channel, a `[can] yaw_rate`, gyro samples in a drive).
    pub with_gyro: &'static [FilterKind],
    /// Without one.
    pub without_gyro: &'static [FilterKind],
}

/// The default filters of every face (the CLI's `run` without `--filter`, Python's
/// `wsnav.run(filter=None)`, Dask): the fused filter, the one estimate from every sensor; where
/// there is no gyro it is the wheel-speed filter with the effective track (and a run says so).
pub const DEFAULT_FILTERS: DefaultFilters =
    DefaultFilters { with_gyro: &[FilterKind::Fused], without_gyro: &[FilterKind::Fused] };

/// The paper's two filters: what `both` names.
pub const BOTH: [FilterKind; 2] = [FilterKind::Wheelspeed, FilterKind::Gyro];

/// Which filters to run.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub enum FilterChoice {
    /// [`DEFAULT_FILTERS`], decided once the input is open.
    #[default]
    Default,
    /// These, in output order.
    Kinds(Vec<FilterKind>),
}

impl FilterChoice {
    /// Parse a filter option: a filter's name, `both` (the paper's two), `all` (every kind), or
    /// several of those separated by commas (`wheelspeed,gyro-eq`); `default` (or an empty
    /// text) is [`FilterChoice::Default`].
    pub fn parse(text: &str) -> Result<Self, RunError> {
        let text = text.trim();
        if text.is_empty() || text == "default" {
            return Ok(Self::Default);
        }
        let mut kinds: Vec<FilterKind> = Vec::new();
        for name in text.split(',').map(str::trim) {
            let these: Vec<FilterKind> = match name {
                "both" => BOTH.to_vec(),
                "all" => FilterKind::ALL.to_vec(),
                _ => vec![FilterKind::from_name(name).ok_or_else(|| {
                    let names: Vec<&str> = FilterKind::ALL.iter().map(|k| k.name()).collect();
                    RunError::Usage(format!(
                        "unknown filter '{name}'; one of: {}, both (wheelspeed and gyro), all",
                        names.join(", ")
                    ))
                })?],
            };
            for k in these {
                if !kinds.contains(&k) {
                    kinds.push(k);
                }
            }
        }
        Ok(Self::Kinds(kinds))
    }

    /// The filters for an input with or without a gyro.
    pub fn kinds(&self, has_gyro: bool) -> Vec<FilterKind> {
        match self {
            Self::Default if has_gyro => DEFAULT_FILTERS.with_gyro.to_vec(),
            Self::Default => DEFAULT_FILTERS.without_gyro.to_vec(),
            Self::Kinds(k) => k.clone(),
        }
    }
}

/// A software GNSS outage as asked: `start_s` seconds from the first stamp to `end_s` (a
/// negative `end_s` counts back from the log's end, `--gnss-outage 150:-5`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutageSpec {
    /// From the first sensor header stamp (s), not negative.
    pub start_s: f64,
    /// To (s); negative: before the end of the log.
    pub end_s: f64,
}

impl OutageSpec {
    /// A window, refused when either is not finite. (A negative start, -0 too, is refused
    /// when the log's span is known: [`crate::engine`] names it then.)
    pub fn new(start_s: f64, end_s: f64) -> Result<Self, RunError> {
        if !(start_s.is_finite() && end_s.is_finite()) {
            return Err(RunError::Outage {
                start_s,
                end_s,
                why: "expected a start and an end in seconds, e.g. 150:-5".into(),
            });
        }
        Ok(Self { start_s, end_s })
    }

    /// Why the window cannot be used before the log is read, if it cannot.
    pub(crate) fn negative_start(&self) -> Option<&'static str> {
        self.start_s.is_sign_negative().then_some(
            "the start cannot be negative: it counts seconds from the first stamp of the log; only the end may \
             count back from its end (e.g. 150:-5 ends 5 s before the end)",
        )
    }

    /// Parse `START:END` (the CLI's `--gnss-outage`).
    pub fn parse(text: &str) -> Result<Self, RunError> {
        let bad =
            || RunError::Usage(format!("--gnss-outage '{text}': expected START:END in seconds, e.g. 150:-5"));
        let (a, b) = text.split_once(':').ok_or_else(bad)?;
        let start: f64 = a.trim().parse().map_err(|_| bad())?;
        let end: f64 = b.trim().parse().map_err(|_| bad())?;
        Self::new(start, end).map_err(|e| match e {
            RunError::Usage(m) => {
                RunError::Usage(m.replacen(&format!("{start}:{end}"), &format!("'{text}'"), 1))
            }
            other => other,
        })
    }
}

/// Parse a time offset: seconds (GNSS time minus wheel time) or `auto`.
pub fn parse_time_offset(text: &str) -> Result<TimeOffset, RunError> {
    if text.trim() == "auto" {
        return Ok(TimeOffset::Auto);
    }
    match text.trim().parse::<f64>() {
        Ok(s) => time_offset_s(s),
        Err(_) => {
            Err(RunError::Usage(format!("--time-offset '{text}': expected seconds (e.g. -18.0) or auto")))
        }
    }
}

/// A time offset of `s` seconds.
pub fn time_offset_s(s: f64) -> Result<TimeOffset, RunError> {
    if s.is_finite() && s.abs() < 1e10 {
        Ok(TimeOffset::Fixed((s * 1e9).round() as i64))
    } else {
        Err(RunError::Usage(format!("--time-offset {s}: expected seconds (e.g. -18.0) or auto")))
    }
}

/// What a run reads.
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    /// A ROS 2 MCAP log.
    Log(PathBuf),
    /// A candump log and/or an NMEA file (at least one).
    TextLogs {
        /// The candump log (through the config's `[can]` DBC mapping).
        can: Option<PathBuf>,
        /// The NMEA 0183 file.
        nmea: Option<PathBuf>,
    },
    /// Measurements handed to [`crate::run_source`] (a Python drive); `name` names them in
    /// messages.
    Memory {
        /// The name in messages.
        name: String,
    },
}

impl Input {
    /// The input's name, for messages: the log, or the text logs.
    pub fn name(&self) -> String {
        match self {
            Self::Log(p) => p.display().to_string(),
            Self::TextLogs { can: Some(c), nmea: None } => c.display().to_string(),
            Self::TextLogs { can: None, nmea: Some(n) } => n.display().to_string(),
            Self::TextLogs { can: Some(c), nmea: Some(n) } => format!("{} + {}", c.display(), n.display()),
            Self::TextLogs { can: None, nmea: None } => String::new(),
            Self::Memory { name } => name.clone(),
        }
    }

    /// The files read, with the option that names each.
    pub fn files(&self) -> Vec<(&'static str, &Path)> {
        match self {
            Self::Log(p) => vec![("the log", p.as_path())],
            Self::TextLogs { can, nmea } => {
                let mut v: Vec<(&'static str, &Path)> = Vec::new();
                v.extend(can.as_deref().map(|p| ("--can", p)));
                v.extend(nmea.as_deref().map(|p| ("--nmea", p)));
                v
            }
            Self::Memory { .. } => Vec::new(),
        }
    }

    /// The MCAP log, when the input is one.
    pub fn log(&self) -> Option<&Path> {
        match self {
            Self::Log(p) => Some(p),
            _ => None,
        }
    }
}

/// Ground truth: the outage reference instead of GNSS.
#[derive(Clone, Debug, PartialEq)]
pub enum TruthInput {
    /// A truth CSV ([`wsnav_io::truth`]).
    File(PathBuf),
    /// Rows in stamp order (a Python drive's truth).
    Rows(std::sync::Arc<[TruthRow]>),
}

/// The calibrations a run starts from (warm starts).
#[derive(Clone, Debug, PartialEq, Default)]
pub enum WarmStart {
    /// The nominal values.
    #[default]
    None,
    /// `--calibration-in FILE`: FILE for one filter, `FILE.<filter>.json` for each of more.
    File(PathBuf),
    /// These, by filter (the fleet's per-vehicle chain, Python's dict); a filter without one
    /// starts cold. `from` names them in errors.
    Given {
        /// By filter.
        calibrations: Vec<(FilterKind, Calibration)>,
        /// Where they came from (`--calibration-dir DIR`, `calibration`).
        from: String,
    },
}

/// The files a run writes (each staged and renamed into place: see [`crate::output`]).
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Outputs {
    /// Estimates as CSV (`--csv`).
    pub csv: Option<PathBuf>,
    /// Estimates as Foxglove MCAP (`--out`).
    pub foxglove: Option<PathBuf>,
    /// Tyre events as JSON lines (`--events`).
    pub events: Option<PathBuf>,
    /// Each filter's calibration at the end (`--calibration-out`).
    pub calibration: Option<PathBuf>,
    /// Files a face writes itself (the CLI's report), checked with the others: (option, path).
    pub others: Vec<(String, PathBuf)>,
}

/// The calibration file of `kind` for `--calibration-in/--calibration-out FILE`: FILE itself
/// for one filter, else FILE.<filter>.json (FILE's `.json` replaced).
pub fn calibration_path(file: &Path, kind: FilterKind, kinds: &[FilterKind]) -> PathBuf {
    if kinds.len() == 1 {
        return file.to_path_buf();
    }
    let stem = if file.extension().is_some_and(|e| e == "json") {
        file.with_extension("")
    } else {
        file.to_path_buf()
    };
    let mut name = stem.into_os_string();
    name.push(format!(".{}.json", kind.name()));
    PathBuf::from(name)
}

/// What to run: every face builds one.
#[derive(Clone, Debug)]
#[allow(clippy::struct_excessive_bools, reason = "options of a run, one flag each")]
pub struct RunSpec {
    /// What is read.
    pub input: Input,
    /// The filters.
    pub filters: FilterChoice,
    /// Filter, topic and output configuration (see [`resolve_config`]).
    pub config: RunConfig,
    /// Where the configuration came from, and a file that was not used ([`resolve_config`]).
    pub config_source: ConfigNote,
    /// The software GNSS outage.
    pub outage: Option<OutageSpec>,
    /// Ground truth (the outage reference).
    pub truth: Option<TruthInput>,
    /// Keep series (estimates at the output rate, GNSS track, errors) for plots.
    pub collect_series: bool,
    /// The calibrations the filters start from.
    pub warm_start: WarmStart,
    /// Put the wheels on the GNSS clock: `None` keeps an MCAP log's one clock (the GNSS latency is
    /// estimated and reported at the end); a candump + NMEA pair is always aligned (`None` is
    /// `Auto` there).
    pub time_offset: Option<TimeOffset>,
    /// Smooth the log (fixed-interval): the estimates come at the end, smoothed, each with the
    /// forward one of its epoch.
    pub smooth: bool,
    /// Watch the rear radii for tyre events.
    pub tyre_events: bool,
    /// The scalar the filters compute in (`f32`: as on a single-precision FPU; not with `smooth`).
    pub scalar: wsnav_core::session::Scalar,
    /// The files written.
    pub outputs: Outputs,
    /// Read an MCAP log's chunks on a thread of their own (the default; the fleet and Dask read
    /// inline, one thread per log).
    pub prefetch: bool,
    /// Run the reader and each filter on a thread of its own (the default); `false`: all on the
    /// caller's thread, one batch through every filter in turn, so that a run is one core (the
    /// same results, bit for bit; Dask's tasks).
    pub threads: bool,
    /// Where the wheels, gyro and GNSS came from, when the input is a copy in memory of a log
    /// read through the config (the sweep): the configuration check's findings then name the
    /// config's keys, not a drive's arrays. `None`: from `input`.
    pub wiring: Option<crate::finding::Wiring>,
}

impl RunSpec {
    /// A spec with the defaults for `input` and `config`.
    pub fn new(input: Input, config: RunConfig) -> Self {
        Self {
            input,
            filters: FilterChoice::Default,
            config,
            config_source: ConfigNote::default(),
            outage: None,
            truth: None,
            collect_series: false,
            warm_start: WarmStart::None,
            time_offset: None,
            smooth: false,
            tyre_events: false,
            scalar: wsnav_core::session::Scalar::F64,
            outputs: Outputs::default(),
            prefetch: true,
            threads: true,
            wiring: None,
        }
    }

    /// The input's name for messages.
    pub fn input_name(&self) -> String {
        self.input.name()
    }

    /// Set the output rate (Hz), refused unless in (0, 10000].
    pub fn set_output_rate_hz(&mut self, hz: f64) -> Result<(), RunError> {
        if !(hz.is_finite() && hz > 0.0 && hz <= 10_000.0) {
            return Err(RunError::Usage(format!(
                "--output-rate {hz}: must be a positive number of Hz, at most 10000"
            )));
        }
        self.config.output_rate_hz = hz;
        Ok(())
    }
}

/// A configuration to use, as the user gave it.
#[derive(Clone, Debug)]
pub enum ConfigSource {
    /// A TOML file (`--config`, Python's `config="car.toml"`).
    File(PathBuf),
    /// Already parsed (a Python dict), named `name` in messages.
    Given {
        /// The configuration.
        config: Box<RunConfig>,
        /// Its name in messages (`config`).
        name: String,
    },
}

/// Where a run's configuration came from.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConfigNote {
    /// The file used (`--config`, or `<stem>.toml` beside the log), when one was.
    pub used: Option<PathBuf>,
    /// True when `used` is the file beside the log.
    pub beside: bool,
    /// A configuration that was not used because one that wins was given: the file beside the
    /// log when `--config` (or a keyword) was given and differs from it.
    pub unused: Option<PathBuf>,
    /// What was used instead of `unused` (`--config car.toml`, `config`).
    pub instead: Option<String>,
}

/// The file beside a log that configures it: `<stem>.toml`.
pub fn beside(log: &Path) -> Option<PathBuf> {
    let toml = log.with_extension("toml");
    (log.extension().is_some_and(|e| e != "toml") && toml.is_file()).then_some(toml)
}

/// The configuration of a run, by the one precedence rule: what the user gave explicitly
/// (`explicit`: `--config`, a keyword argument) beats what a file implies (the `<stem>.toml`
/// beside `log`), which beats the defaults. When the explicit one and the file beside differ,
/// the file beside is named in [`ConfigNote::unused`] (a warning of the run).
pub fn resolve_config(
    log: Option<&Path>,
    explicit: Option<&ConfigSource>,
) -> Result<(RunConfig, ConfigNote), RunError> {
    let beside = log.and_then(beside);
    let mut note = ConfigNote::default();
    let config = match explicit {
        Some(ConfigSource::File(p)) => {
            note.used = Some(p.clone());
            wsnav_io::config::load(p)?
        }
        Some(ConfigSource::Given { config, .. }) => (**config).clone(),
        None => match &beside {
            Some(b) => {
                note.used = Some(b.clone());
                note.beside = true;
                wsnav_io::config::load(b)?
            }
            None => RunConfig::default(),
        },
    };
    if let (Some(source), Some(b)) = (explicit, &beside) {
        let same_file =
            matches!(source, ConfigSource::File(p) if crate::output::resolve(p) == crate::output::resolve(b));
        // A file beside that does not even parse differs from the one used.
        let differs = !same_file && wsnav_io::config::load(b).map_or(true, |c| c != config);
        if same_file {
            note.beside = true;
        } else if differs {
            note.unused = Some(b.clone());
            note.instead = Some(match source {
                ConfigSource::File(p) => format!("--config {}", p.display()),
                ConfigSource::Given { name, .. } => name.clone(),
            });
        }
    }
    Ok((config, note))
}

/// One option of a run, as each face spells it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunOption {
    /// The [`RunSpec`] field (or output) it sets.
    pub spec: &'static str,
    /// The CLI's flag (`run --gnss-outage`).
    pub cli: &'static str,
    /// Python's keyword (`wsnav.run(gnss_outage_s=...)`, also `wsnav.dask.run_logs`).
    pub python: &'static str,
    /// The unit of its numbers (`s`, `Hz`), empty when it has none.
    pub unit: &'static str,
    /// Its default, as text (`default` for [`DEFAULT_FILTERS`]; `-` for none).
    pub default: &'static str,
}

/// The options every face takes, in one table: the CLI's flags and Python's keywords are
/// checked against it (a test), so that they share names, units and defaults.
pub const OPTIONS: [RunOption; 14] = [
    RunOption { spec: "filters", cli: "--filter", python: "filter", unit: "", default: "default" },
    RunOption { spec: "config", cli: "--config", python: "config", unit: "", default: "-" },
    RunOption { spec: "outage", cli: "--gnss-outage", python: "gnss_outage_s", unit: "s", default: "-" },
    RunOption {
        spec: "output_rate_hz",
        cli: "--output-rate",
        python: "output_rate_hz",
        unit: "Hz",
        default: "10",
    },
    RunOption { spec: "truth", cli: "--truth", python: "truth", unit: "", default: "-" },
    RunOption { spec: "warm_start", cli: "--calibration-in", python: "calibration", unit: "", default: "-" },
    RunOption { spec: "time_offset", cli: "--time-offset", python: "time_offset_s", unit: "s", default: "-" },
    RunOption { spec: "smooth", cli: "--smooth", python: "smooth", unit: "", default: "false" },
    RunOption { spec: "tyre_events", cli: "--events", python: "events", unit: "", default: "false" },
    RunOption { spec: "scalar", cli: "--scalar", python: "scalar", unit: "", default: "f64" },
    RunOption { spec: "outputs.csv", cli: "--csv", python: "csv", unit: "", default: "-" },
    RunOption {
        spec: "outputs.others (parquet)",
        cli: "--parquet",
        python: "parquet",
        unit: "",
        default: "-",
    },
    RunOption { spec: "collect_series (report)", cli: "--report", python: "report", unit: "", default: "-" },
    RunOption { spec: "sweep (report)", cli: "--sweep", python: "sweep_s", unit: "s", default: "-" },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_names() {
        assert_eq!(FilterChoice::parse("both").unwrap().kinds(false), BOTH.to_vec());
        assert_eq!(FilterChoice::parse("all").unwrap().kinds(false), FilterKind::ALL.to_vec());
        assert_eq!(
            FilterChoice::parse("gyro, wheelspeed,gyro").unwrap().kinds(true),
            vec![FilterKind::Gyro, FilterKind::Wheelspeed]
        );
        assert_eq!(FilterChoice::parse("").unwrap(), FilterChoice::Default);
        assert_eq!(FilterChoice::Default.kinds(true), DEFAULT_FILTERS.with_gyro.to_vec());
        assert_eq!(FilterChoice::Default.kinds(false), DEFAULT_FILTERS.without_gyro.to_vec());
        let e = FilterChoice::parse("kalman").unwrap_err().to_string();
        assert!(e.contains("unknown filter 'kalman'") && e.contains("both"), "{e}");
    }

    #[test]
    fn outage_windows() {
        assert_eq!(OutageSpec::parse("150:-5").unwrap(), OutageSpec { start_s: 150.0, end_s: -5.0 });
        for bad in ["-10:20", "-0:-5", "-0.5:30"] {
            assert!(OutageSpec::parse(bad).unwrap().negative_start().is_some(), "{bad}");
        }
        assert!(OutageSpec::parse("1").unwrap_err().to_string().contains("expected START:END"));
        assert!(OutageSpec::new(f64::NAN, 1.0).is_err());
    }

    #[test]
    fn explicit_config_beats_the_file_beside_which_is_named() {
        let d = std::env::temp_dir().join(format!("wsnav-spec-config-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let log = d.join("drive.mcap");
        std::fs::write(&log, b"").unwrap();
        std::fs::write(d.join("drive.toml"), "[vehicle]\ntrack_m = 1.5\n").unwrap();
        std::fs::write(d.join("car.toml"), "[vehicle]\ntrack_m = 1.7\n").unwrap();
        let (c, note) = resolve_config(Some(&log), None).unwrap();
        assert!((c.filter.vehicle.track_m - 1.5).abs() < 1e-12 && note.beside && note.unused.is_none());
        let explicit = ConfigSource::File(d.join("car.toml"));
        let (c, note) = resolve_config(Some(&log), Some(&explicit)).unwrap();
        assert!((c.filter.vehicle.track_m - 1.7).abs() < 1e-12);
        assert_eq!(note.unused, Some(d.join("drive.toml")));
        assert!(note.instead.unwrap().contains("car.toml"));
        // The same content: nothing to say.
        std::fs::write(d.join("car.toml"), "[vehicle]\ntrack_m = 1.5\n").unwrap();
        assert!(resolve_config(Some(&log), Some(&explicit)).unwrap().1.unused.is_none());
    }
}
