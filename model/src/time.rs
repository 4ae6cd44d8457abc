//! Epochs (UTC), sidereal time and a low-precision solar ephemeris.
//!
//! # Time scale
//!
//! An [`Epoch`] is an instant on the **UTC** time scale, stored as the Modified Julian
//! Day number of the UTC calendar day (`MJD = JD − 2 400 000.5`, an integer at 0 h) plus
//! the seconds elapsed since 0 h UTC of that day, in `[0, 86 400)`.  Leap seconds are
//! ignored: every day is taken to have 86 400 s, so [`Epoch::plus_seconds`] is plain
//! arithmetic on a uniform UTC-like scale.  Over a simulation of a few days this costs at
//! most one second, far below the accuracy of the atmosphere model.
//!
//! Where a formula needs UT1 (sidereal time) or TT/TDB (solar ephemeris) the UTC value is
//! used directly: |UT1 − UTC| < 0.9 s gives < 7·10⁻⁵ rad in GMST, and TT − UTC ≈ 69 s
//! moves the Sun by < 0.001°, both negligible for the swarm simulator.

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;

/// Seconds in a (UTC, leap-second-free) day.
pub const SECONDS_PER_DAY: f64 = 86_400.0;

/// Julian date of the J2000.0 epoch (2000-01-01 12:00 TT; used here on the UTC scale).
pub const JD_J2000: f64 = 2_451_545.0;

/// Offset between the Julian date and the Modified Julian Date: `JD = MJD + 2 400 000.5`.
pub const MJD_OFFSET: f64 = 2_400_000.5;

/// MJD of the Unix epoch 1970-01-01.
const MJD_UNIX_EPOCH: i64 = 40_587;

/// An instant in UTC (see the module docs for the conventions).
///
/// Stored as the MJD of the UTC day and the seconds of that day, which keeps
/// sub-microsecond resolution for any date instead of the ~40 µs a single `f64` Julian
/// date offers.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Epoch {
    /// Modified Julian Day number of the UTC calendar day (0 h UTC).
    mjd: i64,
    /// Seconds since 0 h UTC of that day, in `[0, 86 400)`.
    sod: f64,
}

impl Epoch {
    /// Parses an RFC 3339 timestamp, e.g. `"2020-03-20T00:00:00Z"`,
    /// `"2020-03-20T12:34:56.789Z"` or `"2020-03-20T15:00:00+03:00"`.
    ///
    /// Grammar (RFC 3339 §5.6): `YYYY-MM-DD` `T` `hh:mm:ss` [`.` digits] (`Z` | `±hh:mm`).
    /// `t`/`z` in lower case and a single space instead of `T` (RFC 3339 §5.6 note) are
    /// accepted; surrounding whitespace is trimmed.  A leap second `23:59:60` is accepted
    /// and folded into the next day's `00:00:00` (leap seconds are not modelled).  The time
    /// zone designator is mandatory.  The result is converted to UTC.
    ///
    /// # Errors
    /// A message naming the offending part for anything else (bad syntax, month 13,
    /// 30 February, hour 24, missing zone, ...).
    pub fn parse(s: &str) -> Result<Epoch, String> {
        let fail = |why: &str| Err(format!("invalid RFC 3339 timestamp {s:?}: {why}"));
        let t = s.trim();
        let b = t.as_bytes();
        if b.len() < 20 {
            return fail("too short, expected e.g. 2020-03-20T00:00:00Z");
        }
        if !b.is_ascii() {
            return fail("non-ASCII characters");
        }
        let num = |from: usize, len: usize| -> Option<i64> {
            let part = &t[from..from + len];
            if part.bytes().all(|c| c.is_ascii_digit()) {
                part.parse().ok()
            } else {
                None
            }
        };
        let (Some(year), Some(month), Some(day)) = (num(0, 4), num(5, 2), num(8, 2)) else {
            return fail("date must be YYYY-MM-DD with digits");
        };
        if b[4] != b'-' || b[7] != b'-' {
            return fail("date must be YYYY-MM-DD");
        }
        if !matches!(b[10], b'T' | b't' | b' ') {
            return fail("expected 'T' between date and time");
        }
        let (Some(hour), Some(minute), Some(second)) = (num(11, 2), num(14, 2), num(17, 2)) else {
            return fail("time must be hh:mm:ss with digits");
        };
        if b[13] != b':' || b[16] != b':' {
            return fail("time must be hh:mm:ss");
        }
        if !(1..=12).contains(&month) {
            return fail("month out of range 01..12");
        }
        if day < 1 || day > days_in_month(year, month) {
            return fail("day out of range for the month");
        }
        if hour > 23 {
            return fail("hour out of range 00..23");
        }
        if minute > 59 {
            return fail("minute out of range 00..59");
        }
        if second > 60 {
            return fail("second out of range 00..60");
        }
        // Optional fraction.
        let mut i = 19;
        let mut frac = 0.0;
        if b[i] == b'.' {
            let start = i + 1;
            let mut end = start;
            while end < b.len() && b[end].is_ascii_digit() {
                end += 1;
            }
            if end == start {
                return fail("'.' must be followed by digits");
            }
            frac = match format!("0.{}", &t[start..end]).parse::<f64>() {
                Ok(f) => f,
                Err(_) => return fail("bad fractional seconds"),
            };
            i = end;
        }
        // Zone designator.
        let offset_s = match &t[i..] {
            "Z" | "z" => 0,
            "" => return fail("missing time zone designator (Z or +hh:mm / -hh:mm)"),
            rest => {
                let rb = rest.as_bytes();
                if rb.len() != 6 || !matches!(rb[0], b'+' | b'-') || rb[3] != b':' {
                    return fail("time zone must be Z or +hh:mm / -hh:mm");
                }
                let (Some(oh), Some(om)) = (num(i + 1, 2), num(i + 4, 2)) else {
                    return fail("time zone offset must be digits");
                };
                if oh > 23 || om > 59 {
                    return fail("time zone offset out of range");
                }
                let sign = if rb[0] == b'-' { -1 } else { 1 };
                sign * (oh * 3600 + om * 60)
            }
        };
        let mjd = days_from_civil(year, month, day) + MJD_UNIX_EPOCH;
        let whole = hour * 3600 + minute * 60 + second - offset_s;
        Ok(Epoch::normalized(mjd, whole as f64 + frac))
    }

