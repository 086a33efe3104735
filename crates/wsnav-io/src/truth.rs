//! Ground truth as CSV: written by `simulate --truth`, read by `run --truth` and Python's
//! `wsnav.read_truth`: the one parser of truth files.
//!
//! The file `simulate` writes starts with `# origin lat_deg=.. lon_deg=.. alt_m=..`, then the
//! header [`TRUTH_COLUMNS`]. The reader takes that and the common shapes of a truth file from
//! elsewhere, finding its columns by header name ([`TruthLayout`] says which it used):
//!
//! | what | columns (first found wins) | unit |
//! |---|---|---|
//! | time | `stamp_ns`, `t_ns`, `time_ns`, `timestamp_ns` | integer ns |
//! | | `t_unix`, `unix_s`, `time_s`, `t_s`, `stamp_s`, `timestamp_s` | seconds (Unix time, or the log's clock) |
//! | | `time`, `timestamp`, `stamp`, `t` | ns when the first value is an integer of 1e17 or more, seconds when below 1e11; else refused as ambiguous |
//! | | else `gps_week` + `gps_tow_s` (or `gps_tow`) | GPS week and time of week (s), taken to UTC (the leap seconds of the date) |
//! | position | `lat_deg` + `lon_deg`, `lat` + `lon`, `latitude` + `longitude` (`alt_m`, `alt`, `altitude`, `height_m` optional) | deg, m |
//! | | else `east_m` + `north_m`, `east` + `north` in the ENU frame of the `# origin` line, else of the origin the caller gives (the run's configured origin) | m |
//! | | else `ecef_x_m` + `ecef_y_m` + `ecef_z_m` (WGS-84 ECEF) | m |
//! | yaw (optional) | `yaw_rad`, `yaw`; `yaw_deg` | rad (deg), counter-clockwise from east |
//! | | else the course of `ecef_vx_mps` + `ecef_vy_mps` + `ecef_vz_mps` (ECEF velocity) above 1 m/s, which also gives the speed | rad |
//!
//! The last rows are the shape of comma2k19's post-processed pose (`global_pose`, as
//! `ground_truth_pose.csv` in tests/data/comma2k19): `--truth ground_truth_pose.csv` scores a
//! run of that segment against its own ground truth, in UTC like the estimates.
//!
//! Besides those, `speed_mps`, `yaw_rate_radps`, `distance_m`, `radius_left_m` and
//! `radius_right_m` are read when present. Empty fields are NaN (unknown); a time that is
//! empty or does not parse is an error naming the file and line. A file whose header lacks a
//! time or a position is [`crate::Error::Truth`] naming the file and what is missing, with the
//! columns it has.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use wsnav_core::geo::{EnuFrame, Geodetic};

use crate::Error;

/// The columns `simulate --truth` writes, in order.
pub const TRUTH_COLUMNS: [&str; 11] = [
    "stamp_ns",
    "lat_deg",
    "lon_deg",
    "east_m",
    "north_m",
    "yaw_rad",
    "speed_mps",
    "yaw_rate_radps",
    "distance_m",
    "radius_left_m",
    "radius_right_m",
];

/// One ground-truth sample of the rear-axle centre. Unknown values are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthRow {
    /// Time (ns), on the log's clock.
    pub stamp_ns: i64,
    /// Latitude (deg, WGS-84).
    pub lat_deg: f64,
    /// Longitude (deg).
    pub lon_deg: f64,
    /// Height above the ellipsoid (m); NaN when the file has none.
    pub alt_m: f64,
    /// East in the ENU frame of the file's origin (m), when the file has it.
    pub east_m: f64,
    /// North (m), when the file has it.
    pub north_m: f64,
    /// Yaw, counter-clockwise from east (rad).
    pub yaw_rad: f64,
    /// Speed (m/s).
    pub speed_mps: f64,
    /// Yaw rate (rad/s, positive turning left).
    pub yaw_rate_radps: f64,
    /// Distance driven since the start (m).
    pub distance_m: f64,
    /// True left rear radius (m).
    pub radius_left_m: f64,
    /// True right rear radius (m).
    pub radius_right_m: f64,
}

impl TruthRow {
    /// A row with every value unknown but the stamp.
    pub fn at(stamp_ns: i64) -> Self {
        Self {
            stamp_ns,
            lat_deg: f64::NAN,
            lon_deg: f64::NAN,
            alt_m: f64::NAN,
            east_m: f64::NAN,
            north_m: f64::NAN,
            yaw_rad: f64::NAN,
            speed_mps: f64::NAN,
            yaw_rate_radps: f64::NAN,
            distance_m: f64::NAN,
            radius_left_m: f64::NAN,
            radius_right_m: f64::NAN,
        }
    }

