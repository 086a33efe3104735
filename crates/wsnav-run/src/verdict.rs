//! Which filter to trust on this car, in one sentence backed by its numbers: written once, for
//! every place results are shown (the sweep, the report, `demo`, the fleet summary, Python).
//!
//! The filters are ranked by one error figure that the caller names (for example "P80 of the
//! error at the outage's end, % of distance, against the withheld GNSS fixes"): the lowest wins,
//! but the fused filter (the one estimate from every sensor) is kept unless another filter beats
//! it by more than [`CLEAR_MARGIN`], so that noise between two nearly equal figures does not
//! send a user to the paper's filters and back from one log to the next. A figure that is
//! missing (NaN: no outage seen, a filter that gave nothing) ranks last and is said.

use core::fmt;

use wsnav_core::session::FilterKind;

/// Another filter replaces the fused one only when its figure is lower by more than this
/// fraction (10 %: figures from a few outages of one log differ by that from seed to seed).
pub const CLEAR_MARGIN: f64 = 0.10;

/// One filter's figure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Score {
    /// The filter.
    pub kind: FilterKind,
    /// Its figure (lower is better; NaN when it has none).
    pub value: f64,
}

/// The verdict: the filter to use and the numbers it rests on.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The filter to use.
    pub kind: FilterKind,
    /// Every filter's figure, best first (missing ones last).
    pub ranked: Vec<Score>,
    /// What the figure is ("P80 of the error at the outage's end, % of distance").
    pub figure: String,
    /// Its unit as printed after the numbers ("%", " m").
    pub unit: &'static str,
    /// What scored it ("against the withheld GNSS fixes", "against the truth file").
    pub reference: String,
    /// True when the fused filter ran and another one beat it clearly.
    pub fused_beaten: bool,
}

impl Verdict {
    /// The verdict over `scores` (one per filter) of the figure `figure`, in `unit`, scored
    /// `reference`; None without a filter that has a figure.
    pub fn new(scores: &[Score], figure: &str, unit: &'static str, reference: &str) -> Option<Self> {
        let mut ranked: Vec<Score> = scores.to_vec();
        ranked.sort_by(|a, b| match (a.value.is_nan(), b.value.is_nan()) {
            (false, false) => a.value.total_cmp(&b.value),
            (a_nan, b_nan) => a_nan.cmp(&b_nan),
        });
        let best = *ranked.first().filter(|s| s.value.is_finite())?;
        let fused = ranked.iter().find(|s| s.kind == FilterKind::Fused && s.value.is_finite()).copied();
        let (kind, fused_beaten) = match fused {
            Some(f) if f.value <= best.value * (1.0 + CLEAR_MARGIN) => (FilterKind::Fused, false),
            Some(_) => (best.kind, true),
            None => (best.kind, false),
        };
        Some(Self {
            kind,
            ranked,
            figure: figure.to_owned(),
            unit,
            reference: reference.to_owned(),
            fused_beaten,
        })
    }

    /// The figure of `kind`.
    pub fn value_of(&self, kind: FilterKind) -> Option<f64> {
        self.ranked.iter().find(|s| s.kind == kind).map(|s| s.value)
    }
}

/// A number as the verdict prints it: three significant digits.
fn number(v: f64) -> String {
    if !v.is_finite() {
        return "none".to_owned();
    }
    let a = v.abs();
    if a >= 100.0 || a == 0.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

impl fmt::Display for Verdict {
    /// One sentence: `use fused: P80 of ... 0.21 % against ...; gyro 0.35 %, wheelspeed 0.80 %.`
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let unit = self.unit;
        let chosen = self.value_of(self.kind).unwrap_or(f64::NAN);
        write!(f, "use {}: {} {}{unit} {}", self.kind.name(), self.figure, number(chosen), self.reference)?;
        let others: Vec<String> = self
            .ranked
            .iter()
            .filter(|s| s.kind != self.kind)
            .map(|s| {
                format!(
                    "{} {}{}",
                    s.kind.name(),
                    number(s.value),
                    if s.value.is_finite() { unit } else { "" }
                )
            })
            .collect();
        if !others.is_empty() {
            write!(f, "; {}", others.join(", "))?;
        }
        if self.fused_beaten {
            let fused = self.value_of(FilterKind::Fused).unwrap_or(f64::NAN);
            write!(
                f,
                " (the fused filter, {}{unit}, is beaten by more than {:.0} % on this log)",
                number(fused),
                CLEAR_MARGIN * 100.0
            )?;
        } else if self.kind == FilterKind::Fused
            && self.ranked.first().is_some_and(|b| b.kind != FilterKind::Fused && b.value.is_finite())
        {
            write!(
                f,
                " (within {:.0} % of the best: the one estimate from every sensor)",
                CLEAR_MARGIN * 100.0
            )?;
        }
        f.write_str(".")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(kind: FilterKind, value: f64) -> Score {
        Score { kind, value }
    }

    #[test]
    fn the_fused_filter_is_kept_unless_clearly_beaten() {
        let v = Verdict::new(
            &[
                score(FilterKind::Wheelspeed, 0.80),
                score(FilterKind::Fused, 0.21),
                score(FilterKind::Gyro, 0.35),
            ],
            "P80 of the error at the outage's end, % of distance,",
            " %",
            "against the withheld GNSS fixes",
        )
        .unwrap();
        assert_eq!(v.kind, FilterKind::Fused);
        assert_eq!(
            v.to_string(),
            "use fused: P80 of the error at the outage's end, % of distance, 0.210 % against the withheld GNSS \
             fixes; gyro 0.350 %, wheelspeed 0.800 %."
        );
        // Within the margin: fused, and it says so.
        let near =
            Verdict::new(&[score(FilterKind::Fused, 0.22), score(FilterKind::Gyro, 0.21)], "P80", " %", "x")
                .unwrap();
        assert_eq!(near.kind, FilterKind::Fused);
        assert!(near.to_string().contains("within 10 % of the best"), "{near}");
        // Clearly beaten: the better one, said.
        let beaten =
            Verdict::new(&[score(FilterKind::Fused, 0.40), score(FilterKind::Gyro, 0.21)], "P80", " %", "x")
                .unwrap();
        assert_eq!(beaten.kind, FilterKind::Gyro);
        assert!(beaten.fused_beaten && beaten.to_string().contains("beaten by more than 10 %"), "{beaten}");
    }

    #[test]
    fn missing_figures_rank_last_and_none_gives_no_verdict() {
        let v = Verdict::new(
            &[score(FilterKind::Fused, f64::NAN), score(FilterKind::Wheelspeed, 1.5)],
            "P50",
            " m",
            "against the truth file",
        )
        .unwrap();
        assert_eq!(v.kind, FilterKind::Wheelspeed);
        assert!(v.to_string().ends_with("; fused none."), "{v}");
        assert!(Verdict::new(&[score(FilterKind::Fused, f64::NAN)], "P50", " m", "x").is_none());
        assert!(Verdict::new(&[], "P50", " m", "x").is_none());
    }
}
