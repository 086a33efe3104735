//! The firmware example's target-independent part: the embedded drive ([`DRIVE`], [`drive`]),
//! its replay through the fused filter and the paper's gyro filter in the scalar `S` (`f64` or
//! `f32`) with a per-measurement instruction count ([`replay`]), and the report both the
//! firmware (under QEMU) and the host print ([`write_report`]), whose `state` lines are compared
//! bit for bit.
#![no_std]
#![deny(missing_docs)]

pub mod drive;

use core::fmt::{self, Write};

use wsnav_core::filter::{ConfigStore, Fused, Gyro, Model};
use wsnav_core::measurement::{Measurement, Stamped};
use wsnav_core::{Config, Estimate, Filter, Outcome, Real};

use drive::{Drive, DriveError};

const DRIVE_BYTES: &[u8] = include_bytes!("../drive.bin");
/// The drive both builds replay: `drive.bin`, written by `wsnav-firmware-host write`.
pub static DRIVE: &[u8] = DRIVE_BYTES;

/// The filters' configuration for [`DRIVE`], a constant in flash (`.rodata`): a firmware's
/// configuration is one, so the filters hold none of it ([`DriveConfig`]).
pub static CONFIG: Config = drive::header_config(DRIVE_BYTES);

/// Where the replay's filters find their configuration: [`CONFIG`], in flash (zero-sized).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DriveConfig;

impl ConfigStore for DriveConfig {
    #[inline]
    fn get(&self) -> &Config {
        &CONFIG
    }
}

/// The replay's filter with `N` states of model `M` in `S`, its configuration in flash.
pub type ReplayFilter<const N: usize, M, S> = Filter<N, M, S, DriveConfig>;

/// A clock the replay reads around each push. The firmware's counts instructions (QEMU's
/// `-icount shift=0` with a timer); the host's counts nothing.
pub trait Clock {
    /// A reading, to hand back to [`Clock::since`].
    fn start(&mut self) -> u32;
    /// Instructions since `start`, less the clock's own cost.
    fn since(&mut self, start: u32) -> u32;
}

/// A clock that counts nothing (the host replay).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn start(&mut self) -> u32 {
        0
    }
    fn since(&mut self, _: u32) -> u32 {
        0
    }
}

/// The kinds of measurement a drive has, in [`Cost`]'s order.
pub const KINDS: [&str; 4] = ["wheels", "gyro", "fix", "velocity"];

fn kind(m: &Measurement) -> usize {
    match m {
        Measurement::Wheels(_) => 0,
        Measurement::Gyro { .. } => 1,
        Measurement::GnssFix(_) => 2,
        Measurement::GnssVelocity(_) | Measurement::GnssSpeed(_) => 3,
    }
}

/// Instructions per push of one kind of measurement into one filter.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cost {
    /// Pushes timed.
    pub count: u32,
    /// Their instructions, summed.
    pub total: u64,
    /// The least one took.
    pub min: u32,
    /// The most one took.
    pub max: u32,
}

impl Cost {
    fn add(&mut self, instructions: u32) {
        self.min = if self.count == 0 { instructions } else { self.min.min(instructions) };
        self.count += 1;
        self.total += u64::from(instructions);
        self.max = self.max.max(instructions);
    }

    /// Mean instructions per push (rounded), 0 when none was timed.
    pub fn mean(&self) -> u64 {
        if self.count == 0 { 0 } else { (self.total + u64::from(self.count) / 2) / u64::from(self.count) }
    }
}

/// What one filter did over the drive.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Run {
    /// Pushes per outcome: propagated, waiting, initialised, accepted, gated, unused.
    pub outcomes: [u32; 6],
    /// Pushes refused with an error.
    pub errors: u32,
    /// Instructions per push, by [`KINDS`].
    pub cost: [Cost; 4],
}

