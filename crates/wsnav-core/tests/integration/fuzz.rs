//! The filters' push API (`AnyFilter`) under arbitrary sequences of arbitrary values: NaN, inf,
//! subnormal and huge values in every field, arbitrary stamps (i64::MIN..=i64::MAX, backwards,
//! duplicated, years apart), in f64 and in f32. The filters never panic, and whatever they
//! accept leaves the covariance and the state finite.
//!
//! Unlike the property tests in `properties.rs` (bounded, plausible inputs), the values here
//! are unrestricted; plausible values are mixed in so the filters initialise and get deep.
//!
//! A proptest fuzz target like those of `wsnav-io` (`crates/wsnav-io/tests/integration/fuzz.rs`,
//! whose helpers below are copied from there): `PROPTEST_CASES` cases (default 64, so `cargo
//! test` stays fast) from `PROPTEST_SEED`; `scripts/fuzz.sh` runs it with thousands of cases.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use wsnav_core::filter::Config;
use wsnav_core::geo::Geodetic;
use wsnav_core::measurement::{GnssFix, GnssVelocity, Measurement, Stamped, WheelSample};
use wsnav_core::session::{AnyFilter, FilterKind, Scalar};

/// Cases per property: `PROPTEST_CASES`, default 64.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
}

/// The seed: `PROPTEST_SEED` (a number, or `random`); a fixed default, so that `cargo test` in CI
/// checks the same cases every run while `scripts/fuzz.sh` explores new ones.
fn seed() -> RngSeed {
    match std::env::var("PROPTEST_SEED").as_deref() {
        Ok("random") => RngSeed::Random,
        Ok(v) => v.parse().unwrap_or(RngSeed::Fixed(DEFAULT_SEED)),
        Err(_) => RngSeed::Fixed(DEFAULT_SEED),
    }
}

const DEFAULT_SEED: u64 = 0x005E_ED0F_3A5D;

/// The proptest configuration: `cases()` cases from `seed()`, no persistence files (failures
/// become named regression tests instead).
fn config() -> proptest::test_runner::Config {
    proptest::test_runner::Config {
        cases: cases(),
        failure_persistence: None,
        rng_seed: seed(),
        ..proptest::test_runner::Config::default()
    }
}

/// Values that break arithmetic.
const SPECIAL_F64: [f64; 14] = [
    f64::NAN,
    -f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    -f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    0.0,
    -0.0,
    1e300,
    -1e300,
];

/// Any f64: mostly plausible, often special, sometimes any bit pattern.
fn wild_f64(plausible: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -plausible..plausible,
        1 => prop::sample::select(SPECIAL_F64.to_vec()),
        1 => any::<u64>().prop_map(f64::from_bits),
    ]
}

const ORIGIN: Geodetic = Geodetic { lat_deg: 37.4275, lon_deg: -122.1697, alt_m: 30.0 };

#[derive(Clone, Copy, Debug)]
enum Stamp {
    /// Nanoseconds after the previous stamp (may be negative or zero).
    Delta(i64),
    /// An absolute stamp.
    Absolute(i64),
}

#[derive(Clone, Copy, Debug)]
enum Op {
    /// Wheel angles: the previous angle plus these increments (a non-finite sum is sent as is).
    Angles(Stamp, f64, f64),
    Rates(Stamp, f64, f64),
    Gyro(Stamp, f64),
    /// A fix: degrees off the origin (or any value), altitude, sigmas.
    Fix(Stamp, f64, f64, f64, f64, f64),
    Velocity(Stamp, f64, f64, f64),
}

fn stamp() -> impl Strategy<Value = Stamp> {
    prop_oneof![
        12 => (0i64..20_000_000).prop_map(Stamp::Delta),
        1 => Just(Stamp::Delta(0)),
        1 => (-2_000_000_000i64..0).prop_map(Stamp::Delta),
        1 => prop::sample::select(vec![60_000_000_000i64, 600_000_000_000, 40 * 365 * 86_400_000_000_000])
            .prop_map(Stamp::Delta),
        1 => any::<i64>().prop_map(Stamp::Absolute),
        1 => prop::sample::select(vec![i64::MIN, i64::MAX, i64::MAX - 1, 0, -1]).prop_map(Stamp::Absolute),
    ]
}

