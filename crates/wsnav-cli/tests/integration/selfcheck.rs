//! Issue 20, "no silent wrong answers, part 2", at the process boundary: a misconfigured car or
//! input is caught (an error naming the key and the value the data imply, exit 2), reported (a
//! warning naming the cause) or read right, and a correct setup says nothing. The RAV4 segment
//! (`tests/data/comma2k19/`, a candump + NMEA pair) for the inputs; for the car, simulated drives
//! as MCAP logs and one written as the RAV4 records (a candump through its DBC and NMEA: the RAV4
//! segment is a straight highway, on which the yaw checks have no turn to judge).
//! docs/hostile-input.md lists each case with its test.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::util::temp_path;
use crate::util::{cli, first_stamp_ns, s, segment, text};

/// The RAV4 config with `edit` applied, its DBC path made absolute.
fn rav4_config(name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let base = std::fs::read_to_string(segment("rav4.toml"))
        .unwrap()
        .replace("dbc = \"toyota_2017_pt.dbc\"", &format!("dbc = \"{}\"", s(&segment("toyota_2017_pt.dbc"))));
    let p = temp_path(name);
    std::fs::write(&p, edit(base)).unwrap();
    p
}

fn lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path).unwrap().lines().map(str::to_owned).collect()
}

fn write_lines(name: &str, lines: &[String]) -> PathBuf {
    let p = temp_path(name);
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

/// `run` on a candump + NMEA pair with extra arguments: (exit code, stdout, stderr).
fn run_pair(can: &Path, nmea: &Path, config: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let mut args = vec!["run", "--can", s(can), "--nmea", s(nmea), "--config", s(config)];
    args.extend_from_slice(extra);
    let o = cli(&args);
    let (out, err) = text(&o);
    (o.status.code(), out, err)
}

fn warning<'a>(err: &'a str, needles: &[&str]) -> &'a str {
    err.lines()
        .find(|l| l.starts_with("warning:") && needles.iter().all(|n| l.contains(n)))
        .unwrap_or_else(|| panic!("no warning with {needles:?} in:\n{err}"))
}

/// The clock line's offset (s) on stdout.
fn clock_offset(out: &str) -> f64 {
    let line = out
        .lines()
        .find(|l| l.starts_with("clock: GNSS time = wheel time "))
        .unwrap_or_else(|| panic!("{out}"));
    line["clock: GNSS time = wheel time ".len()..].split(' ').next().unwrap().parse().unwrap()
}

/// The last CSV row's (lat, lon).
fn last_position(csv: &Path) -> (f64, f64) {
    let t = std::fs::read_to_string(csv).unwrap();
    let header: Vec<&str> = t.lines().next().unwrap().split(',').collect();
    let row: Vec<&str> = t.lines().last().unwrap().split(',').collect();
    let column = |name: &str| -> f64 {
        let i = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} in {header:?}"));
        row[i].parse().unwrap()
    };
    (column("lat_deg"), column("lon_deg"))
}

fn metres(a: (f64, f64), b: (f64, f64)) -> f64 {
    let k = 111_195.0;
    ((a.0 - b.0) * k).hypot((a.1 - b.1) * k * a.0.to_radians().cos())
}

fn pair() -> (PathBuf, PathBuf, PathBuf) {
    (segment("raw_can_0aa_024.log"), segment("gnss_ublox.nmea"), rav4_config("sc-rav4.toml", |t| t))
}

// ---- the car ----

#[test]
fn wheel_speeds_in_km_h_read_as_m_s_stop_the_run_naming_the_key() {
    let (can, nmea, _) = pair();
    let config = rav4_config("sc-unit.toml", |t| t.replacen("[can]\n", "[can]\nspeed_unit = \"m/s\"\n", 1));
    let csv = temp_path("sc-unit.csv");
    let (code, _, err) = run_pair(&can, &nmea, &config, &["--csv", s(&csv)]);
    assert_eq!(code, Some(2), "{err}");
    for needle in
        ["the GNSS speed is 0.28", "(km/h read as m/s)", "[can] speed_unit = \"m/s\"", "nothing written"]
    {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    assert!(!csv.exists(), "nothing written");
}

/// The simulated garage drive (90 s) as an MCAP log.
fn garage() -> &'static PathBuf {
    static LOG: OnceLock<PathBuf> = OnceLock::new();
    LOG.get_or_init(|| {
        let log = temp_path("sc-garage.mcap");
        let o =
            cli(&["simulate", "--scenario", "garage", "--seed", "9", "--duration", "90", "--out", s(&log)]);
        assert!(o.status.success(), "{:?}", text(&o));
        log
    })
}

