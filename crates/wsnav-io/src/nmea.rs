//! NMEA 0183 files: GNSS fixes and velocities stamped in UTC (ns since the Unix epoch).
//!
//! Sentences read (any talker: `GP`, `GN`, `GL`, `GA`, `GB`, `BD`, ...):
//! - `GGA`: time of day, position, fix quality (0 invalid, 6 estimated, 7 manual and 8
//!   simulated are no fix), HDOP, altitude above mean sea level plus the geoid separation
//!   (the height above the WGS-84 ellipsoid; MSL alone when the separation is empty).
//! - `RMC`: time of day, status (`V` is no fix), speed over ground (knots), course over ground
//!   (degrees true) and the date; its position is used only in an epoch without a `GGA`.
//! - `VTG`: course and speed (km/h, else knots) for an epoch without a valid `RMC` velocity;
//!   mode `N` is no fix.
//! - `GSA` (fix type 1 is no fix; its HDOP stands in for a missing `GGA` HDOP) and `GST` (the
//!   latitude and longitude error sigmas, metres) when present, for the fix's accuracy.
//!
//! Other sentences (`GSV`, `GLL`, `TXT`, proprietary `$P...`) are ignored. The sentences of one
//! epoch share its time of day; `VTG` and `GSA`, which carry no time, belong to the epoch of the
//! timed sentence before them. An epoch gives a [`GnssFix`] (sigmas from `GST`, else HDOP times
//! [`NmeaOptions::hdop_sigma_m`], else NaN: the configured default) and a [`GnssVelocity`]
//! (east = speed sin(course), north = speed cos(course); sigma NaN), both at its stamp.
//!
//! Time: the time of day of each epoch on the date of the nearest `RMC` before it (the first
//! one for epochs before any), counting midnight roll-overs: a time of day more than 12 h below
//! the previous epoch's is the next day, so a `GGA` at 00:00:00.2 right after 23:59:59.9 is
//! stamped on the new day even before the new day's `RMC` comes. A file without any `RMC` date
//! is stamped on 1970-01-01 (time of day only; the clock offset to the wheels absorbs it).
//!
//! Bad input: a sentence whose checksum does not match, a malformed field, a line that is not a
//! sentence, and no-fix sentences are counted and skipped ([`NmeaError`] in
//! [`Recording::skipped`]); a file with no sentence at all is an [`Error::Format`].

use std::io::BufRead;
use std::path::Path;
use std::sync::Arc;

use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped};

use crate::event::{Sensor, Skipped, SourceItem};
use crate::reason::DecodeError;
pub use crate::reason::NmeaError;
use crate::recording::{ChannelSpec, Recording};
use crate::{Error, Result};

const DAY_NS: i64 = 86_400_000_000_000;
const KNOT_MPS: f64 = 1852.0 / 3600.0;

/// Options of the NMEA reader.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NmeaOptions {
    /// The position sigma (m) at HDOP 1, for epochs without `GST` (the fix sigma is HDOP times
    /// this); the CLI passes `tuning.gnss_position_sigma_m`.
    pub hdop_sigma_m: f64,
}

impl Default for NmeaOptions {
    fn default() -> Self {
        Self { hdop_sigma_m: 1.0 }
    }
}

/// The NMEA checksum of a sentence body (the text between `$` and `*`).
pub fn checksum(body: &str) -> u8 {
    body.bytes().fold(0, |a, b| a ^ b)
}

/// A sentence with its checksum: `$` + body + `*HH`.
pub fn sentence(body: &str) -> String {
    format!("${body}*{:02X}", checksum(body))
}

/// Days from 1970-01-01 to a civil date (proleptic Gregorian; H. Hinnant's algorithm).
pub fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let m = i64::from(month);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(day) - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The civil date (year, month, day) of a day count since 1970-01-01 (proleptic Gregorian;
/// H. Hinnant's algorithm): [`days_from_civil`]'s inverse.
pub fn civil_from_days(days: i64) -> (i64, i64, i64) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// The civil date `YYYY-MM-DD` of a day count since 1970-01-01.
pub fn civil_date(days: i64) -> String {
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}-{m:02}-{d:02}")
}

/// GPS receivers whose week counter rolled over (10 bits: 1024 weeks) give dates 1024 weeks
/// early; dates before this day (2010-01-01) are taken as such and moved 1024 weeks on.
pub const ROLLOVER_BEFORE_DAYS: i64 = 14_610;
/// 1024 weeks in days.
pub const ROLLOVER_DAYS: i64 = 7168;