    /// Builds an epoch from a UTC calendar date and time of day (`second` may be
    /// fractional, any finite value; it is normalized, e.g. 86 400 s rolls to the next day).
    ///
    /// # Errors
    /// If the month or day is out of range, or hour/minute are out of 0..23 / 0..59.
    pub fn from_utc(
        year: i64,
        month: u32,
        day: u32,
        hour: u32,
        minute: u32,
        second: f64,
    ) -> Result<Epoch, String> {
        let (m, d) = (i64::from(month), i64::from(day));
        if !(1..=12).contains(&m) || d < 1 || d > days_in_month(year, m) {
            return Err(format!("invalid date {year:04}-{month:02}-{day:02}"));
        }
        if hour > 23 || minute > 59 {
            return Err(format!("invalid time {hour:02}:{minute:02}"));
        }
        let mjd = days_from_civil(year, m, d) + MJD_UNIX_EPOCH;
        Ok(Epoch::normalized(
            mjd,
            f64::from(hour * 3600 + minute * 60) + second,
        ))
    }

    /// The epoch at Julian date `jd` (UTC), `JD = MJD + 2 400 000.5`.
    pub fn from_julian_date(jd: f64) -> Epoch {
        let mjd = jd - MJD_OFFSET;
        let day = mjd.floor();
        Epoch::normalized(day as i64, (mjd - day) * SECONDS_PER_DAY)
    }

    /// Brings `sod` into `[0, 86 400)` by moving whole days into `mjd`.
    fn normalized(mut mjd: i64, mut sod: f64) -> Epoch {
        if !(0.0..SECONDS_PER_DAY).contains(&sod) {
            let days = (sod / SECONDS_PER_DAY).floor();
            mjd += days as i64;
            sod -= days * SECONDS_PER_DAY;
            // Rounding can leave sod == 86400 (or a tiny negative).
            if sod >= SECONDS_PER_DAY {
                sod -= SECONDS_PER_DAY;
                mjd += 1;
            } else if sod < 0.0 {
                sod += SECONDS_PER_DAY;
                mjd -= 1;
            }
        }
        Epoch { mjd, sod }
    }

    /// The epoch `dt` seconds later (earlier if negative): `t' = t + dt` on the uniform
    /// (leap-second-free) UTC scale of this module.
    pub fn plus_seconds(&self, dt: f64) -> Epoch {
        Epoch::normalized(self.mjd, self.sod + dt)
    }