fn config(name: &str, toml: &str) -> PathBuf {
    let p = temp_path(name);
    std::fs::write(&p, toml).unwrap();
    p
}

#[test]
fn exchanged_wheels_and_a_track_far_off_stop_the_run_naming_the_key() {
    let swapped = config(
        "sc-swapped.toml",
        "[vehicle]\ntrack_m = 1.6\n[joints]\nleft = \"rear_right_wheel_joint\"\nright = \"rear_left_wheel_joint\"\n",
    );
    let o = cli(&["run", s(garage()), "--config", s(&swapped)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "rear_left and rear_right look exchanged: the wheel yaw rate is the GNSS course rate times -1.0"
        ),
        "{err}"
    );
    assert!(err.contains("exchange [joints] left = \"rear_right_wheel_joint\""), "{err}");
    // Not the gyro blamed: it agrees with the GNSS.
    assert!(!err.contains("gyro"), "{err}");
    let track = config("sc-track.toml", "[vehicle]\ntrack_m = 1.0\n");
    let o = cli(&["run", s(garage()), "--config", s(&track)]);
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("vehicle.track_m = 1 m, but the wheels imply an effective track of 1.6"), "{err}");
    assert!(err.contains("set vehicle.track_m = 1.6"), "{err}");
    // The correct setup: silent.
    let right = config("sc-right.toml", "[vehicle]\ntrack_m = 1.6\n");
    let o = cli(&["run", s(garage()), "--config", s(&right)]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("warning"), "{err}");
    assert!(out.contains("configuration check: GNSS/wheel speed 1.01"), "{out}");
}

// ---- the inputs ----

#[test]
fn can_fd_frames_on_a_classic_can_signal_are_skipped_and_counted() {
    let (can, nmea, config) = pair();
    let clean_csv = temp_path("sc-fd-clean.csv");
    let (code, _, err) = run_pair(&can, &nmea, &config, &["--csv", s(&clean_csv)]);
    assert_eq!(code, Some(0), "{err}");
    // The RAV4's correct setup: no warning, every filter.
    let (code, _, all) = run_pair(&can, &nmea, &config, &["--filter", "all"]);
    assert_eq!(code, Some(0), "{all}");
    assert!(!err.contains("warning") && !all.contains("warning"), "{err}{all}");
    // Another bus's CAN FD frames with the wheel speeds' identifier, 12 bytes of other data: read
    // as WHEEL_SPEEDS they gave -67 km/h.
    let mut l = lines(&can);
    let mut inserted = 0;
    for i in (50..l.len()).step_by(200).rev() {
        let stamp = l[i].split(' ').next().unwrap().to_owned();
        l.insert(i, format!("{stamp} can0 0AA##1000102030405060708090A0B"));
        inserted += 1;
    }
    let fd = write_lines("sc-fd.log", &l);
    let csv = temp_path("sc-fd.csv");
    let (code, out, err) = run_pair(&fd, &nmea, &config, &["--csv", s(&csv)]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains(&format!("sc-fd.log: {inserted} (CAN FD frame on a classic-CAN message)")), "{out}");
    assert!(
        err.contains("is a CAN FD frame (12 data bytes) but WHEEL_SPEEDS is a classic-CAN message"),
        "{err}"
    );
    let d = metres(last_position(&csv), last_position(&clean_csv));
    assert!(d < 0.1, "ends {d:.3} m from the clean run");
}

#[test]
fn a_time_offset_far_from_the_estimate_warns_and_one_without_overlap_is_an_error() {
    let (can, nmea, config) = pair();
    let (_, out, _) = run_pair(&can, &nmea, &config, &[]);
    let estimate = clock_offset(&out);
    let off = format!("{:.3}", estimate + 1.0);
    let (code, _, err) = run_pair(&can, &nmea, &config, &["--time-offset", &off]);
    assert_eq!(code, Some(0), "{err}");
    warning(
        &err,
        &[&format!("--time-offset {off} is 1.000 s from the offset the wheel and GNSS speeds say")],
    );
    warning(&err, &["GNSS fixes were gated"]);
    // A small difference (a receiver's latency) is not named.
    let near = format!("{:.3}", estimate + 0.05);
    let (_, _, err) = run_pair(&can, &nmea, &config, &["--time-offset", &near]);
    assert!(!err.contains("from the offset the wheel and GNSS speeds say"), "{err}");
    let none = format!("{:.3}", estimate - 100.0);
    let (code, _, err) = run_pair(&can, &nmea, &config, &["--time-offset", &none]);
    assert_ne!(code, Some(0), "{err}");
    assert!(err.contains("the streams do not overlap; the speeds say"), "{err}");
}