    /// The geodetic position (height NaN when unknown).
    pub fn position(&self) -> Geodetic {
        Geodetic { lat_deg: self.lat_deg, lon_deg: self.lon_deg, alt_m: self.alt_m }
    }
}

/// What is wrong with a truth file (see [`crate::Error::Truth`]).
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum TruthProblem {
    /// The file has no header row.
    NoHeader,
    /// No time column; `columns` is what the header has.
    NoTime {
        /// The header's columns.
        columns: Vec<String>,
    },
    /// No position columns (lat/lon or east/north).
    NoPosition {
        /// The header's columns.
        columns: Vec<String>,
    },
    /// East/north columns but no origin to place them.
    NoOrigin {
        /// The east column.
        east: String,
        /// The north column.
        north: String,
    },
    /// A time column whose unit cannot be told from its name or its first value.
    AmbiguousTime {
        /// The column.
        column: String,
        /// Its first value.
        value: String,
    },
    /// A field that does not parse.
    BadField {
        /// The line (1-based).
        line: usize,
        /// The column.
        column: String,
        /// The text.
        value: String,
    },
    /// A row stamped before the row above it (a truth file is in time order).
    Backwards {
        /// The line (1-based).
        line: usize,
        /// Its stamp (ns).
        stamp_ns: i64,
        /// The previous row's (ns).
        previous_ns: i64,
    },
    /// A row with fewer fields than the header names.
    ShortRow {
        /// The line (1-based).
        line: usize,
        /// Fields found.
        found: usize,
        /// Fields the header has.
        expected: usize,
    },
}

impl core::fmt::Display for TruthProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NoHeader => f.write_str("no header row (a truth CSV names its columns in its first row)"),
            Self::NoTime { columns } => write!(
                f,
                "no time column (stamp_ns, t_ns, time, timestamp, t_unix, ...); the header has: {}",
                columns.join(", ")
            ),
            Self::NoPosition { columns } => write!(
                f,
                "no position columns (lat_deg and lon_deg, or east_m and north_m); the header has: {}",
                columns.join(", ")
            ),
            Self::NoOrigin { east, north } => write!(
                f,
                "'{east}' and '{north}' are in an ENU frame, but the file has no '# origin lat_deg=.. lon_deg=..' line \
                 and no origin was configured ([origin] in the config)"
            ),
            Self::AmbiguousTime { column, value } => write!(
                f,
                "time column '{column}': cannot tell seconds from nanoseconds by its first value {value}; name it \
                 t_ns (integer ns) or t_unix (seconds)"
            ),
            Self::BadField { line, column, value } => {
                write!(f, "line {line}: column '{column}': cannot read {value:?} as a number")
            }
            Self::Backwards { line, stamp_ns, previous_ns } => write!(
                f,
                "line {line}: stamp {stamp_ns} ns is before the previous row's {previous_ns} ns (the rows must be in time order)"
            ),
            Self::ShortRow { line, found, expected } => {
                write!(f, "line {line}: {found} fields, the header has {expected}")
            }
        }
    }
}

/// How a time column is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeUnit {
    /// Integer nanoseconds.
    Nanoseconds,
    /// Seconds (a decimal number).
    Seconds,
    /// GPS week and time of week (two columns), to UTC.
    GpsWeekTow,
}

/// The GPS epoch (1980-01-06T00:00:00Z) in Unix seconds.
const GPS_EPOCH_UNIX_S: i64 = 315_964_800;

/// GPS minus UTC (the leap seconds since the GPS epoch) at a GPS time (s since the GPS epoch):
/// the IERS table from 1999 (13 s) on, 18 s since 2017-01-01.
fn gps_leap_seconds(gps_s: i64) -> i64 {
    // The GPS time (s since the GPS epoch) at which each step took effect, and GPS - UTC after it.
    const STEPS: [(i64, i64); 6] = [
        (820_108_813, 14),   // 2006-01-01
        (914_803_214, 15),   // 2009-01-01
        (1_025_136_015, 16), // 2012-07-01
        (1_119_744_016, 17), // 2015-07-01
        (1_167_264_017, 18), // 2017-01-01
        (i64::MAX, 18),
    ];
    STEPS.iter().rev().find(|(at, _)| gps_s >= *at).map_or(13, |(_, leap)| *leap)
}