/// `hhmmss.sss` as ns since midnight.
fn time_of_day_ns(text: &str) -> Option<i64> {
    let (hms, frac) = text.split_once('.').unwrap_or((text, ""));
    if hms.len() != 6
        || !hms.bytes().all(|b| b.is_ascii_digit())
        || frac.len() > 9
        || !frac.bytes().all(|b| b.is_ascii_digit())
    {
        return None;
    }
    let n = |a: usize| i64::from((hms.as_bytes()[a] - b'0') * 10 + (hms.as_bytes()[a + 1] - b'0'));
    let (h, m, s) = (n(0), n(2), n(4));
    if h > 23 || m > 59 || s > 60 {
        return None;
    }
    let mut nanos: i64 = if frac.is_empty() { 0 } else { frac.parse().ok()? };
    for _ in frac.len()..9 {
        nanos *= 10;
    }
    Some(((h * 60 + m) * 60 + s) * 1_000_000_000 + nanos)
}

/// `ddmm.mmmm` (latitude, 2 degree digits) or `dddmm.mmmm` (longitude) with its hemisphere.
fn angle_deg(value: &str, hemisphere: &str, negative: char, positive: char, max_deg: f64) -> Option<f64> {
    let dot = value.find('.').unwrap_or(value.len());
    if dot < 3 || !value[..dot].bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let deg: f64 = value[..dot - 2].parse().ok()?;
    let min: f64 = value[dot - 2..].parse().ok()?;
    if !(0.0..60.0).contains(&min) {
        return None;
    }
    let a = deg + min / 60.0;
    if a > max_deg {
        return None;
    }
    match hemisphere.chars().next() {
        Some(c) if c == positive => Some(a),
        Some(c) if c == negative => Some(-a),
        _ => None,
    }
}

fn number(text: &str) -> Option<f64> {
    text.trim().parse::<f64>().ok().filter(|v| v.is_finite())
}

/// What one epoch (one time of day) gathered.
#[derive(Clone, Debug, Default)]
struct Epoch {
    tod_ns: i64,
    /// Days since 1970-01-01 from this epoch's `RMC`, and its line.
    date_days: Option<i64>,
    date_line: u64,
    /// Position (lat, lon, height), from `GGA`, and its line.
    gga: Option<(Geodetic, u64)>,
    /// Position from a valid `RMC` (no height), and its line.
    rmc_position: Option<(Geodetic, u64)>,
    hdop: Option<f64>,
    gsa_hdop: Option<f64>,
    /// (sigma east, sigma north) from `GST`.
    gst: Option<(f64, f64)>,
    /// (speed m/s, course deg or None), from `RMC`, and its line.
    rmc_velocity: Option<(f64, Option<f64>, u64)>,
    /// The same from `VTG`.
    vtg_velocity: Option<(f64, Option<f64>, u64)>,
    /// `GSA` said no fix (line).
    gsa_no_fix: Option<u64>,
}

struct Reader {
    /// Dates corrected for a GPS week rollover: (written, corrected) of the first.
    rollover: Option<(i64, i64)>,
    name: Arc<str>,
    epochs: Vec<Epoch>,
    skipped: Vec<Skipped>,
    sentences: u64,
    used: [bool; 4], // GGA, RMC, VTG (velocity), RMC (position)
}

impl Reader {
    fn skip(&mut self, sensor: Sensor, line: u64, reason: NmeaError) {
        self.skipped.push(Skipped {
            sensor,
            topic: Arc::clone(&self.name),
            index: line - 1,
            log_time_ns: 0,
            reason: DecodeError::Nmea(reason),
        });
    }

    /// The epoch a timed sentence at `tod_ns` belongs to.
    fn epoch_at(&mut self, tod_ns: i64) -> &mut Epoch {
        if self.epochs.last().is_none_or(|e| e.tod_ns != tod_ns) {
            self.epochs.push(Epoch { tod_ns, ..Epoch::default() });
        }
        self.epochs.last_mut().expect("pushed")
    }

