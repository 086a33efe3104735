//! The outage sweep ([`wsnav_run::sweep`]) as people read it: its tables (per outage length,
//! per filter, P50 / P80 / max of the error's growth since the cut at each time into the outage
//! and at its end), its chart, its verdict and what each figure is. One implementation for
//! `wsnav-cli sweep --report DIR`, `wsnav-cli run --report DIR --sweep ...` (a section of the
//! run's page) and Python's `wsnav.sweep(..., report=DIR)` / `wsnav.run(..., report=DIR, sweep_s=[...])`.
//!
//! - [`section`]: the sweep as one section of a page (the run report's, or its own);
//! - [`page`]: the sweep's own page;
//! - [`chart`]: the error's growth against the time without GNSS;
//! - [`markdown`]: the tables in Markdown (`sweep.md`);
//! - [`write_report`]: `index.html`, `sweep.svg` and `sweep.md` into a directory.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use wsnav_core::session::FilterKind;
use wsnav_run::sweep::{CHECKPOINTS_S, REACQUIRE_S, Stat, SweepReport, VERDICT_MIN_OUTAGES};

use crate::html::{Page, Section, Table};
use crate::plot::filter_style;
use crate::svg::{Chart, Shape, Style};

/// The files [`write_report`] writes, in order.
pub const SWEEP_FILES: [&str; 3] = ["index.html", "sweep.svg", "sweep.md"];

/// The files a run report with a sweep section adds to its directory ([`write_files`]).
pub const SECTION_FILES: [&str; 2] = ["sweep.svg", "sweep.md"];

/// `P50 / P80 / max` with `unit`, `-` when there is none.
fn stat(s: Option<Stat>, unit: &str) -> String {
    s.map_or_else(|| "-".to_owned(), |s| format!("{:.2} / {:.2} / {:.2}{unit}", s.p50, s.p80, s.max))
}

/// The verdict's sentence, or why there is none.
pub fn verdict_text(r: &SweepReport) -> String {
    r.verdict.as_ref().map_or_else(
        || {
            format!(
                "no verdict: fewer than {VERDICT_MIN_OUTAGES} outages of any length fit the log (a longer log, a shorter step or shorter outages)"
            )
        },
        ToString::to_string,
    )
}

/// What the sweep did, in one sentence.
pub fn lead(r: &SweepReport) -> String {
    let lengths: Vec<String> =
        r.lengths.iter().map(|l| format!("{:.0} s x {}", l.length_s, l.outages)).collect();
    format!(
        "GNSS cut in software every {:.0} s after {:.0} s of calibration of the {:.0} s log, GNSS back {REACQUIRE_S:.0} s after each outage (outages of {}), scored {}; positions in one frame throughout, never re-aligned per outage",
        r.spec.step_s,
        r.spec.warmup_s,
        r.log_s,
        lengths.join(", "),
        r.reference.describe()
    )
}

/// What each figure of the tables is.
pub fn definitions() -> Vec<(String, String)> {
    vec![
        (
            "P50 / P80 / max".to_owned(),
            "over the outages of one length: the median, the 80th percentile and the largest".to_owned(),
        ),
        (
            "growth at T s (m)".to_owned(),
            "the horizontal error T seconds into the outage minus the error at the cut (as vectors): what the outage added; the error at the cut is the reference's offset from the filters (GNSS noise, a truth file's clock or lever arm), the same for every filter".to_owned(),
        ),
        (
            "end (% of distance)".to_owned(),
            "100 x the growth at the outage's last reference sample / the distance the reference drove during the outage (the paper's % Error, section 7, from the cut)".to_owned(),
        ),
        (
            "verdict".to_owned(),
            format!(
                "the filter with the lowest P80 of the end figure at the longest length with at least {VERDICT_MIN_OUTAGES} outages; the fused filter is kept unless another beats it by more than {:.0} %",
                100.0 * wsnav_run::verdict::CLEAR_MARGIN
            ),
        ),
    ]
}