#[test]
fn a_pair_overlapping_by_15_s_is_refused_not_aligned_wrong() {
    let (can, nmea, config) = pair();
    // The candump's first 30 s, the NMEA's last 45 s: 15 s in common.
    let first = |l: &String| l[1..l.find(')').unwrap()].parse::<f64>().unwrap();
    let c: Vec<String> = lines(&can).into_iter().filter(|l| first(l) < 46_438.6).collect();
    let n: Vec<String> =
        lines(&nmea).into_iter().filter(|l| l.split(',').nth(1).is_some_and(|t| t >= "161503")).collect();
    let (c, n) = (write_lines("sc-part.log", &c), write_lines("sc-part.nmea", &n));
    let (code, _, err) = run_pair(&c, &n, &config, &[]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("wheel and GNSS speed do not line up"), "{err}");
    assert!(err.contains("overlap by less than the 20 s needed"), "{err}");
}

/// An NMEA sentence with its checksum made again.
fn resum(line: &str, from: &str, to: &str) -> String {
    let body = &line[1..line.find('*').unwrap()];
    wsnav_io::nmea::sentence(&body.replacen(from, to, 1))
}

#[test]
fn a_bad_rmc_date_is_skipped_and_a_week_rollover_corrected() {
    let (can, nmea, config) = pair();
    let (_, out, _) = run_pair(&can, &nmea, &config, &[]);
    let estimate = clock_offset(&out);
    let mut l = lines(&nmea);
    let i = l.iter().enumerate().filter(|(_, l)| l.starts_with("$GPRMC")).nth(250).unwrap().0;
    l[i] = resum(&l[i], ",020818,", ",030818,");
    let bad = write_lines("sc-date.nmea", &l);
    let (code, out, err) = run_pair(&can, &bad, &config, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("sc-date.nmea: 1 (RMC date unlike its neighbours')"), "{out}");
    assert!((clock_offset(&out) - estimate).abs() < 0.01, "{out}");
    // 1024 weeks back: 2018-08-02 written as 1998-12-17.
    let rolled: Vec<String> = lines(&nmea)
        .iter()
        .map(|l| if l.starts_with("$GPRMC") { resum(l, ",020818,", ",171298,") } else { l.clone() })
        .collect();
    let rolled = write_lines("sc-rollover.nmea", &rolled);
    let csv = temp_path("sc-rollover.csv");
    let (code, _, err) = run_pair(&can, &rolled, &config, &["--csv", s(&csv)]);
    assert_eq!(code, Some(0), "{err}");
    warning(&err, &["the NMEA dates begin on 1998-12-17", "GPS week rollover", "stamped from 2018-08-02 on"]);
    let first_stamp = first_stamp_ns(&csv);
    assert!((first_stamp as f64 * 1e-9 - 1_533_226_488.0).abs() < 60.0, "{first_stamp}");
}

#[test]
fn one_hz_nmea_is_aligned() {
    let (can, nmea, config) = pair();
    let (_, out, _) = run_pair(&can, &nmea, &config, &[]);
    let estimate = clock_offset(&out);
    // The first epoch of each second (GGA and RMC).
    let mut seen = std::collections::BTreeSet::new();
    let l: Vec<String> = lines(&nmea)
        .into_iter()
        .filter(|l| {
            let f: Vec<&str> = l.split(',').collect();
            seen.insert((f[1].split('.').next().unwrap().to_owned(), f[0].to_owned()))
        })
        .collect();
    assert!(l.len() < 130, "{}", l.len());
    let slow = write_lines("sc-1hz.nmea", &l);
    let (code, out, err) = run_pair(&can, &slow, &config, &[]);
    assert_eq!(code, Some(0), "{err}");
    let got = clock_offset(&out);
    assert!((got - estimate).abs() < 0.05, "1 Hz: {got} against 10 Hz {estimate}");
}

#[test]
fn a_candump_clock_that_restarts_is_reported_with_or_without_an_offset() {
    let (can, nmea, config) = pair();
    let (_, out, _) = run_pair(&can, &nmea, &config, &[]);
    let estimate = clock_offset(&out);
    // From 30 s on the boot clock starts again at 12 s.
    let l: Vec<String> = lines(&can)
        .into_iter()
        .map(|l| {
            let t: f64 = l[1..l.find(')').unwrap()].parse().unwrap();
            if t >= 46_438.6 { format!("({:.6}){}", t - 46_426.6, &l[l.find(')').unwrap() + 1..]) } else { l }
        })
        .collect();
    let reset = write_lines("sc-reset.log", &l);
    let (code, _, err) = run_pair(&reset, &nmea, &config, &[]);
    assert_ne!(code, Some(0), "{err}");
    assert!(err.contains("own clock jumps back at line"), "{err}");
    let (code, _, err) = run_pair(&reset, &nmea, &config, &["--time-offset", &format!("{estimate:.3}")]);
    assert_eq!(code, Some(0), "{err}");
    warning(
        &err,
        &["sc-reset.log: the log's own clock jumps back at line", "s back)", "split the log there"],
    );
}