/// Unix time (ns) of GPS `week` and time of week `tow_s`.
fn unix_ns_of_gps(week: f64, tow_s: f64) -> Option<i64> {
    if !(week.is_finite() && tow_s.is_finite() && week >= 0.0 && (0.0..=604_800.0).contains(&tow_s)) {
        return None;
    }
    let whole = tow_s.floor();
    let gps_s = (week as i64).checked_mul(604_800)?.checked_add(whole as i64)?;
    let unix_s = gps_s.checked_add(GPS_EPOCH_UNIX_S)?.checked_sub(gps_leap_seconds(gps_s))?;
    unix_s.checked_mul(1_000_000_000)?.checked_add(((tow_s - whole) * 1e9).round() as i64)
}

/// The columns a truth file was read from, for the message that says so.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthLayout {
    /// The time column and its unit.
    pub time: (String, TimeUnit),
    /// The position columns: `lat, lon[, alt]` or `east, north[, up]`.
    pub position: Vec<String>,
    /// The ENU origin of east/north columns (the `# origin` line or the caller's), when used.
    pub enu_origin: Option<Geodetic>,
    /// The yaw column, and true when it is in degrees.
    pub yaw: Option<(String, bool)>,
    /// The other columns read (speed, radii, ...).
    pub extras: Vec<String>,
}

impl core::fmt::Display for TruthLayout {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let unit = match self.time.1 {
            TimeUnit::Nanoseconds => "ns",
            TimeUnit::Seconds => "s",
            TimeUnit::GpsWeekTow => "GPS week and time of week, to UTC",
        };
        write!(f, "time '{}' ({unit}), position '{}'", self.time.0, self.position.join("', '"))?;
        if let Some(o) = self.enu_origin {
            write!(f, " (ENU at {}, {})", o.lat_deg, o.lon_deg)?;
        }
        match &self.yaw {
            Some((c, true)) => write!(f, ", yaw '{c}' (deg)"),
            Some((c, false)) => write!(f, ", yaw '{c}'"),
            None => f.write_str(", no yaw"),
        }
    }
}

/// Column indexes of a truth file.
#[derive(Clone, Debug)]
struct Columns {
    time: usize,
    unit: TimeUnit,
    /// The time of week's column, with [`TimeUnit::GpsWeekTow`] (`time` is the week's).
    tow: Option<usize>,
    /// ECEF velocity columns, which give the yaw and speed when no yaw column does.
    ecef_velocity: Option<[usize; 3]>,
    position: Position,
    yaw: Option<(usize, bool)>,
    /// speed, yaw rate, distance, radius left, radius right
    extras: [Option<usize>; 5],
    names: Vec<String>,
}

#[derive(Clone, Debug)]
enum Position {
    Geodetic { lat: usize, lon: usize, alt: Option<usize>, east_north: Option<(usize, usize)> },
    Enu { east: usize, north: usize, frame: EnuFrame },
    Ecef { x: usize, y: usize, z: usize },
}

/// Below this speed (m/s) an ECEF velocity gives no yaw.
const MIN_COURSE_SPEED_MPS: f64 = 1.0;

const NS_NAMES: [&str; 4] = ["stamp_ns", "t_ns", "time_ns", "timestamp_ns"];
const S_NAMES: [&str; 6] = ["t_unix", "unix_s", "time_s", "t_s", "stamp_s", "timestamp_s"];
const BARE_NAMES: [&str; 4] = ["time", "timestamp", "stamp", "t"];
const EXTRAS: [&str; 5] = ["speed_mps", "yaw_rate_radps", "distance_m", "radius_left_m", "radius_right_m"];

/// Streams a truth CSV (see the module docs), one [`TruthRow`] at a time.
pub struct TruthReader {
    file: PathBuf,
    lines: std::io::Lines<Box<dyn BufRead + Send>>,
    columns: Columns,
    line_no: usize,
    /// A first data row read while finding the time unit.
    pending: Option<String>,
    /// The stamp of the last row read.
    last_ns: Option<i64>,
    /// The `# origin` line's origin, if any.
    pub origin: Option<Geodetic>,
    /// Which columns are read.
    pub layout: TruthLayout,
}

impl core::fmt::Debug for TruthReader {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("TruthReader")
            .field("file", &self.file)
            .field("layout", &self.layout)
            .finish_non_exhaustive()
    }
}

fn parse_origin(comment: &str) -> Option<Geodetic> {
    let comment = comment.trim().strip_prefix("origin").unwrap_or(comment);
    let mut g = Geodetic { lat_deg: f64::NAN, lon_deg: f64::NAN, alt_m: 0.0 };
    for word in comment.split_whitespace() {
        let (k, v) = word.split_once('=')?;
        let v: f64 = v.parse().ok()?;
        match k {
            "lat_deg" => g.lat_deg = v,
            "lon_deg" => g.lon_deg = v,
            "alt_m" => g.alt_m = v,
            _ => {}
        }
    }
    (g.lat_deg.is_finite() && g.lon_deg.is_finite()).then_some(g)
}