/// One table per outage length: a row per filter, the growth at each checkpoint inside the
/// length (m) and at the end (% of distance), the verdict's filter emphasised.
pub fn tables(r: &SweepReport) -> Vec<Table> {
    let chosen = r.verdict.as_ref().map(|v| v.kind);
    let mut out = Vec::new();
    for l in r.lengths.iter().filter(|l| l.outages > 0) {
        let inside: Vec<(usize, f64)> =
            CHECKPOINTS_S.iter().copied().enumerate().filter(|(_, c)| *c < l.length_s).collect();
        let mut head = vec!["filter".to_owned()];
        head.extend(inside.iter().map(|(_, c)| format!("growth at {c:.0} s (m)")));
        head.push("end (% of distance)".to_owned());
        let mut t = Table::new(head)
            .caption(&format!("{:.0} s outages ({} of them): P50 / P80 / max", l.length_s, l.outages));
        for f in &l.filters {
            let mut row = vec![f.kind.name().to_owned()];
            row.extend(inside.iter().map(|(i, _)| stat(f.at[*i].1, "")));
            row.push(stat(f.end_growth_pct, ""));
            t = t.row(row);
        }
        t.highlight = l.filters.iter().position(|f| Some(f.kind) == chosen).into_iter().collect();
        out.push(t);
    }
    out
}

/// The tables in Markdown, the verdict under them.
pub fn markdown(r: &SweepReport) -> String {
    let mut t = format!("# Outage sweep: {}\n\n{}.\n\n", r.input, lead(r));
    for table in tables(r) {
        if let Some(c) = &table.caption {
            let _ = writeln!(t, "## {c}\n");
        }
        let _ = writeln!(t, "| {} |", table.head.join(" | "));
        let _ = writeln!(t, "|---|{}", "---:|".repeat(table.head.len() - 1));
        for row in &table.rows {
            let _ = writeln!(t, "| {} |", row.join(" | "));
        }
        t.push('\n');
    }
    for l in &r.too_long {
        let _ = writeln!(t, "{l:.0} s outages: none fits the {:.0} s log after the warm-up.\n", r.log_s);
    }
    for (term, what) in definitions() {
        let _ = writeln!(t, "- **{term}**: {what}");
    }
    let _ = writeln!(t, "\n**Verdict**: {}", verdict_text(r));
    t
}

/// Per filter, the P50 and P80 of the growth (m) against the time into the outage of the
/// longest length that ran: at each checkpoint inside it and at its end.
/// One filter's curves: (s since the cut, P50 m) and (s, P80 m).
type Curve = (FilterKind, Vec<(f64, f64)>, Vec<(f64, f64)>);

fn curves(r: &SweepReport) -> Option<(f64, Vec<Curve>)> {
    let longest =
        r.lengths.iter().filter(|l| l.outages > 0).max_by(|a, b| a.length_s.total_cmp(&b.length_s))?;
    let length_s = longest.length_s;
    let mut out = Vec::new();
    for f in &longest.filters {
        let mut p50 = Vec::new();
        let mut p80 = Vec::new();
        for (c, (_, g)) in CHECKPOINTS_S.iter().zip(&f.at) {
            if let Some(s) = g {
                p50.push((*c, s.p50));
                p80.push((*c, s.p80));
            }
        }
        // The end: the growth at each outage's last reference sample.
        let ends = Stat::of(
            r.outages
                .iter()
                .filter(|o| o.length_s.to_bits() == length_s.to_bits() && o.failure.is_none())
                .filter_map(|o| o.scores.iter().find(|s| s.kind == f.kind)?.end.map(|e| e.growth_m)),
        );
        if let Some(s) = ends {
            p50.push((length_s, s.p50));
            p80.push((length_s, s.p80));
        }
        out.push((f.kind, p50, p80));
    }
    Some((length_s, out))
}