// ---- a simulated car on CAN (candump + NMEA through the RAV4's DBC) ----

/// Put `raw` into a big-endian (Motorola, `@0`) DBC signal of `len` bits whose most significant
/// bit is DBC bit `start`.
fn put_motorola(frame: &mut [u8; 8], start: usize, len: usize, raw: u64) {
    let mut pos = start;
    for i in (0..len).rev() {
        let bit = (raw >> i) & 1;
        frame[pos / 8] |= u8::try_from(bit).unwrap() << (pos % 8);
        if i > 0 {
            pos = if pos.is_multiple_of(8) { pos + 15 } else { pos - 1 };
        }
    }
}

fn candump_line(t_s: f64, id: u32, frame: [u8; 8]) -> String {
    let data = u64::from_be_bytes(frame);
    format!("({t_s:.6}) can0 {id:03X}#{data:016X}")
}

/// `[deg][min].7 decimals,hemisphere`, as a u-blox receiver writes latitude and longitude.
fn nmea_angle(value: f64, degree_digits: usize, positive: char, negative: char) -> String {
    let a = value.abs();
    let degrees = a.trunc();
    let minutes = (a - degrees) * 60.0;
    format!(
        "{:0w$}{minutes:010.7},{}",
        degrees as u32,
        if value >= 0.0 { positive } else { negative },
        w = degree_digits
    )
}

/// A simulated drive as the RAV4 records one: a candump on its boot clock (WHEEL_SPEEDS at
/// 100 Hz, the four wheels in km/h as the ABS reports them, omega times one nominal radius;
/// the front wheels' from the truth with a 2.7 m wheelbase; KINEMATICS.YAW_RATE from the
/// simulated gyro) and an NMEA file in UTC (RMC + GGA at the GNSS rate). With its config: the
/// car's track and the nominal radius, the RAV4's `[can]` mapping.
struct CanCar {
    can: PathBuf,
    nmea: PathBuf,
    config: String,
}