    /// Seconds from `earlier` to `self` (`self − earlier`).
    pub fn seconds_since(&self, earlier: &Epoch) -> f64 {
        (self.mjd - earlier.mjd) as f64 * SECONDS_PER_DAY + (self.sod - earlier.sod)
    }

    /// Julian date, `JD = MJD + 2 400 000.5 + seconds_of_day / 86 400` (UTC).
    /// A single `f64` resolves about 40 µs; see [`Epoch::julian_date_0h`] for a split form.
    pub fn julian_date(&self) -> f64 {
        self.julian_date_0h() + self.sod / SECONDS_PER_DAY
    }

    /// Julian date at 0 h UTC of the current day (ends in .5).
    pub fn julian_date_0h(&self) -> f64 {
        self.mjd as f64 + MJD_OFFSET
    }

    /// Modified Julian Date `MJD = JD − 2 400 000.5` (UTC, fractional).
    pub fn mjd(&self) -> f64 {
        self.mjd as f64 + self.sod / SECONDS_PER_DAY
    }

    /// UTC calendar date `(year, month, day)` of the epoch.
    pub fn date(&self) -> (i64, u32, u32) {
        let (y, m, d) = civil_from_days(self.mjd - MJD_UNIX_EPOCH);
        (y, m as u32, d as u32)
    }

    /// Day of the year counted from 1: `1.0` is 0 h UTC on 1 January, `1.5` is noon on
    /// 1 January, `32.0` is 0 h on 1 February (fractional, the convention of the GOST
    /// atmosphere's day number `d`).
    pub fn day_of_year(&self) -> f64 {
        let (y, _, _) = civil_from_days(self.mjd - MJD_UNIX_EPOCH);
        let jan1 = days_from_civil(y, 1, 1) + MJD_UNIX_EPOCH;
        (self.mjd - jan1 + 1) as f64 + self.sod / SECONDS_PER_DAY
    }

    /// Seconds elapsed since 0 h UTC of the current day, in `[0, 86 400)`.
    pub fn seconds_of_day(&self) -> f64 {
        self.sod
    }

    /// Greenwich mean sidereal time at 0 h UT of the current day, radians in `[0, 2π)`
    /// (the `S` of GOST R 25645.166-2004). IAU 1982 (Aoki et al. 1982; Meeus, *Astronomical
    /// Algorithms*, eq. 12.2; Vallado eq. 3-45):
    ///
    /// `GMST₀ = 24110.54841 s + 8640184.812866 s·T + 0.093104 s·T² − 6.2·10⁻⁶ s·T³`,
    /// `T = (JD₀ − 2451545.0) / 36525`, with JD₀ the Julian date at 0 h (UT1 ≈ UTC here).
    pub fn gmst0_rad(&self) -> f64 {
        seconds_to_angle(gmst0_seconds(self.julian_date_0h()))
    }

    /// Greenwich mean sidereal time at the epoch, radians in `[0, 2π)`, IAU 1982:
    ///
    /// `GMST = GMST₀ + 1.002737909350795 · UT`, with `GMST₀` as in [`Epoch::gmst0_rad`],
    /// UT the seconds since 0 h (UT1 ≈ UTC) and the ratio of sidereal to solar time
    /// `1 + 8640184.812866 / (36525 · 86400)` (Meeus eq. 12.3 / 12.4 are the same formula).
    /// Converted with 86 400 sidereal seconds = 2π rad.
    pub fn gmst_rad(&self) -> f64 {
        let s = gmst0_seconds(self.julian_date_0h()) + SIDEREAL_PER_SOLAR * self.sod;
        seconds_to_angle(s)
    }
}

/// Ratio of mean sidereal to mean solar time, `1 + 8640184.812866 / (36525·86400)`.
const SIDEREAL_PER_SOLAR: f64 = 1.002_737_909_350_795;

/// IAU 1982 GMST at 0 h UT in seconds (not reduced), `jd0` = Julian date at 0 h.
fn gmst0_seconds(jd0: f64) -> f64 {
    let t = (jd0 - JD_J2000) / 36_525.0;
    24_110.548_41 + t * (8_640_184.812_866 + t * (0.093_104 - 6.2e-6 * t))
}