    fn line(&mut self, text: &str, line: u64) {
        let text = text.trim();
        if text.is_empty() {
            return;
        }
        let Some(start) = text.find(['$', '!']) else {
            self.skip(Sensor::GnssFix, line, NmeaError::NotSentence { line });
            return;
        };
        let text = &text[start + 1..];
        let body = match text.rsplit_once('*') {
            Some((body, written)) => {
                let computed = checksum(body);
                if u8::from_str_radix(written.trim(), 16).ok() != Some(computed) || written.trim().len() != 2
                {
                    self.skip(
                        Sensor::GnssFix,
                        line,
                        NmeaError::Checksum { line, written: written.to_owned(), computed },
                    );
                    return;
                }
                body
            }
            None => text,
        };
        self.sentences += 1;
        let fields: Vec<&str> = body.split(',').collect();
        let tag = fields[0];
        // A talker (2 letters) and a sentence type (3): anything else (proprietary `P...`, a
        // non-ASCII byte where a letter belongs) is a sentence this reader does not take.
        let Some(kind) = tag.get(2..).filter(|_| tag.len() == 5 && tag.is_ascii() && !tag.starts_with('P'))
        else {
            return;
        };
        let malformed =
            |what: &str| NmeaError::Malformed { line, sentence: kind.to_owned(), what: what.to_owned() };
        let field = |i: usize| fields.get(i).copied().unwrap_or("");
        match kind {
            "GGA" => {
                if fields.len() < 10 {
                    return self.skip(
                        Sensor::GnssFix,
                        line,
                        malformed(&format!("{} fields, not 15", fields.len())),
                    );
                }
                let quality = field(6).trim();
                let q: u32 = match quality.parse() {
                    Ok(q) => q,
                    Err(_) if quality.is_empty() => 0,
                    Err(_) => {
                        return self.skip(
                            Sensor::GnssFix,
                            line,
                            malformed(&format!("fix quality '{quality}'")),
                        );
                    }
                };
                if matches!(q, 0 | 6 | 7 | 8) {
                    let what = match q {
                        0 => "quality 0, invalid",
                        6 => "quality 6, estimated (dead reckoning)",
                        7 => "quality 7, manual input",
                        _ => "quality 8, simulation",
                    };
                    return self.skip(
                        Sensor::GnssFix,
                        line,
                        NmeaError::NoFix { line, sentence: kind.into(), what: what.into() },
                    );
                }
                let Some(tod) = time_of_day_ns(field(1)) else {
                    return self.skip(Sensor::GnssFix, line, malformed(&format!("time '{}'", field(1))));
                };
                let (Some(lat), Some(lon)) = (
                    angle_deg(field(2), field(3), 'S', 'N', 90.0),
                    angle_deg(field(4), field(5), 'W', 'E', 180.0),
                ) else {
                    return self.skip(Sensor::GnssFix, line, malformed("latitude or longitude"));
                };
                let alt = number(field(9)).map_or(f64::NAN, |msl| msl + number(field(11)).unwrap_or(0.0));
                let hdop = number(field(8)).filter(|&h| h > 0.0);
                let e = self.epoch_at(tod);
                e.gga = Some((Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt }, line));
                e.hdop = hdop;
                self.used[0] = true;
            }
            "RMC" => {
                if fields.len() < 10 {
                    return self.skip(
                        Sensor::GnssVelocity,
                        line,
                        malformed(&format!("{} fields, not 12 or 13", fields.len())),
                    );
                }
                let Some(tod) = time_of_day_ns(field(1)) else {
                    if field(2) == "V" {
                        return self.skip(
                            Sensor::GnssVelocity,
                            line,
                            NmeaError::NoFix { line, sentence: kind.into(), what: "status V, void".into() },
                        );
                    }
                    return self.skip(Sensor::GnssVelocity, line, malformed(&format!("time '{}'", field(1))));
                };
                let date = field(9);
                let date_days = if date.is_empty() {
                    None
                } else if date.len() == 6 && date.bytes().all(|b| b.is_ascii_digit()) {
                    let n = |a: usize| {
                        u32::from((date.as_bytes()[a] - b'0') * 10 + (date.as_bytes()[a + 1] - b'0'))
                    };
                    let (d, m, y) = (n(0), n(2), n(4));
                    if !(1..=31).contains(&d) || !(1..=12).contains(&m) {
                        return self.skip(Sensor::GnssVelocity, line, malformed(&format!("date '{date}'")));
                    }
                    let year = if y < 80 { 2000 + i64::from(y) } else { 1900 + i64::from(y) };
                    Some(days_from_civil(year, m, d))
                } else {
                    return self.skip(Sensor::GnssVelocity, line, malformed(&format!("date '{date}'")));
                };
                let e = self.epoch_at(tod);
                if date_days.is_some() {
                    e.date_days = date_days;
                    e.date_line = line;
                }
                if field(2) != "A" || field(12).starts_with('N') {
                    return self.skip(
                        Sensor::GnssVelocity,
                        line,
                        NmeaError::NoFix {
                            line,
                            sentence: kind.into(),
                            what: format!("status {}", field(2)),
                        },
                    );
                }
                let Some(speed_kn) = number(field(7)) else {
                    return self.skip(
                        Sensor::GnssVelocity,
                        line,
                        malformed(&format!("speed '{}'", field(7))),
                    );
                };
                let course = number(field(8));
                let position = match (
                    angle_deg(field(3), field(4), 'S', 'N', 90.0),
                    angle_deg(field(5), field(6), 'W', 'E', 180.0),
                ) {
                    (Some(lat), Some(lon)) => Some(Geodetic { lat_deg: lat, lon_deg: lon, alt_m: f64::NAN }),
                    _ => None,
                };
                let e = self.epoch_at(tod);
                e.rmc_velocity = Some((speed_kn * KNOT_MPS, course, line));
                e.rmc_position = position.map(|p| (p, line));
                self.used[1] = true;
            }
            "VTG" => {
                if self.epochs.is_empty() {
                    return;
                }
                let mode = fields.get(9).copied().unwrap_or("");
                if mode.starts_with('N') {
                    return self.skip(
                        Sensor::GnssVelocity,
                        line,
                        NmeaError::NoFix { line, sentence: kind.into(), what: "mode N".into() },
                    );
                }
                let speed =
                    number(field(7)).map(|k| k / 3.6).or_else(|| number(field(5)).map(|k| k * KNOT_MPS));
                let Some(speed) = speed else {
                    if field(5).is_empty() && field(7).is_empty() {
                        return self.skip(
                            Sensor::GnssVelocity,
                            line,
                            NmeaError::NoFix { line, sentence: kind.into(), what: "no speed".into() },
                        );
                    }
                    return self.skip(Sensor::GnssVelocity, line, malformed("speed"));
                };
                let course = number(field(1));
                self.epochs.last_mut().expect("checked").vtg_velocity = Some((speed, course, line));
                self.used[2] = true;
            }
            "GSA" => {
                let Some(e) = self.epochs.last_mut() else { return };
                if field(2).trim() == "1" {
                    e.gsa_no_fix = Some(line);
                }
                e.gsa_hdop = number(field(16)).filter(|&h| h > 0.0);
            }
            "GST" => {
                let Some(tod) = time_of_day_ns(field(1)) else {
                    return self.skip(Sensor::GnssFix, line, malformed(&format!("time '{}'", field(1))));
                };
                if let (Some(lat_sd), Some(lon_sd)) = (number(field(6)), number(field(7))) {
                    self.epoch_at(tod).gst = Some((lon_sd, lat_sd));
                }
            }
            _ => {}
        }
    }
}