/// The error's growth since the cut against the time without GNSS: P50 solid with dots, P80
/// dashed, per filter, at the checkpoints of the longest outages and at their end.
pub fn chart(r: &SweepReport) -> Chart {
    let mut c = Chart::new(
        "sweep-growth",
        &format!("{}: error growth without GNSS, {}", r.input, r.reference.describe()),
        1000.0,
        440.0,
    );
    c.axes("time since GNSS was cut (s)", "error growth since the cut (m)");
    let Some((length_s, curves)) = curves(r).filter(|(_, c)| c.iter().any(|f| !f.1.is_empty())) else {
        c.message("no outage of the sweep fits the log after the warm-up: a longer log, shorter outages or a shorter --warmup");
        return c;
    };
    for (kind, p50, p80) in &curves {
        let style = filter_style(*kind);
        let end = p50.last().map_or(f64::NAN, |p| p.1);
        c.line(
            &format!("{} P50 ({} m at {length_s:.0} s)", kind.name(), crate::report::fmt_num(end)),
            p50,
            Style { width: 2.2, dash: None, ..style },
        );
        c.line("", p80, Style { width: 1.2, dash: Some("6 4"), opacity: 0.8, ..style });
        for p in p50 {
            c.marker("", *p, Shape::Circle, Style::solid(style.color), 7.0);
        }
    }
    c.line("P80 (dashed)", &[], Style::solid("#555555").width(1.2).dashed("6 4"));
    c.x_range(0.0, length_s * 1.04);
    c.y_from_zero();
    c.note(&format!(
        "{}: {} outages of {length_s:.0} s; the last point of each line is the outage's end",
        r.input,
        r.lengths.iter().find(|l| l.length_s.to_bits() == length_s.to_bits()).map_or(0, |l| l.outages)
    ));
    c
}

/// The sweep as one section of a page: what it did, its verdict, the tables, the chart, what
/// each figure is.
pub fn section(r: &SweepReport) -> Section {
    let mut s = Section::new("sweep", "Outage sweep").text(&lead(r)).html(&format!(
        "<p class=\"verdict{}\">{}</p>",
        if r.verdict.is_some() { "" } else { " none" },
        crate::svg::escape(&format!("sweep verdict: {}", verdict_text(r)))
    ));
    s = s.svg(chart(r).render());
    for t in tables(r) {
        s = s.table(t);
    }
    for l in &r.too_long {
        s = s.text(&format!("{l:.0} s outages: none fits the {:.0} s log after the warm-up.", r.log_s));
    }
    s.definitions(definitions())
}

/// The sweep's own page.
pub fn page(r: &SweepReport) -> Page {
    let mut p = Page::new(&format!("{}: outage sweep", r.input));
    p.verdict(&verdict_text(r));
    p.lead.push(lead(r));
    p.push(section(r));
    p
}

/// Write `sweep.svg` and `sweep.md` into `dir` (the files beside a run report's page).
pub fn write_files(r: &SweepReport, dir: &Path) -> Result<Vec<PathBuf>, wsnav_run::output::OutputError> {
    create(dir)?;
    let mut written = Vec::new();
    for (name, text) in [(SECTION_FILES[0], chart(r).render()), (SECTION_FILES[1], markdown(r))] {
        let path = dir.join(name);
        wsnav_run::output::write_file(&path, text.as_bytes())?;
        written.push(path);
    }
    Ok(written)
}

/// Write the sweep's report directory: `index.html` ([`page`]), `sweep.svg`, `sweep.md`.
pub fn write_report(r: &SweepReport, dir: &Path) -> Result<Vec<PathBuf>, wsnav_run::output::OutputError> {
    create(dir)?;
    let index = dir.join(SWEEP_FILES[0]);
    wsnav_run::output::write_file(&index, page(r).render().as_bytes())?;
    let mut written = vec![index];
    written.extend(write_files(r, dir)?);
    Ok(written)
}

fn create(dir: &Path) -> Result<(), wsnav_run::output::OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| wsnav_run::output::OutputError::Io {
        file: dir.to_path_buf(),
        action: "create",
        source,
    })
}
