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

use wsnav_core::metrics::{AidedAccuracy, OutageMetrics};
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

/// What one filter of a run gives its verdict: its outage table and its accuracy while GNSS was
/// used (against ground truth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunFigures {
    /// The filter.
    pub kind: FilterKind,
    /// Its outage table (with an outage).
    pub metrics: Option<OutageMetrics>,
    /// Its accuracy against ground truth outside the outage (with truth).
    pub accuracy: Option<AidedAccuracy>,
}

/// The verdict of one run (the report, `demo`, Python's `Result.verdict`, each log of a fleet):
/// with an outage, by the position error at its end against the run's reference (ground truth
/// with `truth`, else the withheld GNSS fixes); without one, by the RMS position error against
/// ground truth while GNSS was used; None without an outage or truth (nothing tells the
/// filters apart: with GNSS they all follow it).
pub fn of_run(filters: &[RunFigures], truth: bool) -> Option<Verdict> {
    let reference = if truth { "against ground truth" } else { "against the withheld GNSS fixes" };
    if let Some(m) = filters.iter().find_map(|f| f.metrics) {
        let scores: Vec<Score> = filters
            .iter()
            .map(|f| Score { kind: f.kind, value: f.metrics.map_or(f64::NAN, |m| m.position_error_m) })
            .collect();
        let figure = format!(
            "position error at the end of the {:.0} s outage ({:.0} m driven without GNSS),",
            m.duration_s, m.path_length_m
        );
        return Verdict::new(&scores, &figure, " m", reference);
    }
    if !truth {
        return None;
    }
    let scores: Vec<Score> = filters
        .iter()
        .map(|f| Score { kind: f.kind, value: f.accuracy.map_or(f64::NAN, |a| a.position_rms_m) })
        .collect();
    Verdict::new(
        &scores,
        "RMS position error while GNSS was used (no outage was asked for),",
        " m",
        reference,
    )
}

/// Why a run has no verdict, for the places that show one.
pub const NO_VERDICT: &str = "no verdict: with GNSS every filter follows it, so only an outage tells them apart: \
     give a GNSS outage (--gnss-outage START:END, Python gnss_outage_s=(start, end)), and ground truth where there is one";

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

    #[test]
    fn a_run_is_judged_by_its_outage_else_by_its_accuracy_against_truth() {
        let m = |e: f64| OutageMetrics {
            duration_s: 165.0,
            path_length_m: 1416.0,
            heading_change_rad: 10.0,
            position_error_m: e,
            position_error_rate_mps: e / 165.0,
            position_error_pct: 100.0 * e / 1416.0,
            heading_error_rad: 0.01,
            heading_error_rate_radps: 0.01 / 165.0,
            heading_error_pct: 0.1,
        };
        let acc = |rms: f64| AidedAccuracy {
            samples: 10,
            position_rms_m: rms,
            position_max_m: 2.0 * rms,
            heading_rms_rad: f64::NAN,
            heading_max_rad: f64::NAN,
        };
        let run = [
            RunFigures { kind: FilterKind::Fused, metrics: Some(m(0.70)), accuracy: Some(acc(0.3)) },
            RunFigures { kind: FilterKind::Wheelspeed, metrics: Some(m(1.11)), accuracy: Some(acc(0.1)) },
        ];
        let v = of_run(&run, true).unwrap();
        assert_eq!(v.kind, FilterKind::Fused);
        assert_eq!(
            v.to_string(),
            "use fused: position error at the end of the 165 s outage (1416 m driven without GNSS), 0.700 m \
             against ground truth; wheelspeed 1.11 m."
        );
        let aided: Vec<RunFigures> = run.iter().map(|f| RunFigures { metrics: None, ..*f }).collect();
        let v = of_run(&aided, true).unwrap();
        assert_eq!(v.kind, FilterKind::Wheelspeed, "{v}");
        assert!(v.to_string().contains("RMS position error while GNSS was used"), "{v}");
        assert!(of_run(&aided, false).is_none());
    }
}