fn can_car(name: &str, scenario: &str, seed: u64, duration_s: f64) -> CanCar {
    use wsnav_core::measurement::Measurement;
    let scenario = wsnav_sim::Scenario::from_name(scenario).unwrap();
    let mut sim = wsnav_sim::SimConfig::new(scenario, seed);
    sim.duration_s = duration_s;
    let drive = wsnav_sim::simulate(sim).unwrap();
    let v = drive.config.vehicle;
    let nominal = 0.31;
    let (half, wheelbase) = (0.5 * v.track_m, 2.7);
    let boot = |stamp_ns: i64| (stamp_ns - drive.config.start_ns) as f64 * 1e-9 + 1000.0;
    let kmh = |x: f64| ((x * 3.6 + 67.67) / 0.01).round().clamp(0.0, 32767.0) as u64;
    let mut can: Vec<(i64, String)> = Vec::new();
    for t in &drive.truth {
        let (u, r) = (t.speed_mps, t.yaw_rate_radps);
        // Over the ground at each wheel; the ABS's speed is the wheel's turn times its nominal.
        let rl = (u - r * half) * nominal / t.radius_left_m;
        let rr = (u + r * half) * nominal / t.radius_right_m;
        let fl = (u - r * half).hypot(r * wheelbase) * nominal / v.radius_left_m;
        let fr = (u + r * half).hypot(r * wheelbase) * nominal / v.radius_right_m;
        let mut f = [0u8; 8];
        put_motorola(&mut f, 6, 15, kmh(fr));
        put_motorola(&mut f, 22, 15, kmh(fl));
        put_motorola(&mut f, 38, 15, kmh(rr));
        put_motorola(&mut f, 54, 15, kmh(rl));
        can.push((t.stamp_ns, candump_line(boot(t.stamp_ns), 0xAA, f)));
    }
    let mut velocity = std::collections::HashMap::new();
    for m in &drive.measurements {
        match m.value {
            Measurement::Gyro { yaw_rate_radps } => {
                let mut f = [0u8; 8];
                let raw = ((yaw_rate_radps.to_degrees() + 125.0) / 0.244).round().clamp(0.0, 1023.0) as u64;
                put_motorola(&mut f, 1, 10, raw);
                put_motorola(&mut f, 17, 10, 512);
                put_motorola(&mut f, 33, 10, 512);
                can.push((m.stamp_ns + 1, candump_line(boot(m.stamp_ns), 0x24, f)));
            }
            Measurement::GnssVelocity(g) => {
                velocity.insert(m.stamp_ns, g);
            }
            _ => {}
        }
    }
    can.sort_by_key(|(t, _)| *t);
    let mut nmea = Vec::new();
    for m in &drive.measurements {
        let Measurement::GnssFix(fix) = m.value else { continue };
        let Some(g) = velocity.get(&m.stamp_ns) else { continue };
        let (secs, ms) =
            (m.stamp_ns.div_euclid(1_000_000_000), m.stamp_ns.rem_euclid(1_000_000_000) / 1_000_000);
        let day = secs.div_euclid(86_400);
        let tod = secs.rem_euclid(86_400);
        let time = format!("{:02}{:02}{:02}.{ms:03}", tod / 3600, tod / 60 % 60, tod % 60);
        let ymd = wsnav_io::nmea::civil_date(day);
        let date = format!("{}{}{}", &ymd[8..10], &ymd[5..7], &ymd[2..4]);
        let p = fix.position;
        let (lat, lon) = (nmea_angle(p.lat_deg, 2, 'N', 'S'), nmea_angle(p.lon_deg, 3, 'E', 'W'));
        let knots = g.east_mps.hypot(g.north_mps) / (1852.0 / 3600.0);
        let course = g.east_mps.atan2(g.north_mps).to_degrees().rem_euclid(360.0);
        nmea.push(wsnav_io::nmea::sentence(&format!(
            "GPRMC,{time},A,{lat},{lon},{knots:.5},{course:.4},{date},,,A"
        )));
        nmea.push(wsnav_io::nmea::sentence(&format!(
            "GPGGA,{time},{lat},{lon},1,,1.0,{:.3},M,0.0,M,,",
            p.alt_m
        )));
    }
    let can_path = write_lines(&format!("{name}.log"), &can.into_iter().map(|(_, l)| l).collect::<Vec<_>>());
    let nmea_path = write_lines(&format!("{name}.nmea"), &nmea);
    let config = format!(
        "[vehicle]\ntrack_m = {}\nwheel_radius_m = {nominal}\nantenna_m = [{}, {}]\n\n[tuning]\nwheel_tick_rad = 0.0\n\n\
         [can]\ndbc = \"{}\"\nbus = \"can0\"\nrear_left = \"WHEEL_SPEEDS.WHEEL_SPEED_RL\"\n\
         rear_right = \"WHEEL_SPEEDS.WHEEL_SPEED_RR\"\nyaw_rate = \"KINEMATICS.YAW_RATE\"\n",
        v.track_m,
        v.antenna_m[0],
        v.antenna_m[1],
        s(&segment("toyota_2017_pt.dbc"))
    );
    CanCar { can: can_path, nmea: nmea_path, config }
}

/// The check's effective over configured track on stdout.
fn track_ratio(out: &str) -> f64 {
    let key = "effective/configured track ";
    let at = out.find(key).unwrap_or_else(|| panic!("no track ratio in {out}")) + key.len();
    out[at..].split(' ').next().unwrap().parse().unwrap()
}

/// A simulated town drive (150 s) on CAN.
fn garage_on_can() -> &'static CanCar {
    static CAR: OnceLock<CanCar> = OnceLock::new();
    CAR.get_or_init(|| can_car("sc-can-town", "town", 11, 150.0))
}

/// Run the CAN car with its config edited by `edit`.
fn run_can_car(
    car: &CanCar,
    name: &str,
    edit: impl Fn(&str) -> String,
    extra: &[&str],
) -> (Option<i32>, String, String) {
    let c = config(name, &edit(&car.config));
    run_pair(&car.can, &car.nmea, &c, extra)
}

fn exchange(t: &str, a: &str, b: &str) -> String {
    t.replace(a, "\u{0}").replace(b, a).replace('\u{0}', b)
}

fn without_gyro(t: &str) -> String {
    t.lines().filter(|l| !l.starts_with("yaw_rate")).collect::<Vec<_>>().join("\n") + "\n"
}

#[test]
fn a_simulated_car_on_can_reads_right_and_says_nothing() {
    let car = garage_on_can();
    for (name, edit) in
        [("sc-can-right", (str::to_owned) as fn(&str) -> String), ("sc-can-right-ng", without_gyro)]
    {
        let (code, out, err) = run_can_car(car, &format!("{name}.toml"), edit, &[]);
        assert_eq!(code, Some(0), "{err}");
        let unexpected: Vec<&str> = err
            .lines()
            .filter(|l| {
                l.starts_with("warning:")
                    && !l.contains("no gyro samples")
                    && !l.contains("no estimates for the first")
            })
            .collect();
        assert!(unexpected.is_empty(), "{name}: {err}");
        assert!(out.contains("GNSS fixes used"), "{out}");
        assert!((track_ratio(&out) - 1.0).abs() < 0.01, "{name}: {out}");
    }
}