/// Decimal seconds as integer nanoseconds, exactly for plain decimals (`1700000000.25`), through
/// f64 for exponent forms; `None` when it does not parse or does not fit.
fn seconds_to_ns(text: &str) -> Option<i64> {
    let (negative, digits) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text.strip_prefix('+').unwrap_or(text)),
    };
    let (whole, frac) = digits.split_once('.').unwrap_or((digits, ""));
    let plain = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    if !(plain(whole) && plain(frac)) || (whole.is_empty() && frac.is_empty()) {
        let s: f64 = text.parse().ok()?;
        return (s.is_finite() && s.abs() < 9.2e9).then(|| (s * 1e9).round() as i64);
    }
    let w: i64 = if whole.is_empty() { 0 } else { whole.parse().ok()? };
    let mut f: i64 = 0;
    for (i, b) in frac.bytes().chain(core::iter::repeat(b'0')).take(10).enumerate() {
        let d = i64::from(b - b'0');
        if i < 9 {
            f = f * 10 + d;
        } else if d >= 5 {
            f += 1; // round half up on the tenth digit
        }
    }
    let ns = w.checked_mul(1_000_000_000)?.checked_add(f)?;
    Some(if negative { -ns } else { ns })
}

fn find(names: &[String], candidates: &[&str]) -> Option<usize> {
    candidates.iter().find_map(|c| names.iter().position(|n| n.eq_ignore_ascii_case(c)))
}