/// Read an NMEA file into fixes and velocities stamped in UTC (see the module docs).
pub fn read(path: &Path, options: &NmeaOptions) -> Result<Recording> {
    let file = std::fs::File::open(path).map_err(|source| Error::Io {
        file: path.to_path_buf(),
        action: "open",
        source,
    })?;
    let file_size = file.metadata().map_or(0, |m| m.len());
    let name: Arc<str> = Arc::from(
        path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned()),
    );
    let mut r = Reader {
        rollover: None,
        name,
        epochs: Vec::new(),
        skipped: Vec::new(),
        sentences: 0,
        used: [false; 4],
    };
    let mut reader = std::io::BufReader::new(file);
    let mut buf = Vec::new();
    let mut line = 0u64;
    loop {
        buf.clear();
        let n = reader.read_until(b'\n', &mut buf).map_err(|source| Error::Io {
            file: path.to_path_buf(),
            action: "read",
            source,
        })?;
        if n == 0 {
            break;
        }
        line += 1;
        r.line(&String::from_utf8_lossy(&buf), line);
    }
    finish(r, path, file_size, *options)
}

/// [`read`] of text already in memory (a service's message: whole epochs of sentences); `name`
/// names it in the skipped lines and errors.
pub fn read_text(text: &str, name: &str, options: &NmeaOptions) -> Result<Recording> {
    let mut r = Reader {
        rollover: None,
        name: Arc::from(name),
        epochs: Vec::new(),
        skipped: Vec::new(),
        sentences: 0,
        used: [false; 4],
    };
    for (i, l) in text.lines().enumerate() {
        r.line(l, i as u64 + 1);
    }
    finish(r, Path::new(name), text.len() as u64, *options)
}