#[test]
fn exchanged_rear_signals_in_can_stop_the_run_with_or_without_the_cars_yaw_rate() {
    let car = garage_on_can();
    let swap = |t: &str| exchange(t, "WHEEL_SPEED_RL", "WHEEL_SPEED_RR");
    for (name, edit) in [
        ("sc-can-swapped", Box::new(swap) as Box<dyn Fn(&str) -> String>),
        ("sc-can-swapped-ng", Box::new(move |t| without_gyro(&swap(t)))),
    ] {
        let (code, _, err) = run_can_car(car, &format!("{name}.toml"), edit, &[]);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(
            err.contains("rear_left and rear_right look exchanged: the wheel yaw rate is the GNSS course rate times -1.0")
                || err.contains("rear_left and rear_right look exchanged: the wheel yaw rate is the GNSS course rate times -0.9"),
            "{name}: {err}"
        );
        assert!(
            err.contains("exchange [can] rear_left = \"WHEEL_SPEEDS.WHEEL_SPEED_RR\" and rear_right = \"WHEEL_SPEEDS.WHEEL_SPEED_RL\""),
            "{name}: {err}"
        );
        // The car's yaw rate is not blamed: it agrees with the GNSS.
        assert!(!err.contains("gyro"), "{name}: {err}");
    }
    // The gyro filter (which once declared the correct yaw rate faulty and followed the
    // mirrored wheels): the same error.
    let (code, _, err) = run_can_car(car, "sc-can-swapped-gyro.toml", swap, &["--filter", "gyro"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("the gyro filter's check") && err.contains("rear_left and rear_right look exchanged"),
        "{err}"
    );
    assert!(!err.contains("faulty"), "{err}");
}

#[test]
fn a_track_far_from_the_cars_on_can_stops_the_run_and_one_a_little_off_is_followed() {
    let car = garage_on_can();
    let (code, _, err) =
        run_can_car(car, "sc-can-track.toml", |t| t.replacen("track_m = 1.6", "track_m = 1.0", 1), &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("vehicle.track_m = 1 m, but the wheels imply an effective track of 1.6"), "{err}");
    assert!(err.contains("set vehicle.track_m = 1.6"), "{err}");
    // The gyro is not blamed.
    assert!(!err.contains("gyro"), "{err}");
    // 15 % under the car's (1.36 m): a warning naming the key and the data's track, which the
    // filter takes.
    let (code, _, err) =
        run_can_car(car, "sc-can-track136.toml", |t| t.replacen("track_m = 1.6", "track_m = 1.36", 1), &[]);
    assert_eq!(code, Some(0), "{err}");
    warning(
        &err,
        &[
            "vehicle.track_m = 1.36 m, but the wheels imply an effective track of 1.60 m",
            "+18 %",
            "the filter takes 1.60 m",
        ],
    );
    assert!(!err.contains("gyro"), "{err}");
    // A spec-sheet track above the effective one, as tyre scrub makes it on real cars (the
    // effective track 4-10 % under the nominal): no warning.
    for nominal in ["1.67", "1.78"] {
        let (code, out, err) = run_can_car(
            car,
            "sc-can-scrub.toml",
            |t| t.replacen("track_m = 1.6", &format!("track_m = {nominal}"), 1),
            &[],
        );
        assert_eq!(code, Some(0), "{err}");
        assert!(!err.contains("track"), "{nominal}: {err}");
        let ratio = track_ratio(&out);
        let want = 1.6 / nominal.parse::<f64>().unwrap();
        assert!((ratio - want).abs() < 0.01, "{nominal}: {ratio} against {want}");
    }
}

/// The front wheels' signals mapped as the rear ones: their difference gives the yaw rate as
/// well and their mean speed differs from the rear axle's only in tight turns, so the check
/// cannot tell (docs/hostile-input.md). On the RAV4's straight segment the run says nothing
/// about it; with the car's yaw rate the fused filter ends about as close as the right mapping
/// (a 20 s outage: 0.89 m against 0.64 m). Without a gyro it does not (7.5 m against 0.45 m),
/// which is what the docs say.
#[test]
fn the_front_wheels_as_the_rear_ones_cannot_be_told_and_the_cars_yaw_rate_keeps_it_close() {
    let (can, nmea, right) = pair();
    let front = rav4_config("sc-front.toml", |t| {
        t.replace("WHEEL_SPEED_RL", "WHEEL_SPEED_FL").replace("WHEEL_SPEED_RR", "WHEEL_SPEED_FR")
    });
    let outage = ["--gnss-outage", "40:60"];
    let error = |out: &str| {
        let line =
            out.lines().find(|l| l.starts_with("Position Error (m)")).unwrap_or_else(|| panic!("{out}"));
        line.split_whitespace().nth(3).unwrap().parse::<f64>().unwrap()
    };
    let (code, out, err) = run_pair(&can, &nmea, &right, &outage);
    assert_eq!(code, Some(0), "{err}");
    let right_m = error(&out);
    let (code, out, err) = run_pair(&can, &nmea, &front, &outage);
    assert_eq!(code, Some(0), "{err}");
    assert!(!err.contains("warning"), "{err}");
    let front_m = error(&out);
    println!("RAV4, 20 s outage: front wheels as rear {front_m:.2} m, rear {right_m:.2} m");
    assert!(front_m < 2.0 * right_m + 0.5, "{front_m} against {right_m}");
}

// ---- warm starts and tyres ----

/// A simulated garage drive as an MCAP log (and its truth).
fn garage_log(name: &str, seed: &str, duration: &str) -> (PathBuf, PathBuf) {
    let (log, truth) = (temp_path(&format!("{name}.mcap")), temp_path(&format!("{name}-truth.csv")));
    let o = cli(&[
        "simulate",
        "--scenario",
        "garage",
        "--seed",
        seed,
        "--duration",
        duration,
        "--out",
        s(&log),
        "--truth",
        s(&truth),
    ]);
    assert!(o.status.success(), "{:?}", text(&o));
    (log, truth)
}

fn position_error(out: &str) -> f64 {
    let line = out.lines().find(|l| l.starts_with("Position Error (m)")).unwrap_or_else(|| panic!("{out}"));
    line.split_whitespace().nth(3).unwrap().parse().unwrap()
}

#[test]
fn another_cars_calibration_is_dropped_with_a_warning_and_the_drive_ends_as_a_cold_one() {
    let (yesterday, _) = garage_log("sc-yesterday", "301", "120");
    let (today, truth) = garage_log("sc-today", "30", "150");
    let own = temp_path("sc-own.json");
    let o = cli(&["run", s(&yesterday), "--calibration-out", s(&own)]);
    assert!(o.status.success(), "{:?}", text(&o));
    let c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&own).unwrap()).unwrap();
    let (right, left) = (c["radius_right_m"].as_f64().unwrap(), c["radius_left_m"].as_f64().unwrap());
    let with = |name: &str, r: f64, l: f64| {
        let mut v = c.clone();
        v["radius_right_m"] = r.into();
        v["radius_left_m"] = l.into();
        let p = temp_path(name);
        std::fs::write(&p, v.to_string()).unwrap();
        p
    };
    // The same model's car, its differential reversed (the same mean radius, no vehicle ids),
    // and one whose radii are 10 % larger.
    let reversed = with("sc-reversed.json", left, right);
    let larger = with("sc-larger.json", 1.1 * right, 1.1 * left);
    let outage = ["--gnss-outage", "60:-5", "--truth", s(&truth)];
    let run = |extra: &[&str]| {
        let mut args = vec!["run", s(&today)];
        args.extend_from_slice(&outage);
        args.extend_from_slice(extra);
        let o = cli(&args);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        (position_error(&out), err)
    };
    let (cold_m, err) = run(&[]);
    assert!(!err.contains("warning"), "{err}");
    let (own_m, err) = run(&["--calibration-in", s(&own)]);
    assert!(!err.contains("warning"), "its own calibration: {err}");
    for (cal, needle) in [
        (&reversed, "its relative radius difference (right - left) / mean is -0.00"),
        (&larger, "its mean rear radius is 0.34"),
    ] {
        let (m, err) = run(&["--calibration-in", s(cal)]);
        let w = warning(&err, &["the calibration it started from disagrees with the GNSS", needle]);
        assert!(
            w.contains("another car's calibration, or a tyre changed; dropped, the filter started cold"),
            "{w}"
        );
        println!("{}: {m:.2} m against cold {cold_m:.2} m, own {own_m:.2} m", cal.display());
        assert!(m < 1.5 * cold_m + 0.5, "{}: {m} m against cold {cold_m} m", cal.display());
    }
}