impl TruthReader {
    /// Open `path` and read its header. `origin` places east/north columns when the file has no
    /// `# origin` line (the run's configured origin).
    pub fn open(path: &Path, origin: Option<Geodetic>) -> Result<Self, Error> {
        let f = File::open(path).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "open",
            source,
        })?;
        Self::from_reader(path, Box::new(BufReader::new(f)), origin)
    }

    /// Read truth CSV text from `reader`; `name` names it in errors.
    pub fn from_reader(
        name: &Path,
        reader: Box<dyn BufRead + Send>,
        origin: Option<Geodetic>,
    ) -> Result<Self, Error> {
        let bad = |problem: TruthProblem| Error::Truth { file: name.to_path_buf(), problem };
        let mut lines = reader.lines();
        let mut file_origin = None;
        let mut line_no = 0;
        let header = loop {
            line_no += 1;
            let Some(line) = lines.next() else {
                return Err(bad(TruthProblem::NoHeader));
            };
            let line =
                line.map_err(|source| Error::Io { file: name.to_path_buf(), action: "read", source })?;
            if let Some(comment) = line.strip_prefix('#') {
                file_origin = file_origin.or_else(|| parse_origin(comment));
                continue;
            }
            if line.trim().is_empty() {
                continue;
            }
            break line;
        };
        let names: Vec<String> =
            header.trim_start_matches('\u{feff}').split(',').map(|s| s.trim().to_owned()).collect();
        let mut pending = None;
        let week_tow = find(&names, &["gps_week"]).zip(find(&names, &["gps_tow_s", "gps_tow"]));
        let (time, unit) = if let Some(i) = find(&names, &NS_NAMES) {
            (i, TimeUnit::Nanoseconds)
        } else if let Some(i) = find(&names, &S_NAMES) {
            (i, TimeUnit::Seconds)
        } else if let Some((week, _)) = week_tow {
            (week, TimeUnit::GpsWeekTow)
        } else if let Some(i) = find(&names, &BARE_NAMES) {
            // The unit from the first value.
            let first = loop {
                line_no += 1;
                match lines.next() {
                    None => break None,
                    Some(Err(source)) => {
                        return Err(Error::Io { file: name.to_path_buf(), action: "read", source });
                    }
                    Some(Ok(l)) if l.trim().is_empty() || l.starts_with('#') => {}
                    Some(Ok(l)) => break Some(l),
                }
            };
            line_no -= usize::from(first.is_some());
            let unit = match &first {
                None => TimeUnit::Nanoseconds,
                Some(l) => {
                    let text = l.split(',').nth(i).unwrap_or("").trim().to_owned();
                    let value: f64 = text.parse().unwrap_or(f64::NAN);
                    let integer = !text.contains(['.', 'e', 'E']);
                    if integer && value.abs() >= 1e17 {
                        TimeUnit::Nanoseconds
                    } else if value.abs() < 1e11 {
                        TimeUnit::Seconds
                    } else {
                        return Err(bad(TruthProblem::AmbiguousTime {
                            column: names[i].clone(),
                            value: text,
                        }));
                    }
                }
            };
            pending = first;
            (i, unit)
        } else {
            return Err(bad(TruthProblem::NoTime { columns: names }));
        };
        let lat = find(&names, &["lat_deg", "lat", "latitude"]);
        let lon = find(&names, &["lon_deg", "lon", "lng", "longitude"]);
        let alt = find(&names, &["alt_m", "alt", "altitude", "height_m"]);
        let east = find(&names, &["east_m", "east"]);
        let north = find(&names, &["north_m", "north"]);
        let ecef = [find(&names, &["ecef_x_m"]), find(&names, &["ecef_y_m"]), find(&names, &["ecef_z_m"])];
        let ecef_velocity = match [
            find(&names, &["ecef_vx_mps"]),
            find(&names, &["ecef_vy_mps"]),
            find(&names, &["ecef_vz_mps"]),
        ] {
            [Some(x), Some(y), Some(z)] => Some([x, y, z]),
            _ => None,
        };
        let enu_origin = file_origin.or(origin);
        let (position, used, frame_origin) = match (lat, lon, east, north) {
            (None, _, None, _) | (_, None, _, None) | (None, _, _, None) | (_, None, None, _)
                if ecef.iter().all(Option::is_some) =>
            {
                let [x, y, z] = ecef.map(Option::unwrap_or_default);
                (Position::Ecef { x, y, z }, vec![names[x].clone(), names[y].clone(), names[z].clone()], None)
            }
            (Some(lat), Some(lon), ..) => {
                let mut used = vec![names[lat].clone(), names[lon].clone()];
                used.extend(alt.map(|a| names[a].clone()));
                let east_north = east.zip(north);
                (Position::Geodetic { lat, lon, alt, east_north }, used, None)
            }
            (_, _, Some(east), Some(north)) => {
                let Some(o) = enu_origin else {
                    return Err(bad(TruthProblem::NoOrigin {
                        east: names[east].clone(),
                        north: names[north].clone(),
                    }));
                };
                let used = vec![names[east].clone(), names[north].clone()];
                (Position::Enu { east, north, frame: EnuFrame::new(o) }, used, Some(o))
            }
            _ => return Err(bad(TruthProblem::NoPosition { columns: names })),
        };
        let yaw = find(&names, &["yaw_rad", "yaw"])
            .map(|i| (i, false))
            .or_else(|| find(&names, &["yaw_deg"]).map(|i| (i, true)));
        let ecef_velocity = ecef_velocity.filter(|_| yaw.is_none());
        let extras = EXTRAS.map(|e| find(&names, &[e]));
        let tow = week_tow.filter(|_| unit == TimeUnit::GpsWeekTow).map(|(_, tow)| tow);
        let time_name = match tow {
            Some(tow) => format!("{}' + '{}", names[time], names[tow]),
            None => names[time].clone(),
        };
        let layout = TruthLayout {
            time: (time_name, unit),
            position: used,
            enu_origin: frame_origin,
            yaw: yaw.map(|(i, deg)| (names[i].clone(), deg)).or_else(|| {
                ecef_velocity
                    .map(|v| (format!("course of {}", v.map(|i| names[i].as_str()).join(", ")), false))
            }),
            extras: extras.iter().flatten().map(|&i| names[i].clone()).collect(),
        };
        Ok(Self {
            file: name.to_path_buf(),
            lines,
            columns: Columns { time, unit, tow, ecef_velocity, position, yaw, extras, names },
            line_no,
            pending,
            last_ns: None,
            origin: file_origin,
            layout,
        })
    }

    /// Read every row.
    pub fn read_all(mut self) -> Result<(TruthLayout, Option<Geodetic>, Vec<TruthRow>), Error> {
        let mut rows = Vec::new();
        for row in self.by_ref() {
            rows.push(row?);
        }
        Ok((self.layout, self.origin, rows))
    }

    fn row(&self, line: &str) -> Result<TruthRow, TruthProblem> {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let c = &self.columns;
        if fields.len() < c.names.len() {
            return Err(TruthProblem::ShortRow {
                line: self.line_no,
                found: fields.len(),
                expected: c.names.len(),
            });
        }
        let bad = |i: usize| TruthProblem::BadField {
            line: self.line_no,
            column: c.names[i].clone(),
            value: fields[i].to_owned(),
        };
        let num = |i: usize| -> Result<f64, TruthProblem> {
            let s = fields[i];
            if s.is_empty() {
                return Ok(f64::NAN);
            }
            s.parse::<f64>().map_err(|_| bad(i))
        };
        let stamp_ns = match c.unit {
            TimeUnit::Nanoseconds => fields[c.time].parse::<i64>().map_err(|_| bad(c.time))?,
            TimeUnit::Seconds => seconds_to_ns(fields[c.time]).ok_or_else(|| bad(c.time))?,
            TimeUnit::GpsWeekTow => {
                let tow = c.tow.unwrap_or(c.time);
                unix_ns_of_gps(num(c.time)?, num(tow)?).ok_or_else(|| bad(tow))?
            }
        };
        let mut row = TruthRow::at(stamp_ns);
        match &c.position {
            Position::Geodetic { lat, lon, alt, east_north } => {
                row.lat_deg = num(*lat)?;
                row.lon_deg = num(*lon)?;
                if let Some(a) = alt {
                    row.alt_m = num(*a)?;
                }
                if let Some((e, n)) = east_north {
                    row.east_m = num(*e)?;
                    row.north_m = num(*n)?;
                }
            }
            Position::Enu { east, north, frame } => {
                row.east_m = num(*east)?;
                row.north_m = num(*north)?;
                let g = frame.geodetic_from_east_north(row.east_m, row.north_m);
                row.lat_deg = g.lat_deg;
                row.lon_deg = g.lon_deg;
            }
            Position::Ecef { x, y, z } => {
                let ecef = nalgebra::Vector3::new(num(*x)?, num(*y)?, num(*z)?);
                let g = wsnav_core::geo::geodetic_from_ecef(&ecef);
                (row.lat_deg, row.lon_deg, row.alt_m) = (g.lat_deg, g.lon_deg, g.alt_m);
            }
        }
        if let Some([vx, vy, vz]) = c.ecef_velocity {
            // The course over ground in the local ENU of the point, and the horizontal speed.
            let v = nalgebra::Vector3::new(num(vx)?, num(vy)?, num(vz)?);
            let here = Geodetic { lat_deg: row.lat_deg, lon_deg: row.lon_deg, alt_m: 0.0 };
            if here.is_valid() {
                let enu = EnuFrame::new(here).enu_from_ecef_vector(&v);
                let speed = enu.x.hypot(enu.y);
                row.speed_mps = speed;
                if speed >= MIN_COURSE_SPEED_MPS {
                    row.yaw_rad = enu.y.atan2(enu.x);
                }
            }
        }
        if let Some((i, deg)) = c.yaw {
            let y = num(i)?;
            row.yaw_rad = if deg { y.to_radians() } else { y };
        }
        let extra = |k: usize| c.extras[k].map_or(Ok(f64::NAN), num);
        if c.extras[0].is_some() || c.ecef_velocity.is_none() {
            row.speed_mps = extra(0)?;
        }
        row.yaw_rate_radps = extra(1)?;
        row.distance_m = extra(2)?;
        row.radius_left_m = extra(3)?;
        row.radius_right_m = extra(4)?;
        Ok(row)
    }
}