/// Sidereal seconds to radians in `[0, 2π)`.
fn seconds_to_angle(s: f64) -> f64 {
    let r = s.rem_euclid(SECONDS_PER_DAY) * (TAU / SECONDS_PER_DAY);
    if r >= TAU {
        0.0
    } else {
        r
    }
}

impl FromStr for Epoch {
    type Err = String;
    /// Same as [`Epoch::parse`].
    fn from_str(s: &str) -> Result<Epoch, String> {
        Epoch::parse(s)
    }
}

impl fmt::Display for Epoch {
    /// RFC 3339 in UTC with milliseconds, e.g. `2020-03-20T00:00:00.000Z`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut ms = (self.sod * 1000.0).round() as i64;
        let mut mjd = self.mjd;
        if ms >= 86_400_000 {
            ms -= 86_400_000;
            mjd += 1;
        }
        let (y, mo, d) = civil_from_days(mjd - MJD_UNIX_EPOCH);
        let (h, rem) = (ms / 3_600_000, ms % 3_600_000);
        let (mi, rem) = (rem / 60_000, rem % 60_000);
        let (s, ms) = (rem / 1000, rem % 1000);
        write!(f, "{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{ms:03}Z")
    }
}

impl serde::Serialize for Epoch {
    /// Serialized as its RFC 3339 string ([`fmt::Display`]).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for Epoch {
    /// Deserialized from an RFC 3339 string ([`Epoch::parse`]).
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Epoch, D::Error> {
        let s = String::deserialize(d)?;
        Epoch::parse(&s).map_err(serde::de::Error::custom)
    }
}