impl Run {
    fn push<const N: usize, M: Model, S: Real>(
        &mut self,
        filter: &mut ReplayFilter<N, M, S>,
        m: &Stamped<Measurement>,
        clock: &mut impl Clock,
    ) {
        let t = clock.start();
        let outcome = filter.push(m);
        let instructions = clock.since(t);
        self.cost[kind(&m.value)].add(instructions);
        match outcome {
            Ok(o) => {
                self.outcomes[match o {
                    Outcome::Propagated => 0,
                    Outcome::Waiting => 1,
                    Outcome::Initialised => 2,
                    Outcome::Accepted { .. } => 3,
                    Outcome::Gated { .. } => 4,
                    Outcome::Unused => 5,
                }] += 1;
            }
            Err(_) => self.errors += 1,
        }
    }
}

/// The replay's result, its filters computing in `S`; with `GYRO` the paper's gyro filter's too.
/// (A constant, so that an image without the gyro filter has none of its code: every use of
/// [`Report::gyro`] is behind it.)
#[derive(Clone, Debug)]
pub struct Report<S: Real = f64, const GYRO: bool = true> {
    /// Measurements per [`KINDS`].
    pub measurements: [u32; 4],
    /// First and last stamp (ns).
    pub span_ns: (i64, i64),
    /// The fused filter at the end.
    pub fused: ReplayFilter<9, Fused, S>,
    /// What the fused filter did.
    pub fused_run: Run,
    /// The paper's gyro filter at the end and what it did, when it ran.
    pub gyro: Option<(ReplayFilter<7, Gyro, S>, Run)>,
}

/// Replays `bytes` (a drive file) through a fused filter and, with `GYRO`, the paper's gyro
/// filter, both computing in `S`, each push timed with `clock`. (A constant, so that an image
/// without the gyro filter has none of its code.)
pub fn replay<const GYRO: bool, S: Real>(
    bytes: &[u8],
    clock: &mut impl Clock,
) -> Result<Report<S, GYRO>, ReplayError> {
    let drive = Drive::parse(bytes).map_err(ReplayError::Drive)?;
    if drive.header.config() != CONFIG {
        return Err(ReplayError::Config);
    }
    let mut fused = ReplayFilter::<9, Fused, S>::with_config(DriveConfig).map_err(ReplayError::Filter)?;
    let mut fused_run = Run::default();
    let mut gyro = if GYRO {
        Some((
            ReplayFilter::<7, Gyro, S>::with_config(DriveConfig).map_err(ReplayError::Filter)?,
            Run::default(),
        ))
    } else {
        None
    };
    let mut measurements = [0_u32; 4];
    let mut span_ns = (i64::MAX, i64::MIN);
    for m in drive.measurements() {
        let m = m.map_err(ReplayError::Drive)?;
        measurements[kind(&m.value)] += 1;
        span_ns = (span_ns.0.min(m.stamp_ns), span_ns.1.max(m.stamp_ns));
        fused_run.push(&mut fused, &m, clock);
        if !GYRO {
            // (The `None` below is not enough: the optimiser keeps the gyro filter's pushes.)
            continue;
        }
        if let Some((filter, run)) = gyro.as_mut() {
            run.push(filter, &m, clock);
        }
    }
    if measurements.iter().sum::<u32>() != drive.header.records {
        return Err(ReplayError::Count);
    }
    Ok(Report { measurements, span_ns, fused, fused_run, gyro })
}

/// Why a replay did not run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ReplayError {
    /// The drive file did not decode.
    Drive(DriveError),
    /// The filters refused its configuration.
    Filter(wsnav_core::Error),
    /// Its header's configuration is not the image's ([`CONFIG`], [`DRIVE`]'s).
    Config,
    /// It held another number of records than its header says.
    Count,
}

impl ReplayError {
    /// What went wrong, without the values (whose formatting would pull core's float
    /// formatting into the firmware image).
    pub fn describe(&self) -> &'static str {
        match self {
            Self::Drive(DriveError::Magic) => "drive: not a drive file",
            Self::Drive(DriveError::Truncated) => "drive: truncated",
            Self::Drive(DriveError::Tag(_)) => "drive: unknown record tag",
            Self::Drive(DriveError::Varint) => "drive: varint too long",
            Self::Filter(_) => "the filters refused the drive's configuration",
            Self::Config => "drive: its configuration is not the image's (CONFIG)",
            Self::Count => "drive: record count differs from the header's",
        }
    }
}