fn finish(mut r: Reader, path: &Path, file_size: u64, options: NmeaOptions) -> Result<Recording> {
    if r.sentences == 0 {
        return Err(Error::Format {
            file: path.to_path_buf(),
            what: if r.skipped.is_empty() {
                "the file is empty".to_owned()
            } else {
                format!(
                    "no line is an NMEA sentence ({} lines; first: {})",
                    r.skipped.len(),
                    r.skipped[0].reason
                )
            },
        });
    }
    let items = epochs_to_items(&mut r, options);
    let rollover = r.rollover;
    let mut channels = Vec::new();
    let fix_topic = if r.used[0] { "GGA" } else { "RMC" };
    channels.push(ChannelSpec {
        sensor: Sensor::GnssFix,
        topic: format!("nmea/{fix_topic}"),
        schema_name: fix_topic.into(),
        schema_encoding: "nmea",
    });
    let vel_topic = match (r.used[1], r.used[2]) {
        (true, true) => "RMC+VTG",
        (false, true) => "VTG",
        _ => "RMC",
    };
    channels.push(ChannelSpec {
        sensor: Sensor::GnssVelocity,
        topic: format!("nmea/{vel_topic}"),
        schema_name: vel_topic.into(),
        schema_encoding: "nmea",
    });
    let mut skipped = r.skipped;
    skipped.sort_by_key(|s| s.index);
    let mut recording = Recording::new(path, file_size, "nmea0183", items, skipped, &channels);
    if let Some((written_days, corrected_days)) = rollover {
        recording.date_corrections.push(crate::event::DateCorrection {
            topic: r.name.to_string(),
            written_days,
            corrected_days,
        });
    }
    Ok(recording)
}

/// A date unlike those before and after it (which agree), relative to the day count `rel`
/// (midnight roll-overs), is a corrupt sentence: its `RMC` is dropped from its epoch (counted).
fn skip_lone_dates(r: &mut Reader, rel: &[i64]) {
    let dated: Vec<(usize, i64)> =
        r.epochs.iter().enumerate().filter_map(|(i, e)| e.date_days.map(|d| (i, d - rel[i]))).collect();
    let mut bad = Vec::new();
    for k in 0..dated.len() {
        let base = dated[k].1;
        let at = |j: Option<usize>| j.and_then(|j| dated.get(j)).map(|d| d.1);
        let (p1, p2, n1, n2) = (at(k.checked_sub(1)), at(k.checked_sub(2)), at(Some(k + 1)), at(Some(k + 2)));
        let around = match (p1, n1) {
            (Some(p), Some(n)) if p == n => Some(p),
            (None, Some(n)) if n2 == Some(n) => Some(n),
            (Some(p), None) if p2 == Some(p) => Some(p),
            _ => None,
        };
        if let Some(a) = around
            && a != base
        {
            bad.push((dated[k].0, base, a));
        }
    }
    for (i, base, around) in bad {
        let e = &mut r.epochs[i];
        let line = e.date_line;
        (e.date_days, e.rmc_velocity, e.rmc_position) = (None, None, None);
        r.skip(
            Sensor::GnssVelocity,
            line,
            NmeaError::BadDate { line, date_days: base + rel[i], around_days: around + rel[i] },
        );
    }
}

/// Dates before [`ROLLOVER_BEFORE_DAYS`] (2010) are a GPS week rollover: moved 1024 weeks on
/// (noted in `r.rollover` for the run to say).
fn correct_week_rollover(r: &mut Reader, rel: &[i64]) {
    let Some(first) = r.epochs.iter().zip(rel).find_map(|(e, d)| e.date_days.map(|x| x + d)) else { return };
    if first >= ROLLOVER_BEFORE_DAYS {
        return;
    }
    let mut shift = 0;
    while first + shift < ROLLOVER_BEFORE_DAYS {
        shift += ROLLOVER_DAYS;
    }
    for e in &mut r.epochs {
        if let Some(d) = e.date_days.as_mut() {
            *d += shift;
        }
    }
    r.rollover = Some((first, first + shift));
}