impl Iterator for TruthReader {
    type Item = Result<TruthRow, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let line = if let Some(l) = self.pending.take() {
                self.line_no += 1;
                l
            } else {
                self.line_no += 1;
                match self.lines.next()? {
                    Ok(l) => l,
                    Err(source) => {
                        return Some(Err(Error::Io { file: self.file.clone(), action: "read", source }));
                    }
                }
            };
            if line.trim().is_empty() || line.starts_with('#') {
                continue;
            }
            let row = self.row(&line).and_then(|r| match self.last_ns {
                Some(previous_ns) if r.stamp_ns < previous_ns => {
                    Err(TruthProblem::Backwards { line: self.line_no, stamp_ns: r.stamp_ns, previous_ns })
                }
                _ => Ok(r),
            });
            if let Ok(r) = &row {
                self.last_ns = Some(r.stamp_ns);
            }
            return Some(row.map_err(|problem| Error::Truth { file: self.file.clone(), problem }));
        }
    }
}

/// Writes ground truth as [`TRUTH_COLUMNS`] (what `simulate --truth` writes).
#[derive(Debug)]
pub struct TruthCsv<W: Write = File> {
    file: PathBuf,
    out: BufWriter<W>,
    line: String,
}

fn num_field(out: &mut String, v: f64) {
    out.push(',');
    if v.is_finite() {
        out.push_str(zmij::Buffer::new().format_finite(v));
    }
}

impl<W: Write> TruthCsv<W> {
    /// Write into `out` (named `file` in errors); `origin` is the ENU origin of the east/north
    /// columns.
    pub fn new(file: &Path, out: W, origin: Geodetic) -> Result<Self, Error> {
        let mut out = BufWriter::with_capacity(1 << 16, out);
        let head = crate::csv::origin_line(Some(origin)) + &TRUTH_COLUMNS.join(",") + "\n";
        out.write_all(head.as_bytes()).map_err(crate::csv::write_err(file))?;
        Ok(Self { file: file.to_path_buf(), out, line: String::with_capacity(256) })
    }