/// A piece of a line of text for [`put`].
#[derive(Clone, Copy, Debug)]
pub enum Piece<'a> {
    /// Text as it is.
    T(&'a str),
    /// An unsigned integer in decimal.
    U(u64),
    /// A signed integer in decimal.
    I(i64),
    /// An unsigned integer in hexadecimal, zero-padded to this many digits (at most 16).
    Hex(u64, usize),
}

/// What [`put`] writes to: any [`Write`], through `write_str` alone (a `dyn Write`'s table would
/// hold `write_fmt` and `write_char`, and link core::fmt's machinery through them).
pub trait Sink {
    /// `s` as it is.
    fn text(&mut self, s: &str) -> fmt::Result;
}

impl<W: Write + ?Sized> Sink for W {
    fn text(&mut self, s: &str) -> fmt::Result {
        self.write_str(s)
    }
}

/// Writes the pieces through `write_str` alone: core::fmt's machinery (`write!`, its padding,
/// its integer and float formatting) is then not in the firmware image.
/// (One copy for every writer, and not inlined: each call is then a few instructions.)
#[inline(never)]
pub fn put(w: &mut dyn Sink, pieces: &[Piece<'_>]) -> fmt::Result {
    for piece in pieces {
        let mut digits = [0_u8; 20];
        let (mut n, base, width, sign) = match *piece {
            Piece::T(s) => {
                w.text(s)?;
                continue;
            }
            Piece::U(n) => (n, 10, 1, false),
            Piece::I(n) => (n.unsigned_abs(), 10, 1, n < 0),
            Piece::Hex(n, width) => (n, 16, width.clamp(1, 16), false),
        };
        let mut start = digits.len();
        while n > 0 || digits.len() - start < width {
            start -= 1;
            digits[start] = (n % base) as u8;
            n /= base;
        }
        if sign {
            w.text("-")?;
        }
        for &d in &digits[start..] {
            w.text(digit(d))?;
        }
    }
    Ok(())
}

use Piece::{Hex, I, T, U};

/// The digit `d` (below 16) as text: a slice of the digits' string, not bytes through
/// `str::from_utf8` (whose validation is 0.4 KB of flash).
fn digit(d: u8) -> &'static str {
    let d = usize::from(d & 15);
    &"0123456789abcdef"[d..=d]
}

/// `x` in decimal with `decimals` places (at most 9), without core's float formatting (which
/// would add several KiB to the image) and without software `f64`: `|x| 10^decimals` rounded
/// half up, exactly, from the bits in integers. The exact value is in the hex bits beside it.
fn decimal(w: &mut impl Write, x: f64, decimals: u32) -> fmt::Result {
    // (By the bits: `is_finite` and `is_nan` are software `f64` comparisons on the target.)
    let exponent_bits = x.to_bits() & 0x7ff0_0000_0000_0000;
    if exponent_bits == 0x7ff0_0000_0000_0000 {
        return w.write_str(if x.to_bits() & ((1 << 52) - 1) != 0 {
            "NaN"
        } else if x.is_sign_positive() {
            "inf"
        } else {
            "-inf"
        });
    }
    let bits = x.to_bits();
    let (biased, fraction) = ((bits >> 52) & 0x7ff, bits & ((1 << 52) - 1));
    // |x| = mantissa 2^-shift.
    let (mantissa, shift) =
        if biased == 0 { (fraction, 1074) } else { (fraction | 1 << 52, 1075 - biased as i32) };
    let decimals = decimals.min(9);
    let scale = 10_u64.pow(decimals);
    // |x| >= 2^65 (shift < -12) is beyond the range below at any number of places.
    if shift < -12 {
        return w.write_str("out-of-range");
    }
    // (At most 2^83 before a shift left of at most 12: within u128.)
    let product = u128::from(mantissa) * u128::from(scale);
    let n = match shift {
        ..=0 => product << -shift,
        1..=127 => (product + (1_u128 << (shift - 1))) >> shift,
        _ => 0,
    };
    if n >= 18_000_000_000_000_000_000 {
        return w.write_str("out-of-range");
    }
    let n = n as u64;
    let sign = if x.is_sign_negative() && n > 0 { "-" } else { "" };
    // The fraction's digits: `n % scale` plus `scale` has a leading 1 before them.
    let mut fraction = [0_u8; 10];
    let mut f = n % scale + scale;
    for d in fraction[..=decimals as usize].iter_mut().rev() {
        *d = (f % 10) as u8;
        f /= 10;
    }
    put(w, &[T(sign), U(n / scale), T(".")])?;
    for &d in &fraction[1..=decimals as usize] {
        w.text(digit(d))?;
    }
    Ok(())
}

