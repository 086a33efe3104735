"""Write the u-blox fixes of gnss_ublox_fix.csv as NMEA 0183 (GGA + RMC, correct checksums).

    python3 tests/data/comma2k19/make_nmea.py      # writes tests/data/comma2k19/gnss_ublox.nmea

Standard library only. One epoch per CSV row, stamped with its UTC time (`utc_ms`, to the
millisecond: `hhmmss.sss`), RMC first then GGA, as u-blox receivers order them:

- RMC: status A, position, speed over ground (`speed_mps` in knots, 5 decimals), course over
  ground (`bearing_deg`, degrees true, clockwise from north), the UTC date, mode A.
- GGA: fix quality 1, satellites unknown (empty), HDOP 1.0 (the CSV has none: the reader's
  sigma is then HDOP times the configured `gnss_position_sigma_m`, i.e. that sigma), altitude
  `alt_m` with a geoid separation of 0.0 (so the height read back is `alt_m`).

Latitude and longitude are written as degrees and minutes with 7 decimals of a minute
(1.8e-9 degree), far below the CSV's 1e-7 degree. The boot-clock column `t_boot_s` is not
written: NMEA carries UTC only, and the clock offset to the candump log is what `wsnav-cli run
--can ... --nmea ...` estimates.
"""

import csv
import datetime
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
KNOT_MPS = 1852.0 / 3600.0


def sentence(body: str) -> str:
    check = 0
    for b in body.encode("ascii"):
        check ^= b
    return f"${body}*{check:02X}"


def angle(value: float, degree_digits: int, positive: str, negative: str) -> str:
    hemisphere = positive if value >= 0 else negative
    a = abs(value)
    degrees = int(a)
    minutes = (a - degrees) * 60.0
    if round(minutes, 7) >= 60.0:
        degrees, minutes = degrees + 1, 0.0
    return f"{degrees:0{degree_digits}d}{minutes:010.7f},{hemisphere}"


def main() -> None:
    lines = []
    with open(HERE / "gnss_ublox_fix.csv", newline="") as f:
        for row in csv.DictReader(f):
            utc = datetime.datetime.fromtimestamp(int(row["utc_ms"]) / 1000.0, tz=datetime.timezone.utc)
            ms = int(row["utc_ms"]) % 1000
            time = f"{utc:%H%M%S}.{ms:03d}"
            date = f"{utc:%d%m%y}"
            lat = angle(float(row["lat_deg"]), 2, "N", "S")
            lon = angle(float(row["lon_deg"]), 3, "E", "W")
            knots = float(row["speed_mps"]) / KNOT_MPS
            course = float(row["bearing_deg"]) % 360.0
            lines.append(sentence(f"GPRMC,{time},A,{lat},{lon},{knots:.5f},{course:.4f},{date},,,A"))
            lines.append(sentence(f"GPGGA,{time},{lat},{lon},1,,1.0,{float(row['alt_m']):.3f},M,0.0,M,,"))
    (HERE / "gnss_ublox.nmea").write_bytes(("\r\n".join(lines) + "\r\n").encode("ascii"))


if __name__ == "__main__":
    main()