    /// Write one row (its `alt_m` is not a column).
    pub fn write(&mut self, t: &TruthRow) -> Result<(), Error> {
        let mut line = core::mem::take(&mut self.line);
        line.clear();
        let _ = write!(line, "{}", t.stamp_ns);
        for v in [
            t.lat_deg,
            t.lon_deg,
            t.east_m,
            t.north_m,
            t.yaw_rad,
            t.speed_mps,
            t.yaw_rate_radps,
            t.distance_m,
            t.radius_left_m,
            t.radius_right_m,
        ] {
            num_field(&mut line, v);
        }
        line.push('\n');
        let r = self.out.write_all(line.as_bytes()).map_err(crate::csv::write_err(&self.file));
        self.line = line;
        r
    }

    /// Flush; the writer back.
    pub fn finish(self) -> Result<W, Error> {
        let file = self.file;
        self.out.into_inner().map_err(|e| Error::Io { file, action: "write", source: e.into_error() })
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn read(text: &str, origin: Option<Geodetic>) -> Result<(TruthLayout, Vec<TruthRow>), Error> {
        let r = TruthReader::from_reader(
            Path::new("t.csv"),
            Box::new(std::io::Cursor::new(text.as_bytes().to_vec())),
            origin,
        )?;
        let (layout, _, rows) = r.read_all()?;
        Ok((layout, rows))
    }

    #[test]
    fn the_simulators_file_reads_back() {
        let origin = Geodetic { lat_deg: 37.0, lon_deg: -122.0, alt_m: 10.0 };
        let mut w = TruthCsv::new(Path::new("t.csv"), Vec::new(), origin).unwrap();
        let mut row = TruthRow::at(1_700_000_000_000_000_000);
        (row.lat_deg, row.lon_deg, row.east_m, row.north_m, row.yaw_rad) = (37.0001, -122.0, 0.0, 11.1, 0.5);
        row.radius_left_m = 0.315;
        w.write(&row).unwrap();
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        assert!(text.starts_with("# origin lat_deg=37 lon_deg=-122 alt_m=10\nstamp_ns,lat_deg"), "{text}");
        let (layout, rows) = read(&text, None).unwrap();
        assert_eq!(layout.time, ("stamp_ns".to_owned(), TimeUnit::Nanoseconds));
        assert_eq!(layout.position, ["lat_deg", "lon_deg"]);
        assert_eq!(rows.len(), 1);
        assert_eq!(rows[0].stamp_ns, row.stamp_ns);
        assert_eq!((rows[0].lat_deg, rows[0].yaw_rad, rows[0].radius_left_m), (37.0001, 0.5, 0.315));
        assert!(rows[0].alt_m.is_nan() && rows[0].speed_mps.is_nan());
    }

    #[test]
    fn unix_seconds_degrees_and_other_names() {
        let (layout, rows) =
            read("t_unix,lat,lon,alt,yaw_deg\n1700000000.25,37.5,-122.25,4,90\n", None).unwrap();
        assert_eq!(layout.time.1, TimeUnit::Seconds);
        assert_eq!(
            layout.to_string(),
            "time 't_unix' (s), position 'lat', 'lon', 'alt', yaw 'yaw_deg' (deg)"
        );
        assert_eq!(rows[0].stamp_ns, 1_700_000_000_250_000_000);
        assert_eq!((rows[0].lat_deg, rows[0].alt_m), (37.5, 4.0));
        assert!((rows[0].yaw_rad - core::f64::consts::FRAC_PI_2).abs() < 1e-15);
        // A bare `time` column: seconds or nanoseconds by its first value.
        let (l, r) = read("time,latitude,longitude\n1700000000.5,1,2\n1700000001.5,1,2\n", None).unwrap();
        assert_eq!((l.time.1, r.len(), r[1].stamp_ns), (TimeUnit::Seconds, 2, 1_700_000_001_500_000_000));
        let (l, r) = read("timestamp,lat_deg,lon_deg\n1700000000000000000,1,2\n", None).unwrap();
        assert_eq!((l.time.1, r[0].stamp_ns), (TimeUnit::Nanoseconds, 1_700_000_000_000_000_000));
        let e = read("time,lat,lon\n1700000000000,1,2\n", None).unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("cannot tell seconds from nanoseconds"), "{e}");
    }