/// The bits of `x` widened to `f64` (exact), in integers: an `f32`'s by its own bits (a NaN's
/// payload moved up, quiet, as `f64::from` gives it), so that the report of an `f32` filter
/// calls no software `f64` routine (`__aeabi_f2d`); an `f64`'s are its bits.
#[inline(never)]
fn f64_bits_of<S: Real>(x: S) -> u64 {
    let any: &dyn core::any::Any = &x;
    let Some(&single) = any.downcast_ref::<f32>() else {
        return x.to_f64().to_bits();
    };
    let bits = single.to_bits();
    let sign = u64::from(bits & 0x8000_0000) << 32;
    let biased = (bits >> 23) & 0xff;
    let fraction = u64::from(bits & 0x007f_ffff);
    sign | match biased {
        0xff if fraction == 0 => 0x7ff0_0000_0000_0000,
        0xff => 0x7ff8_0000_0000_0000 | fraction << 29,
        0 if fraction == 0 => 0,
        0 => {
            // A subnormal: normalised, its leading one dropped.
            let lead = fraction.leading_zeros() - 40;
            (u64::from(1023 - 126 - lead) << 52) | ((fraction << (lead + 29)) & ((1 << 52) - 1))
        }
        _ => (u64::from(biased + (1023 - 127)) << 52) | fraction << 29,
    }
}

/// One `state` line: the filter, the name (`name` then, with `index`, `[i] label`), the value in
/// decimal and its bits.
fn state_line(
    w: &mut impl Write,
    filter: &str,
    name: &str,
    index: Option<(usize, &str)>,
    x: f64,
) -> fmt::Result {
    put(w, &[T("state "), T(filter), T(" "), T(name)])?;
    if let Some((i, label)) = index {
        put(w, &[T("["), U(i as u64), T("] "), T(label)])?;
    }
    w.write_str(" ")?;
    decimal(w, x, 9)?;
    put(w, &[T(" "), Hex(x.to_bits(), 16), T("\n")])
}