/// Stamp the epochs (dates and midnight roll-overs) and turn them into measurements.
fn epochs_to_items(r: &mut Reader, options: NmeaOptions) -> Vec<SourceItem> {
    // Days relative to the first epoch, counting roll-overs.
    let mut day = 0i64;
    let mut prev: Option<i64> = None;
    let mut rel: Vec<i64> = Vec::with_capacity(r.epochs.len());
    for e in &r.epochs {
        if let Some(p) = prev {
            if e.tod_ns < p - DAY_NS / 2 {
                day += 1;
            } else if e.tod_ns > p + DAY_NS / 2 {
                day -= 1;
            }
        }
        prev = Some(e.tod_ns);
        rel.push(day);
    }
    skip_lone_dates(r, &rel);
    correct_week_rollover(r, &rel);
    // The date: of the nearest RMC before, else of the first one; none: 1970-01-01.
    let first_base = r.epochs.iter().zip(&rel).find_map(|(e, d)| e.date_days.map(|x| x - d)).unwrap_or(0);
    let mut base = first_base;
    let mut items = Vec::new();
    let mut skips = Vec::new();
    for (e, d) in r.epochs.iter().zip(&rel) {
        if let Some(x) = e.date_days {
            base = x - d;
        }
        let stamp_ns = (base + d) * DAY_NS + e.tod_ns;
        let item = |m: Measurement, sensor| SourceItem {
            sensor,
            index: 0,
            log_time_ns: stamp_ns.max(0) as u64,
            measurement: Stamped { stamp_ns, value: m },
        };
        if let Some(line) = e.gsa_no_fix {
            skips.push((
                line,
                Sensor::GnssFix,
                NmeaError::NoFix { line, sentence: "GSA".into(), what: "fix type 1".into() },
            ));
            continue;
        }
        let position = e.gga.or(e.rmc_position);
        if let Some((position, _)) = position {
            let (sigma_east_m, sigma_north_m) = match (e.gst, e.hdop.or(e.gsa_hdop)) {
                (Some(s), _) => s,
                (None, Some(h)) => (h * options.hdop_sigma_m, h * options.hdop_sigma_m),
                (None, None) => (f64::NAN, f64::NAN),
            };
            items.push(item(
                Measurement::GnssFix(GnssFix { position, sigma_east_m, sigma_north_m }),
                Sensor::GnssFix,
            ));
        }
        if let Some((speed, course, line)) = e.rmc_velocity.or(e.vtg_velocity) {
            let v = match course {
                Some(c) => Some((speed * c.to_radians().sin(), speed * c.to_radians().cos())),
                // No course at a standstill: a zero velocity.
                None if speed < 0.05 => Some((0.0, 0.0)),
                None => None,
            };
            match v {
                Some((east_mps, north_mps)) => items.push(item(
                    Measurement::GnssVelocity(GnssVelocity { east_mps, north_mps, sigma_mps: f64::NAN }),
                    Sensor::GnssVelocity,
                )),
                None => skips.push((
                    line,
                    Sensor::GnssVelocity,
                    NmeaError::Malformed {
                        line,
                        sentence: "RMC/VTG".into(),
                        what: format!("speed {speed:.2} m/s without a course"),
                    },
                )),
            }
        }
    }
    for (line, sensor, reason) in skips {
        r.skip(sensor, line, reason);
    }
    items
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::*;

    fn write(name: &str, lines: &[String]) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("wsnav-nmea-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, lines.join("\r\n") + "\r\n").unwrap();
        p
    }

    fn gga(time: &str, quality: u32) -> String {
        sentence(&format!("GPGGA,{time},3743.25986,N,12228.33832,W,{quality},08,0.9,33.370,M,-29.9,M,,"))
    }

    fn rmc(time: &str, status: &str, date: &str) -> String {
        sentence(&format!("GPRMC,{time},{status},3743.25986,N,12228.33832,W,15.207,2.14,{date},,,A"))
    }

    #[test]
    fn checksums_and_dates() {
        assert_eq!(checksum("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"), 0x47);
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(2018, 8, 2), 17_745);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(
            time_of_day_ns("163448.299"),
            Some(((16 * 60 + 34) * 60 + 48) * 1_000_000_000 + 299_000_000)
        );
        assert_eq!(time_of_day_ns("240000"), None);
    }

    #[test]
    fn an_epoch_gives_a_fix_and_a_velocity_in_utc() {
        let p = write("epoch.nmea", &[rmc("163448.30", "A", "020818"), gga("163448.30", 1)]);
        let r = read(&p, &NmeaOptions { hdop_sigma_m: 2.0 }).unwrap();
        assert!(r.skipped.is_empty(), "{:?}", r.skipped);
        assert_eq!(r.items.len(), 2);
        let t = r.items[0].measurement.stamp_ns;
        assert_eq!(t, 1_533_227_688_300_000_000); // 2018-08-02T16:34:48.3Z
        let Measurement::GnssFix(f) = r.items[0].measurement.value else { panic!() };
        assert!((f.position.lat_deg - (37.0 + 43.259_86 / 60.0)).abs() < 1e-12);
        assert!((f.position.lon_deg + (122.0 + 28.338_32 / 60.0)).abs() < 1e-12);
        assert!((f.position.alt_m - (33.37 - 29.9)).abs() < 1e-9);
        assert!((f.sigma_east_m - 1.8).abs() < 1e-12);
        let Measurement::GnssVelocity(v) = r.items[1].measurement.value else { panic!() };
        assert!((v.east_mps.hypot(v.north_mps) - 15.207 * KNOT_MPS).abs() < 1e-9);
        assert!((v.east_mps.atan2(v.north_mps).to_degrees() - 2.14).abs() < 1e-9);
        assert_eq!(r.info.channel_of(Sensor::GnssFix).unwrap().topic, "nmea/GGA");
    }

    #[test]
    fn bad_sentences_are_counted_and_skipped() {
        let mut broken = gga("163448.40", 1);
        broken.replace_range(10..11, "9"); // checksum now wrong
        let p = write(
            "bad.nmea",
            &[
                rmc("163448.30", "A", "020818"),
                gga("163448.30", 1),
                broken,
                "garbage without a dollar".into(),
                gga("163448.50", 0),
                rmc("163448.50", "V", "020818"),
                sentence("GPGGA,163448.60,37x3.2,N,12228.33832,W,1,08,0.9,33.370,M,-29.9,M,,"),
                sentence("GPGSV,3,1,11,03,03,111,00,04,15,270,00,06,01,010,00,13,06,292,00"),
                gga("163448.70", 1),
                sentence("GPGSA,A,1,,,,,,,,,,,,,9.9,9.9,9.9"),
                gga("163448.80", 1),
                sentence("GPGST,163448.80,1.0,2.0,1.0,0.0,0.5,0.7,1.5"),
            ],
        );
        let r = read(&p, &NmeaOptions::default()).unwrap();
        let reasons: Vec<String> = r.skipped.iter().map(|s| s.reason.to_string()).collect();
        assert_eq!(reasons.len(), 6, "{reasons:#?}");
        assert!(reasons[0].starts_with("line 3: checksum"), "{reasons:?}");
        assert!(reasons[1].contains("line 4: not an NMEA sentence"));
        assert!(reasons[2].contains("line 5: GGA: no fix (quality 0, invalid)"));
        assert!(reasons[3].contains("line 6: RMC: no fix"));
        assert!(reasons[4].contains("line 7: GGA: latitude"));
        assert!(reasons[5].contains("line 10: GSA: no fix"));
        // Fixes at .30 and .80 (with GST sigmas); .70 is refused by its GSA.
        let fixes: Vec<&GnssFix> = r
            .items
            .iter()
            .filter_map(|i| match &i.measurement.value {
                Measurement::GnssFix(f) => Some(f),
                _ => None,
            })
            .collect();
        assert_eq!(fixes.len(), 2);
        assert_eq!((fixes[1].sigma_east_m, fixes[1].sigma_north_m), (0.7, 0.5));
        assert!(read(&write("empty.nmea", &[]), &NmeaOptions::default()).is_err());
        let e = read(&write("text.nmea", &["hello".into()]), &NmeaOptions::default()).unwrap_err();
        assert!(e.to_string().contains("no line is an NMEA sentence"), "{e}");
    }

    #[test]
    fn vtg_gives_the_velocity_of_an_epoch_without_an_rmc_one() {
        let vtg = |course: &str, knots: &str, kmh: &str, mode: &str| {
            sentence(&format!("GPVTG,{course},T,,M,{knots},N,{kmh},K,{mode}"))
        };
        let p = write(
            "vtg.nmea",
            &[
                vtg("90.0", "19.4", "36.0", "A"), // before any epoch: no time to belong to
                gga("163448.30", 1),
                vtg("90.0", "19.4", "36.0", "A"), // km/h preferred: 10 m/s east
                gga("163448.40", 1),
                vtg("0.0", "10.0", "", "D"), // knots only: north
                gga("163448.50", 1),
                vtg("45.0", "10.0", "18.5", "N"), // mode N: no fix
                gga("163448.60", 1),
                vtg("45.0", "", "", "A"), // no speed at all
                rmc("163448.70", "A", "020818"),
                gga("163448.70", 1),
                vtg("270.0", "5.0", "9.3", "A"), // an RMC velocity wins over the VTG
            ],
        );
        let r = read(&p, &NmeaOptions::default()).unwrap();
        let reasons: Vec<String> = r.skipped.iter().map(|s| s.reason.to_string()).collect();
        assert_eq!(reasons.len(), 2, "{reasons:#?}");
        assert!(reasons[0].contains("line 7: VTG: no fix (mode N)"), "{reasons:?}");
        assert!(reasons[1].contains("line 9: VTG: no fix (no speed)"), "{reasons:?}");
        let velocities: Vec<(i64, GnssVelocity)> = r
            .items
            .iter()
            .filter_map(|i| match i.measurement.value {
                Measurement::GnssVelocity(v) => Some((i.measurement.stamp_ns, v)),
                _ => None,
            })
            .collect();
        assert_eq!(velocities.len(), 3, "{velocities:?}");
        let day = days_from_civil(2018, 8, 2) * DAY_NS;
        let tod = |ms: i64| day + ((16 * 60 + 34) * 60 + 48) * 1_000_000_000 + ms * 1_000_000;
        let (t, v) = velocities[0];
        assert_eq!(t, tod(300));
        assert!((v.east_mps - 10.0).abs() < 1e-12 && v.north_mps.abs() < 1e-12, "{v:?}");
        let (t, v) = velocities[1];
        assert_eq!(t, tod(400));
        assert!(v.east_mps.abs() < 1e-12 && (v.north_mps - 10.0 * KNOT_MPS).abs() < 1e-12, "{v:?}");
        let (t, v) = velocities[2];
        assert_eq!(t, tod(700));
        assert!((v.east_mps.hypot(v.north_mps) - 15.207 * KNOT_MPS).abs() < 1e-9, "RMC's, not VTG's: {v:?}");
        assert_eq!(r.info.channel_of(Sensor::GnssVelocity).unwrap().topic, "nmea/RMC+VTG");
    }

    #[test]
    fn without_an_rmc_date_epochs_are_stamped_on_1970_01_01() {
        let p = write("nodate.nmea", &[gga("163448.30", 1), gga("163448.40", 1)]);
        let r = read(&p, &NmeaOptions::default()).unwrap();
        let stamps: Vec<i64> = r.items.iter().map(|i| i.measurement.stamp_ns).collect();
        let tod = ((16 * 60 + 34) * 60 + 48) * 1_000_000_000;
        assert_eq!(stamps, vec![tod + 300_000_000, tod + 400_000_000]);
    }

    #[test]
    fn midnight_rolls_the_day_over() {
        let p = write(
            "midnight.nmea",
            &[
                rmc("235959.80", "A", "311218"),
                gga("235959.80", 1),
                gga("235959.90", 1),
                gga("000000.00", 1), // the new day, before its RMC
                rmc("000000.10", "A", "010119"),
                gga("000000.10", 1),
            ],
        );
        let r = read(&p, &NmeaOptions::default()).unwrap();
        let fixes: Vec<i64> = r
            .items
            .iter()
            .filter(|i| matches!(i.measurement.value, Measurement::GnssFix(_)))
            .map(|i| i.measurement.stamp_ns)
            .collect();
        let midnight = days_from_civil(2019, 1, 1) * DAY_NS;
        assert_eq!(
            fixes,
            vec![midnight - 200_000_000, midnight - 100_000_000, midnight, midnight + 100_000_000]
        );
    }
}