fn degrees_off() -> impl Strategy<Value = f64> {
    prop_oneof![4 => -1e-3..1e-3f64, 1 => wild_f64(200.0)]
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        8 => (stamp(), wild_f64(0.5), wild_f64(0.5)).prop_map(|(s, l, r)| Op::Angles(s, l, r)),
        2 => (stamp(), wild_f64(60.0), wild_f64(60.0)).prop_map(|(s, l, r)| Op::Rates(s, l, r)),
        3 => (stamp(), wild_f64(2.0)).prop_map(|(s, w)| Op::Gyro(s, w)),
        2 => (stamp(), degrees_off(), degrees_off(), wild_f64(100.0), wild_f64(5.0), wild_f64(5.0))
            .prop_map(|(s, a, b, h, se, sn)| Op::Fix(s, a, b, h, se, sn)),
        2 => (stamp(), wild_f64(30.0), wild_f64(30.0), wild_f64(1.0)).prop_map(|(s, e, n, sg)| Op::Velocity(s, e, n, sg)),
    ]
}

struct Harness {
    filter: AnyFilter,
    stamp_ns: i64,
    left_rad: f64,
    right_rad: f64,
}

impl Harness {
    fn new(kind: FilterKind, scalar: Scalar) -> Self {
        Self {
            filter: AnyFilter::new_in(kind, scalar, Config::default()).unwrap(),
            stamp_ns: 0,
            left_rad: 0.0,
            right_rad: 0.0,
        }
    }

    fn stamp(&mut self, s: Stamp) -> i64 {
        self.stamp_ns = match s {
            Stamp::Delta(d) => self.stamp_ns.saturating_add(d),
            Stamp::Absolute(t) => t,
        };
        self.stamp_ns
    }

    fn apply(&mut self, op: Op) {
        let (stamp_ns, value) = match op {
            Op::Angles(s, dl, dr) => {
                let (l, r) = (self.left_rad + dl, self.right_rad + dr);
                if l.is_finite() && r.is_finite() {
                    (self.left_rad, self.right_rad) = (l, r);
                }
                (self.stamp(s), Measurement::Wheels(WheelSample::Angles { left_rad: l, right_rad: r }))
            }
            Op::Rates(s, l, r) => {
                (self.stamp(s), Measurement::Wheels(WheelSample::Rates { left_radps: l, right_radps: r }))
            }
            Op::Gyro(s, w) => (self.stamp(s), Measurement::Gyro { yaw_rate_radps: w }),
            Op::Fix(s, dlat, dlon, alt, se, sn) => {
                let position =
                    Geodetic { lat_deg: ORIGIN.lat_deg + dlat, lon_deg: ORIGIN.lon_deg + dlon, alt_m: alt };
                (
                    self.stamp(s),
                    Measurement::GnssFix(GnssFix { position, sigma_east_m: se, sigma_north_m: sn }),
                )
            }
            Op::Velocity(s, e, n, sigma) => (
                self.stamp(s),
                Measurement::GnssVelocity(GnssVelocity { east_mps: e, north_mps: n, sigma_mps: sigma }),
            ),
        };
        let _ = self.filter.push(&Stamped { stamp_ns, value });
    }

    /// The invariant: a finite covariance and a finite state whenever there is one.
    fn check(&self, step: usize, op: &Op) -> Result<(), TestCaseError> {
        if let Some((state, p)) = self.filter.with_state(|x, p| (x.to_vec(), p.to_vec())) {
            prop_assert!(
                p.iter().all(|v| v.is_finite()),
                "{}: covariance not finite after step {step} ({op:?}): {p:?}",
                self.filter.kind().name()
            );
            prop_assert!(
                state.iter().all(|v| v.is_finite()),
                "{}: state not finite after step {step} ({op:?}): {state:?}",
                self.filter.kind().name()
            );
        }
        Ok(())
    }
}