fn is_leap(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if is_leap(y) => 29,
        2 => 28,
        _ => 0,
    }
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant, "chrono-compatible
/// low-level date algorithms", `days_from_civil`).
fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Inverse of [`days_from_civil`] (Hinnant, `civil_from_days`).
fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// Low-precision apparent right ascension and declination of the Sun, radians,
/// `ra ∈ [0, 2π)`, `dec ∈ [−π/2, π/2]`, for Julian date `jd` (TT; UTC is close enough).
///
/// Source: *The Astronomical Almanac*, section C, "Low precision formulas for the Sun"
/// (accuracy 0.01° between 1950 and 2050):
///
/// ```text
/// n = JD − 2451545.0
/// L = 280.460° + 0.9856474° n            mean longitude (aberration included)
/// g = 357.528° + 0.9856003° n            mean anomaly
/// λ = L + 1.915° sin g + 0.020° sin 2g   ecliptic longitude (β = 0)
/// ε = 23.439° − 0.0000004° n             obliquity of the ecliptic
/// α = atan2(cos ε sin λ, cos λ),  δ = asin(sin ε sin λ)
/// ```
pub fn sun_ra_dec(jd: f64) -> (f64, f64) {
    let n = jd - JD_J2000;
    let l = (280.460 + 0.985_647_4 * n).rem_euclid(360.0);
    let g = (357.528 + 0.985_600_3 * n).rem_euclid(360.0).to_radians();
    let lambda = (l + 1.915 * g.sin() + 0.020 * (2.0 * g).sin()).to_radians();
    let eps = (23.439 - 0.000_000_4 * n).to_radians();
    let (sl, cl) = lambda.sin_cos();
    let mut ra = (eps.cos() * sl).atan2(cl);
    if ra < 0.0 {
        ra += TAU;
    }
    if ra >= TAU {
        ra -= TAU;
    }
    let dec = (eps.sin() * sl).clamp(-1.0, 1.0).asin();
    (ra, dec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn ep(s: &str) -> Epoch {
        Epoch::parse(s).unwrap()
    }

    /// Difference of two angles wrapped to (−π, π].
    fn dang(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(TAU);
        if d > PI {
            d - TAU
        } else {
            d
        }
    }

    #[test]
    fn parse_basic_and_julian_date() {
        // J2000.0 = 2000-01-01T12:00:00 → JD 2451545.0 (by definition).
        let e = ep("2000-01-01T12:00:00Z");
        assert_eq!(e.julian_date(), 2_451_545.0);
        assert_eq!(e.seconds_of_day(), 43_200.0);
        assert_eq!(e.day_of_year(), 1.5);
        // Meeus ex. 7.a: 1957 Oct 4.81 → JD 2436116.31 (Sputnik 1).
        let s = ep("1957-10-04T19:26:24Z");
        assert!((s.julian_date() - 2_436_116.31).abs() < 1e-8);
        // Unix epoch MJD 40587.
        assert_eq!(ep("1970-01-01T00:00:00Z").mjd(), 40_587.0);
    }

    #[test]
    fn parse_fraction_offset_and_case() {
        let a = ep("2020-03-20T00:00:00.25Z");
        assert!((a.seconds_of_day() - 0.25).abs() < 1e-12);
        let b = ep("2020-03-20T03:00:00.25+03:00");
        assert_eq!(a, b);
        let c = ep("2020-03-19t21:00:00.25-03:00");
        assert_eq!(a, c);
        let d = ep(" 2020-03-20 00:00:00.250z ");
        assert_eq!(a, d);
        // Leap second folds into the next day.
        assert_eq!(ep("2016-12-31T23:59:60Z"), ep("2017-01-01T00:00:00Z"));
        assert_eq!(
            "2020-03-20T00:00:00Z".parse::<Epoch>().unwrap().mjd(),
            58_928.0
        );
    }

    #[test]
    fn parse_rejects_garbage() {
        for bad in [
            "",
            "garbage",
            "2020-03-20",
            "2020-03-20T00:00:00",
            "2020-13-01T00:00:00Z",
            "2019-02-29T00:00:00Z",
            "2020-02-30T00:00:00Z",
            "2020-03-20T24:00:00Z",
            "2020-03-20T00:60:00Z",
            "2020-03-20T00:00:61Z",
            "2020-03-20T00:00:00.Z",
            "2020-03-20T00:00:00+0300",
            "2020-03-20T00:00:00Zjunk",
            "2020/03/20T00:00:00Z",
            "2020-03-20X00:00:00Z",
            "20a0-03-20T00:00:00Z",
            "2020-03-20T00:00:00+25:00",
        ] {
            let r = Epoch::parse(bad);
            assert!(r.is_err(), "{bad:?} accepted as {r:?}");
            assert!(r.unwrap_err().contains("RFC 3339"));
        }
        assert!(Epoch::parse("2020-02-29T00:00:00Z").is_ok());
    }

    #[test]
    fn plus_seconds_and_day_of_year() {
        let e = ep("2020-12-31T23:59:30Z");
        assert_eq!(e.day_of_year(), 366.0 + 86_370.0 / 86_400.0); // 2020 is a leap year
        let f = e.plus_seconds(45.5);
        assert_eq!(f, ep("2021-01-01T00:00:15.5Z"));
        assert!((f.day_of_year() - (1.0 + 15.5 / 86_400.0)).abs() < 1e-15);
        assert_eq!(f.plus_seconds(-45.5), e);
        assert!((f.seconds_since(&e) - 45.5).abs() < 1e-12);
        let g = e.plus_seconds(40.0 * 3600.0);
        assert_eq!(g, ep("2021-01-02T15:59:30Z"));
        assert_eq!(ep("2021-02-01T00:00:00Z").day_of_year(), 32.0);
        assert_eq!(ep("2020-03-20T00:00:00Z").date(), (2020, 3, 20));
        // Round trip through the Julian date (f64 resolution ≈ 40 µs).
        let h = Epoch::from_julian_date(e.julian_date());
        assert!(h.seconds_since(&e).abs() < 1e-4);
        assert_eq!(Epoch::from_utc(2020, 12, 31, 23, 59, 30.0).unwrap(), e);
        assert!(Epoch::from_utc(2021, 2, 29, 0, 0, 0.0).is_err());
    }

    #[test]
    fn display_and_serde_round_trip() {
        let e = ep("2020-03-20T01:02:03.4567Z");
        assert_eq!(e.to_string(), "2020-03-20T01:02:03.457Z");
        assert_eq!(
            ep("2020-03-20T23:59:59.9999Z").to_string(),
            "2020-03-21T00:00:00.000Z"
        );
        let j = serde_json::to_string(&e).unwrap();
        assert_eq!(j, "\"2020-03-20T01:02:03.457Z\"");
        let back: Epoch = serde_json::from_str(&j).unwrap();
        assert!(back.seconds_since(&e).abs() < 1e-3);
        assert!(serde_json::from_str::<Epoch>("\"nonsense\"").is_err());
    }

    #[test]
    fn gmst_reference_values() {
        let deg = |e: &Epoch| e.gmst_rad().to_degrees();
        // Meeus, Astronomical Algorithms (2nd ed.), ex. 12.a: 1987 Apr 10, 0h UT,
        // mean sidereal time 13h10m46.3668s = 197.693195°.
        let a = ep("1987-04-10T00:00:00Z");
        assert!((deg(&a) - 197.693_195).abs() < 2e-6, "{}", deg(&a));
        assert!((a.gmst0_rad() - a.gmst_rad()).abs() < 1e-15);
        // Meeus ex. 12.b: 1987 Apr 10, 19h21m00s UT → 8h34m57.0896s = 128.737 873 3°.
        let b = ep("1987-04-10T19:21:00Z");
        assert!((deg(&b) - 128.737_873_3).abs() < 2e-6, "{}", deg(&b));
        // Vallado, Fundamentals of Astrodynamics, ex. 3-5: 1992 Aug 20, 12:14 UT1,
        // GMST = 152.578 787 810°.
        let c = ep("1992-08-20T12:14:00Z");
        assert!((deg(&c) - 152.578_787_810).abs() < 2e-6, "{}", deg(&c));
        // J2000.0 (2000-01-01 12h UT1): GMST = 18.697 374 558 h = 280.460 618 37°.
        let d = ep("2000-01-01T12:00:00Z");
        assert!((deg(&d) - 280.460_618_37).abs() < 2e-6, "{}", deg(&d));
        for e in [a, b, c, d] {
            assert!((0.0..TAU).contains(&e.gmst_rad()));
        }
    }

    #[test]
    fn sun_near_equinox_and_solstice() {
        // March equinox 2020-03-20 03:50 UTC (USNO / IMCCE): declination ≈ 0, RA ≈ 0.
        let (ra, dec) = sun_ra_dec(ep("2020-03-20T03:50:00Z").julian_date());
        assert!(dec.to_degrees().abs() < 0.01, "dec {}", dec.to_degrees());
        assert!(
            dang(ra, 0.0).to_degrees().abs() < 0.02,
            "ra {}",
            ra.to_degrees()
        );
        assert!((0.0..TAU).contains(&ra));
        // June solstice 2020-06-20 21:44 UTC: declination = obliquity ≈ +23.437°, RA = 6h.
        let (ra, dec) = sun_ra_dec(ep("2020-06-20T21:44:00Z").julian_date());
        assert!(
            (dec.to_degrees() - 23.437).abs() < 0.01,
            "dec {}",
            dec.to_degrees()
        );
        assert!(
            (ra.to_degrees() - 90.0).abs() < 0.02,
            "ra {}",
            ra.to_degrees()
        );
        // September equinox 2020-09-22 13:31 UTC: declination ≈ 0, RA = 12h.
        let (ra, dec) = sun_ra_dec(ep("2020-09-22T13:31:00Z").julian_date());
        assert!(dec.to_degrees().abs() < 0.01, "dec {}", dec.to_degrees());
        assert!(
            (ra.to_degrees() - 180.0).abs() < 0.02,
            "ra {}",
            ra.to_degrees()
        );
        // December solstice 2020-12-21 10:02 UTC: declination ≈ −23.437°, RA = 18h.
        let (ra, dec) = sun_ra_dec(ep("2020-12-21T10:02:00Z").julian_date());
        assert!(
            (dec.to_degrees() + 23.437).abs() < 0.01,
            "dec {}",
            dec.to_degrees()
        );
        assert!(
            (ra.to_degrees() - 270.0).abs() < 0.02,
            "ra {}",
            ra.to_degrees()
        );
    }

    #[test]
    fn sun_meeus_example_25a() {
        // Meeus, Astronomical Algorithms (2nd ed.), example 25.a: 1992 October 13.0 TD
        // (JD 2448908.5), apparent α = 13h13m31.4s = 198.380 83°, δ = −7°47'06" = −7.785 00°.
        // The Almanac's low-precision formulas claim 0.01°; we allow 0.01° in both.
        let (ra, dec) = sun_ra_dec(2_448_908.5);
        let ra_ref = (13.0 + 13.0 / 60.0 + 31.4 / 3600.0) * 15.0;
        let dec_ref = -(7.0 + 47.0 / 60.0 + 6.0 / 3600.0);
        assert!(
            (ra.to_degrees() - ra_ref).abs() < 0.01,
            "ra {}",
            ra.to_degrees()
        );
        assert!(
            (dec.to_degrees() - dec_ref).abs() < 0.01,
            "dec {}",
            dec.to_degrees()
        );
    }
}
