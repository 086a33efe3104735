//! Text logs as one source, the sibling of [`crate::source::open`]: a candump log and/or an
//! NMEA file, read ([`crate::candump`], [`crate::nmea`]), aligned in time (the clock offset
//! estimated by [`crate::clock::estimate_offset`], or given) and merged into one
//! [`RecordingSource`] on the GNSS clock.

use std::path::{Path, PathBuf};

use crate::can::CanDecoder;
use crate::clock::{self, OffsetOptions};
use crate::recording::{Alignment, RecordingSource, TimeOffset};
use crate::source::TopicConfig;
use crate::{Error, Result};

/// Open text logs as one source on the GNSS clock: a candump log (through `config.can`) and/or
/// an NMEA file.
///
/// With both, the candump stamps are moved onto the NMEA clock (UTC) by `offset`: given, or
/// estimated ([`clock::estimate_offset`], whose errors, a log too short or too steady to align,
/// are [`Error::Unaligned`] naming both files). With one, its own clock is kept and no alignment is
/// returned.
pub fn open_text_logs(
    can: Option<&Path>,
    nmea: Option<&Path>,
    config: &TopicConfig,
    offset: TimeOffset,
    nominal_radius_m: f64,
    gnss_sigma_m: f64,
) -> Result<(RecordingSource, Option<Alignment>)> {
    let can_rec = match can {
        Some(p) => {
            let Some(c) = &config.can else {
                return Err(Error::Format {
                    file: p.to_path_buf(),
                    what: "a candump log needs a [can] table in the config (dbc, rear_left, rear_right)"
                        .into(),
                });
            };
            let decoder = CanDecoder::new(c)?;
            Some(crate::candump::read(p, &decoder, c.bus.as_deref())?)
        }
        None => None,
    };
    let nmea_rec = match nmea {
        Some(p) => Some(crate::nmea::read(p, &crate::nmea::NmeaOptions { hdop_sigma_m: gnss_sigma_m })?),
        None => None,
    };
    match (can_rec, nmea_rec) {
        (Some(mut c), Some(n)) => {
            let estimate = clock::estimate_offset(
                &c.speed_series(nominal_radius_m),
                &n.speed_series(nominal_radius_m),
                &OffsetOptions::two_clocks(),
            );
            let jumps: Vec<String> = c
                .clock_jumps
                .iter()
                .map(|j| format!("line {} ({:.1} s back)", j.line, j.back_ns as f64 * 1e-9))
                .collect();
            let (offset_ns, estimate, given) = match (offset, estimate) {
                (TimeOffset::Fixed(ns), e) => (ns, e.ok(), true),
                (TimeOffset::Auto, Ok(e)) => (e.offset_ns, Some(e), false),
                (TimeOffset::Auto, Err(e)) => {
                    let advice = if jumps.is_empty() {
                        "give the offset with --time-offset SECONDS (GNSS time minus candump time)".to_owned()
                    } else {
                        // One offset cannot put two clocks on the GNSS's.
                        format!(
                            "{}'s own clock jumps back at {} (a device reboot?): split it there and run each part",
                            c.info.file.display(),
                            jumps.join(", ")
                        )
                    };
                    return Err(Error::Unaligned {
                        file: n.info.file.clone(),
                        what: format!(
                            "cannot put {} on this file's clock: {e}; {advice}",
                            c.info.file.display()
                        ),
                    });
                }
            };
            c.shift(offset_ns);
            let span = |r: &crate::recording::Recording| {
                Some((r.items.first()?.measurement.stamp_ns, r.items.last()?.measurement.stamp_ns))
            };
            if given
                && let (Some((a0, a1)), Some((b0, b1))) = (span(&c), span(&n))
                && (a1 <= b0 || b1 <= a0)
            {
                let s = |ns: i64| ns as f64 * 1e-9;
                return Err(Error::Unaligned {
                    file: n.info.file.clone(),
                    what: format!(
                        "--time-offset {:.3} puts {} at {:.1} .. {:.1} s on the GNSS clock, and this file spans {:.1} .. \
                         {:.1} s: the streams do not overlap{}",
                        s(offset_ns),
                        c.info.file.display(),
                        s(a0),
                        s(a1),
                        s(b0),
                        s(b1),
                        estimate
                            .map(|e| format!("; the speeds say {:.3} s", e.offset_s()))
                            .unwrap_or_default()
                    ),
                });
            }
            Ok((c.merge(n).into_source(), Some(Alignment { offset_ns, estimate, given })))
        }
        (Some(c), None) => Ok((c.into_source(), None)),
        (None, Some(n)) => Ok((n.into_source(), None)),
        (None, None) => Err(Error::Format { file: PathBuf::new(), what: "no log given".into() }),
    }
}