/// The final state of one filter: the estimate, the EKF state vector, and a checksum of the
/// covariance's bits (FNV-1a over its entries, column-major). Values in `S` are printed as the
/// f64 they widen to (exactly, for f32), so that both scalars print the same form.
fn write_filter<const N: usize, M: Model, S: Real>(
    w: &mut impl Write,
    name: &str,
    filter: &ReplayFilter<N, M, S>,
) -> fmt::Result {
    // (In `S`, each value widened by its bits: no software `f64` in an `f32` image.)
    let Some(e): Option<Estimate<S>> = filter.estimate_in() else {
        return put(w, &[T("state "), T(name), T(" not initialised\n")]);
    };
    put(w, &[T("state "), T(name), T(" stamp_ns "), I(e.stamp_ns), T("\n")])?;
    for (field, x) in [
        ("east_m", e.east_m),
        ("north_m", e.north_m),
        ("yaw_rad", e.yaw_rad),
        ("speed_mps", e.speed_mps),
        ("yaw_rate_radps", e.yaw_rate_radps),
        ("radius_left_m", e.radius_left_m),
        ("radius_right_m", e.radius_right_m),
        ("sigma_east_m", e.sigma_east_north_m[0]),
        ("sigma_north_m", e.sigma_east_north_m[1]),
        ("sigma_yaw_rad", e.sigma_yaw_rad),
    ] {
        state_line(w, name, field, None, f64::from_bits(f64_bits_of(x)))?;
    }
    if let Some(ekf) = filter.ekf() {
        for (i, x) in ekf.state().iter().enumerate() {
            let label = e.state_names.get(i).copied().unwrap_or("?");
            state_line(w, name, "x", Some((i, label)), f64::from_bits(f64_bits_of(*x)))?;
        }
        let mut hash = 0xcbf2_9ce4_8422_2325_u64;
        for x in ekf.covariance().iter() {
            for byte in f64_bits_of(*x).to_le_bytes() {
                hash = (hash ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
            }
        }
        put(w, &[T("state "), T(name), T(" covariance_fnv1a "), Hex(hash, 16), T("\n")])?;
    }
    Ok(())
}

/// The report: the drive, each filter's outcomes, its final state (`state` lines, the same on
/// every target that computes the same bits), with `costs` the instructions per push, and the
/// RAM of each filter on this target.
pub fn write_report<S: Real, const GYRO: bool>(
    w: &mut impl Write,
    r: &Report<S, GYRO>,
    costs: bool,
) -> fmt::Result {
    let [wheels, gyro, fix, velocity] = r.measurements.map(u64::from);
    let gyro_filter = if GYRO { r.gyro.as_ref() } else { None };
    let filters = if gyro_filter.is_some() { "the fused and the gyro filter" } else { "the fused filter" };
    put(w, &[T("image: "), T(filters), T(", in "), T(scalar_name::<S>()), T("; wsnav-core features:")])?;
    for (feature, on) in wsnav_core::FILTER_FEATURES {
        put(w, &[T(if on { " +" } else { " -" }), T(feature)])?;
    }
    put(w, &[T("\ndrive: "), U(DRIVE.len() as u64), T(" B, ")])?;
    // (In whole milliseconds, rounded half up, in unsigned integers: no software `f64` and no
    // signed 64-bit division routine.)
    let span_ns = u64::try_from(r.span_ns.1.saturating_sub(r.span_ns.0)).unwrap_or(0);
    let ms = span_ns.saturating_add(500_000) / 1_000_000;
    let fraction = ms % 1000;
    let places = [fraction / 100, fraction / 10 % 10, fraction % 10].map(|d| digit(d as u8));
    put(w, &[U(ms / 1000), T("."), T(places[0]), T(places[1]), T(places[2])])?;
    put(
        w,
        &[
            T(" s: "),
            U(wheels),
            T(" wheel, "),
            U(gyro),
            T(" gyro, "),
            U(fix),
            T(" fix, "),
            U(velocity),
            T(" velocity samples\n"),
        ],
    )?;
    let runs = [Some(("fused", &r.fused_run)), gyro_filter.map(|(_, run)| ("gyro", run))];
    for (name, run) in runs.iter().flatten() {
        let [p, wt, i, a, g, u] = run.outcomes.map(u64::from);
        put(
            w,
            &[
                T("state "),
                T(name),
                T(" outcomes propagated "),
                U(p),
                T(" waiting "),
                U(wt),
                T(" initialised "),
                U(i),
                T(" accepted "),
                U(a),
                T(" gated "),
                U(g),
                T(" unused "),
                U(u),
                T(" errors "),
                U(u64::from(run.errors)),
                T("\n"),
            ],
        )?;
    }
    write_filter(w, "fused", &r.fused)?;
    if let Some((filter, _)) = gyro_filter {
        write_filter(w, "gyro", filter)?;
    }
    if costs {
        for (name, run) in runs.iter().flatten() {
            for (kind, c) in KINDS.iter().zip(&run.cost) {
                put(
                    w,
                    &[
                        T("cost "),
                        T(name),
                        T(" "),
                        T(kind),
                        T(" count "),
                        U(u64::from(c.count)),
                        T(" mean "),
                        U(c.mean()),
                        T(" min "),
                        U(u64::from(c.min)),
                        T(" max "),
                        U(u64::from(c.max)),
                        T(" instructions\n"),
                    ],
                )?;
            }
        }
    }
    put(
        w,
        &[
            T("ram fused "),
            U(core::mem::size_of::<ReplayFilter<9, Fused, S>>() as u64),
            T(" B, gyro "),
            U(core::mem::size_of::<ReplayFilter<7, Gyro, S>>() as u64),
            T(" B (core::mem::size_of)\n"),
        ],
    )
}

/// `f32` or `f64`: the scalar's name, by its size.
pub fn scalar_name<S: Real>() -> &'static str {
    if core::mem::size_of::<S>() == 4 { "f32" } else { "f64" }
}