fn run(kind: FilterKind, scalar: Scalar, ops: &[Op]) -> Result<(), TestCaseError> {
    let mut h = Harness::new(kind, scalar);
    for (i, op) in ops.iter().enumerate() {
        h.apply(*op);
        h.check(i, op)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_pushes_never_panic_and_keep_the_covariance_finite(
        kind in prop::sample::select(FilterKind::ALL.to_vec()),
        scalar in prop::sample::select(Scalar::ALL.to_vec()),
        ops in prop::collection::vec(op(), 1..400),
    ) {
        run(kind, scalar, &ops)?;
    }
}

/// A plausible start (fix, course, wheels) then `tail`: exercises the initialised filter.
fn initialised_then(tail: &[Op]) -> Vec<Op> {
    let mut ops = vec![
        Op::Angles(Stamp::Absolute(1_000_000_000), 0.0, 0.0),
        Op::Gyro(Stamp::Delta(0), 0.0),
        Op::Fix(Stamp::Delta(0), 0.0, 0.0, 30.0, 0.5, 0.5),
        Op::Velocity(Stamp::Delta(0), 10.0, 0.0, 0.05),
    ];
    for _ in 0..50 {
        ops.push(Op::Angles(Stamp::Delta(10_000_000), 0.33, 0.33));
    }
    ops.extend_from_slice(tail);
    ops
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn arbitrary_pushes_into_an_initialised_filter(
        kind in prop::sample::select(FilterKind::ALL.to_vec()),
        scalar in prop::sample::select(Scalar::ALL.to_vec()),
        tail in prop::collection::vec(op(), 1..300),
    ) {
        run(kind, scalar, &initialised_then(&tail))?;
    }
}

#[test]
fn extreme_values_in_every_field_of_an_initialised_filter() {
    for (kind, scalar) in FilterKind::ALL.into_iter().flat_map(|k| Scalar::ALL.map(|s| (k, s))) {
        for v in SPECIAL_F64 {
            let t = Stamp::Delta(10_000_000);
            let tail = [
                Op::Angles(t, v, 0.3),
                Op::Angles(t, 0.3, v),
                Op::Rates(t, v, 30.0),
                Op::Rates(t, 30.0, v),
                Op::Gyro(t, v),
                Op::Fix(t, v, 0.0, 30.0, 0.5, 0.5),
                Op::Fix(t, 0.0, v, 30.0, 0.5, 0.5),
                Op::Fix(t, 0.0, 0.0, v, 0.5, 0.5),
                Op::Fix(t, 0.0, 0.0, 30.0, v, 0.5),
                Op::Fix(t, 0.0, 0.0, 30.0, 0.5, v),
                Op::Velocity(t, v, 0.0, 0.05),
                Op::Velocity(t, 10.0, v, 0.05),
                Op::Velocity(t, 10.0, 0.0, v),
                Op::Angles(t, 0.33, 0.33),
            ];
            run(kind, scalar, &initialised_then(&tail)).unwrap();
        }
    }
}

/// A wheel rate whose step is beyond the filter's scalar (1e41 rad/s: finite in f64, its step
/// not in f32) is refused as any glitch is; after it the filter goes on as before: every later
/// wheel sample (after the step that still holds half the glitch's rate) and GNSS velocity is accepted (no history poisoned with a non-finite base, which
/// would refuse them from then on), and the state stays finite. (An angle that far is unwrapped
/// as a counter's wrap instead.)
#[test]
fn a_wheel_step_beyond_the_scalars_range_is_refused_and_forgotten() {
    for (kind, scalar) in FilterKind::ALL.into_iter().flat_map(|k| Scalar::ALL.map(|s| (k, s))) {
        let mut h = Harness::new(kind, scalar);
        for op in initialised_then(&[]) {
            h.apply(op);
        }
        let name = kind.name();
        let push = |h: &mut Harness, value| {
            h.stamp_ns += 10_000_000;
            let pushed = h.filter.push(&Stamped { stamp_ns: h.stamp_ns, value });
            h.check(0, &Op::Rates(Stamp::Delta(0), 0.0, 0.0)).unwrap();
            pushed
        };
        let rates = |radps| Measurement::Wheels(WheelSample::Rates { left_radps: radps, right_radps: radps });
        for i in 0..50 {
            assert!(push(&mut h, rates(33.0)).is_ok(), "{name} {scalar:?}: sample {i} refused");
        }
        assert!(push(&mut h, rates(1e41)).is_err(), "{name} {scalar:?}: the glitch accepted");
        // The step after it holds half the glitch's rate (a trapezoid).
        assert!(push(&mut h, rates(33.0)).is_err(), "{name} {scalar:?}: the step after it accepted");
        for i in 0..300 {
            let pushed = push(&mut h, rates(33.0));
            assert!(pushed.is_ok(), "{name} {scalar:?}: sample {i} after the glitch refused: {pushed:?}");
            if i % 10 == 5 {
                let velocity = GnssVelocity { east_mps: 10.0, north_mps: 0.0, sigma_mps: 0.05 };
                h.stamp_ns -= 10_000_000;
                let pushed = push(&mut h, Measurement::GnssVelocity(velocity));
                assert!(
                    pushed.is_ok(),
                    "{name} {scalar:?}: velocity {i} after the glitch refused: {pushed:?}"
                );
            }
        }
    }
}