    #[test]
    fn ecef_and_gps_time_are_comma2k19s_pose() {
        // The first row of tests/data/comma2k19/ground_truth_pose.csv (GPS week 2012, 2018-08-02).
        let text = "t_boot_s,gps_week,gps_tow_s,ecef_x_m,ecef_y_m,ecef_z_m,ecef_vx_mps,ecef_vy_mps,ecef_vz_mps,q_w\n\
                    46408.547498,2012,404106.397000,-2712087.5168,-4261670.0560,3881014.4539,2.90472,4.01603,6.20556,0.2\n";
        let (layout, rows) = read(text, None).unwrap();
        assert_eq!(layout.time.1, TimeUnit::GpsWeekTow);
        assert!(
            layout.to_string().starts_with(
                "time 'gps_week' + 'gps_tow_s' (GPS week and time of week, to UTC), position 'ecef_x_m'"
            ),
            "{layout}"
        );
        // GPS epoch + 2012 weeks + TOW - 18 leap seconds.
        assert_eq!(
            rows[0].stamp_ns,
            (315_964_800 + 2012 * 604_800 + 404_106 - 18) * 1_000_000_000 + 397_000_000
        );
        let r = rows[0];
        let back = wsnav_core::geo::ecef_from_geodetic(&r.position());
        assert!(
            (back - nalgebra::Vector3::new(-2_712_087.516_8, -4_261_670.056_0, 3_881_014.453_9)).norm()
                < 1e-3,
            "{r:?}"
        );
        // The course of the ECEF velocity in the local ENU (north-north-west on the I-280 ramp).
        let v = EnuFrame::new(Geodetic { alt_m: 0.0, ..r.position() })
            .enu_from_ecef_vector(&nalgebra::Vector3::new(2.90472, 4.01603, 6.20556));
        assert!((r.yaw_rad - v.y.atan2(v.x)).abs() < 1e-12 && (r.speed_mps - v.x.hypot(v.y)).abs() < 1e-12);
        assert!(r.speed_mps > 7.0 && r.yaw_rad > 1.5, "{r:?}");
        // Leap seconds by date, and a time of week out of range is an error naming the column.
        assert_eq!(gps_leap_seconds(0), 13);
        assert_eq!(gps_leap_seconds(1_167_264_016), 17);
        assert_eq!(gps_leap_seconds(1_167_264_017), 18);
        let e = read("gps_week,gps_tow_s,ecef_x_m,ecef_y_m,ecef_z_m\n2012,700000,1,2,3\n", None).unwrap_err();
        assert!(e.to_string().contains("gps_tow_s"), "{e}");
    }

    #[test]
    fn east_north_need_an_origin() {
        let text = "stamp_ns,east_m,north_m\n0,100,0\n";
        let e = read(text, None).unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("'east_m' and 'north_m'") && e.contains("origin"), "{e}");
        let o = Geodetic { lat_deg: 45.0, lon_deg: 7.0, alt_m: 0.0 };
        let (layout, rows) = read(text, Some(o)).unwrap();
        assert_eq!(layout.enu_origin, Some(o));
        let back = EnuFrame::new(o).enu_from_geodetic(&Geodetic { alt_m: 0.0, ..rows[0].position() });
        assert!((back.x - 100.0).abs() < 1e-3 && back.y.abs() < 1e-3, "{back}");
        assert!(rows[0].alt_m.is_nan() && rows[0].yaw_rad.is_nan());
        // The file's own origin line wins over the caller's.
        let (layout, _) = read(&format!("# origin lat_deg=1 lon_deg=2 alt_m=3\n{text}"), Some(o)).unwrap();
        assert_eq!(layout.enu_origin.map(|g| g.lat_deg), Some(1.0));
    }

    #[test]
    fn what_is_missing_is_named() {
        let e = read("", None).unwrap_err().to_string();
        assert!(e.contains("no header row"), "{e}");
        let e = read("lat_deg,lon_deg\n1,2\n", None).unwrap_err().to_string();
        assert!(e.contains("no time column") && e.contains("the header has: lat_deg, lon_deg"), "{e}");
        let e = read("stamp_ns,yaw_rad\n1,2\n", None).unwrap_err().to_string();
        assert!(e.contains("no position columns") && e.contains("stamp_ns, yaw_rad"), "{e}");
        let e = read("stamp_ns,lat_deg,lon_deg\n1,2\n", None).unwrap_err().to_string();
        assert!(e.contains("line 2: 2 fields, the header has 3"), "{e}");
        let e = read("stamp_ns,lat_deg,lon_deg\n5,2,3\n4,2,3\n", None).unwrap_err().to_string();
        assert!(e.contains("line 3: stamp 4 ns is before the previous row's 5 ns"), "{e}");
        let e = read("stamp_ns,lat_deg,lon_deg\n1.5,2,3\n", None).unwrap_err().to_string();
        assert!(e.contains("line 2") && e.contains("'stamp_ns'") && e.contains("\"1.5\""), "{e}");
    }
}