#[test]
fn a_tyre_changed_at_a_stop_is_an_event_and_learnt_again() {
    // Stop and go; after 750 s, at the first standstill, the right tyre is changed for one 2 %
    // larger (+6.3 mm): beyond the filter's gate on the GNSS speed.
    let sim = |name: &str, change: Option<&str>| {
        let (log, truth) = (temp_path(&format!("{name}.mcap")), temp_path(&format!("{name}-truth.csv")));
        let mut args = vec![
            "simulate",
            "--scenario",
            "stop-and-go",
            "--seed",
            "3",
            "--duration",
            "1100",
            "--out",
            s(&log),
        ];
        args.extend(["--truth", s(&truth)]);
        if let Some(c) = change {
            args.extend(["--tyre-change", c]);
        }
        let o = cli(&args);
        assert!(o.status.success(), "{:?}", text(&o));
        (log, truth)
    };
    let mut errors = Vec::new();
    for (name, change) in [("sc-changed", Some("right:750:6.3")), ("sc-unchanged", None)] {
        let (log, truth) = sim(name, change);
        let events = temp_path(&format!("{name}.jsonl"));
        let o =
            cli(&["run", s(&log), "--events", s(&events), "--gnss-outage", "900:-5", "--truth", s(&truth)]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        let changed: Vec<serde_json::Value> = std::fs::read_to_string(&events)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .filter(|e: &serde_json::Value| e["kind"] == "tyre_changed")
            .collect();
        if change.is_some() {
            assert_eq!(changed.len(), 1, "{changed:?}");
            assert_eq!(changed[0]["wheel"], "rear_right");
            let mm = changed[0]["radius_change_m"].as_f64().unwrap() * 1e3;
            assert!((mm - 6.3).abs() < 1.0, "{mm} mm");
            warning(&err, &["the radii stepped across a standstill", "a tyre changed?"]);
        } else {
            assert!(changed.is_empty(), "{changed:?}");
            assert!(!err.contains("standstill"), "{err}");
        }
        errors.push(position_error(&out));
    }
    // The outage after the change ends about as close as the same drive's without it.
    println!("195 s outage: {:.2} m with the change, {:.2} m without", errors[0], errors[1]);
    assert!(errors[0] < 1.5 * errors[1] + 2.0, "{errors:?}");
}

#[test]
fn a_tyre_monitor_still_learning_and_a_puncture_after_the_drive_are_said() {
    let events = temp_path("sc-learning.jsonl");
    let o = cli(&["run", s(garage()), "--events", s(&events)]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    warning(
        &err,
        &["the tyre monitor was still learning its baseline at the end of the drive (90 s", "no tyre event"],
    );
    // Without --events nothing is said about the monitor.
    let o = cli(&["run", s(garage())]);
    assert!(!text(&o).1.contains("tyre monitor"), "{:?}", text(&o));
    let log = temp_path("sc-late-puncture.mcap");
    let o = cli(&[
        "simulate",
        "--scenario",
        "garage",
        "--duration",
        "90",
        "--puncture",
        "left:120:30:1",
        "--out",
        s(&log),
    ]);
    let (_, err) = text(&o);
    assert!(o.status.success(), "{err}");
    warning(&err, &["the puncture starts at 120 s, after the drive ends (90 s): the drive has none"]);
}

/// The sweep runs the whole log once with GNSS throughout before its outages: the configuration
/// check stops it with `run`'s error (naming the config's keys, though the outages run on a copy
/// in memory) and its warnings are said.
#[test]
fn the_sweep_is_checked_as_run_is() {
    let car = garage_on_can();
    let sweep = |name: &str, edit: &dyn Fn(&str) -> String| {
        let c = config(name, &edit(&car.config));
        let o = cli(&[
            "sweep",
            "--can",
            s(&car.can),
            "--nmea",
            s(&car.nmea),
            "--config",
            s(&c),
            "--outage",
            "10",
            "--jobs",
            "2",
        ]);
        let (out, err) = text(&o);
        (o.status.code(), out, err)
    };
    let (code, out, err) = sweep("sc-sweep-right.toml", &str::to_owned);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("10 s outages"), "{out}");
    assert!(!err.contains("track") && !err.contains("exchanged"), "{err}");
    let (code, _, err) = sweep("sc-sweep-swapped.toml", &|t| exchange(t, "WHEEL_SPEED_RL", "WHEEL_SPEED_RR"));
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("rear_left and rear_right look exchanged"), "{err}");
    assert!(err.contains("exchange [can] rear_left = \"WHEEL_SPEEDS.WHEEL_SPEED_RR\""), "{err}");
    let (code, _, err) = sweep("sc-sweep-track.toml", &|t| t.replacen("track_m = 1.6", "track_m = 1.36", 1));
    assert_eq!(code, Some(0), "{err}");
    warning(&err, &["vehicle.track_m = 1.36 m, but the wheels imply an effective track of 1.60 m"]);
}
