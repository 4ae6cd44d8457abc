//! Upper-atmosphere density: GOST R 25645.166-2004 and a plain exponential model.
//!
//! # GOST R 25645.166-2004
//!
//! The coefficients, the restated model and the standard's check tables live in
//! `model/data/gost_r_25645_166_2004.toml` (its header is the reference for every formula
//! below, cited as "data header").  The file is embedded with `include_str!` and parsed
//! once into a [`Gost2004`] ([`Gost2004::standard`]).
//!
//! ```text
//! rho   = rho_n(h) · K0 · (1 + K1 + K2 + K3 + K4)                      [kg/m³]
//! rho_n = rho0 · exp(a0 + a1 h + … + a6 h⁶),  rho0 = 1.58868e-8 kg/m³,  h in km
//! K0    = 1 + L(h) (F81 − F0)/F0
//! K1    = C(h) · cos(φ/2)^N(h),  cos φ = (z sin δ + cos δ (x cos β + y sin β)) / r,
//!         β = α − S − ω_E t + φ1
//! K2    = D(h) · A(d)
//! K3    = B(h) · (F10.7 − F81) / (F81 + |F10.7 − F81|)
//! K4    = E(h) · K4pp,  K4pp = e5 + e6 Kp + e7 Kp² + e8 Kp³  (daily Kp)
//!                       K4pp = et5 + et6 kp + et7 kp² + et8 kp³ (3-hour kp)
//! ```
//!
//! L, C, D, B, E are quartics and N a quadratic in h (km).  Every coefficient group has a
//! lower-range set (GOST Table 2), used for `h ≤ h_switch`, and an upper-range set (GOST
//! Table 3), used for `h > h_switch`, with `h_switch` per group and per F0 (data header,
//! "ALTITUDE RANGES").  F0 is the tabulated level (75, 100, 125, 150, 175, 200, 250 sfu)
//! nearest to F81; it selects the coefficient column and enters K0.
//!
//! ## Decisions made here (not fixed by the standard)
//!
//! * **F0 ties**: an F81 exactly half-way between two levels (e.g. 87.5) takes the
//!   **higher** level, as the data file suggests.
//! * **Kp**: [`GostInputs::kp`] is the daily Kp by default ([`KpIndex::Daily`], e5..e8);
//!   the 3-hour variant (et5..et8) is selected with [`KpIndex::ThreeHour`] in
//!   [`Gost2004::density_standard`] and [`Gost2004::prepare`].  Time lags of the indices
//!   (1.7 d for F10.7, 0.6 d for daily Kp, 0.25 d for 3-hour kp) are the caller's job.
//! * **Outside 120–1500 km** (the standard's validity range) the density never panics and
//!   never returns NaN for finite inputs:
//!   * the correction factors K0..K4 are frozen at their value at the nearest bound
//!     (the polynomials are evaluated at `h` clamped to [120, 1500] km);
//!   * `rho_n` is continued as the tangent of its log-polynomial at the bound,
//!     `ln rho_n(h) = ln rho_n(h_b) + (d ln rho_n/dh)(h_b) · (h − h_b)`, i.e. an
//!     exponential with the local scale height there (≈ 9–12 km at 120 km, several
//!     hundred km at 1500 km), the slope being limited to scale heights of 3–50 km below
//!     120 km and 20–5000 km above 1500 km;
//!   * below 0 km the 0 km value is returned (the extrapolation is meaningless there
//!     anyway, but stays finite).
//! * The final density is floored at 0: the factor product can only turn negative for
//!   index values far outside the standard's scope (e.g. F81 ≪ 75 sfu).
//!
//! ## Altitude
//!
//! The standard's `h` is the height above the Earth ellipsoid; [`geodetic_height_km`]
//! computes it on WGS-84.  The simulator by default uses the spherical altitude
//! `|r| − R_E` with `R_E = 6.4·10⁶ m`, as the thesis does ([`spherical_height_km`]);
//! geodetic height is an option.  The difference is up to ~21 km at the poles.

use crate::V3;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// The embedded data file (coefficients, check tables, provenance).
const DATA_TOML: &str = include_str!("../data/gost_r_25645_166_2004.toml");

/// Number of tabulated F0 levels.
const NF0: usize = 7;

/// Space-weather inputs of GOST R 25645.166-2004 (already lagged by the caller).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GostInputs {
    /// Daily 10.7-cm solar radio flux F10.7 for the instant 1.7 days earlier, sfu.
    pub f107: f64,
    /// 81-day weighted mean F81 of the daily F10.7, sfu (see [`f81_weighted`]).
    pub f81: f64,
    /// Planetary geomagnetic index Kp (0..9): daily Kp 0.6 d earlier, or the 3-hour kp
    /// 0.25 d earlier if used with [`KpIndex::ThreeHour`].
    pub kp: f64,
}

/// Which geomagnetic K4pp polynomial [`GostInputs::kp`] feeds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum KpIndex {
    /// Daily Kp, `K4pp = e5 + e6 Kp + e7 Kp² + e8 Kp³` (GOST Table 2/3, e5..e8).
    #[default]
    Daily,
    /// 3-hour kp, `K4pp = et5 + et6 kp + et7 kp² + et8 kp³` (et5..et8).
    ThreeHour,
}

/// Point and Sun geometry in the standard's own variables (data header, "INPUTS").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GostState {
    /// Height above the ellipsoid, km.
    pub h_km: f64,
    /// Greenwich (Earth-fixed) position of the point, any length unit (only the direction
    /// matters).
    pub r_ecef: V3,
    /// UT seconds since 0 h of the current day.
    pub t_s: f64,
    /// Greenwich sidereal time at 0 h UT of the current day, rad.
    pub s_rad: f64,
    /// Right ascension of the Sun, rad.
    pub sun_ra: f64,
    /// Declination of the Sun, rad.
    pub sun_dec: f64,
    /// Day number in the year (1 = 1 January, fractional allowed).
    pub day_of_year: f64,
}

/// Height-dependent polynomials of the model for one F0 column at one height
/// (the quantities of the standard's check tables 4–9).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeightFactors {
    /// Night-time density `rho_n = rho0 exp(Σ a_i h^i)`, kg/m³ (check Table 4).
    pub rho_n: f64,
    /// `L(h)` of K0 (check Table 5, K0').
    pub l: f64,
    /// `C(h)` of K1 (check Table 6, K1').
    pub c: f64,
    /// Exponent `N(h) = n0 + n1 h + n2 h²` of K1.
    pub n: f64,
    /// `D(h)` of K2 (check Table 7, K2').
    pub d: f64,
    /// `B(h)` of K3 (check Table 8, K3').
    pub b: f64,
    /// `E(h)` of K4 (check Table 9, K4').
    pub e: f64,
}

// ----------------------------------------------------------------------------------------
// Data file layout (only the parts the model needs; serde ignores the rest).
// ----------------------------------------------------------------------------------------

#[derive(Deserialize)]
struct RawFile {
    model: RawModel,
    semiannual: RawSemiannual,
    diurnal: RawDiurnal,
    kp_poly: RawKpPoly,
    coeffs: RawCoeffs,
    ap_to_kp: RawApToKp,
}

#[derive(Deserialize)]
struct RawModel {
    rho0_kg_m3: f64,
    earth_rotation_rad_s: f64,
    h_min_km: f64,
    h_max_km: f64,
    f0_levels_sfu: [f64; NF0],
}

#[derive(Deserialize)]
struct RawSemiannual {
    #[serde(rename = "A")]
    a: [f64; 9],
}

#[derive(Deserialize)]
struct RawDiurnal {
    n: [f64; 3],
    phi1_rad: [f64; NF0],
}

#[derive(Deserialize)]
struct RawKpPoly {
    daily_e5_e8: [[f64; 4]; NF0],
    three_hour_et5_et8: [[f64; 4]; NF0],
}

#[derive(Deserialize)]
struct RawCoeffs {
    a: Group<[f64; 7]>,
    l: Group<[f64; 5]>,
    c: Group<[f64; 5]>,
    d: Group<[f64; 5]>,
    b: Group<[f64; 5]>,
    e: Group<[f64; 5]>,
}

/// One coefficient group: lower (GOST Table 2) and upper (Table 3) sets per F0.
#[derive(Clone, Copy, Debug, Deserialize)]
struct Group<T> {
    h_switch_km: [f64; NF0],
    low: [T; NF0],
    high: [T; NF0],
}

impl<T: Copy> Group<T> {
    /// Coefficient set for column `j` at height `h`: lower for `h ≤ h_switch`.
    fn at(&self, j: usize, h: f64) -> T {
        if h <= self.h_switch_km[j] {
            self.low[j]
        } else {
            self.high[j]
        }
    }
}

#[derive(Deserialize)]
struct RawApToKp {
    kp: Vec<f64>,
    ap: Vec<f64>,
}

/// Horner evaluation of `Σ c_i x^i` (ascending coefficients).
#[inline(always)]
fn poly<const N: usize>(c: &[f64; N], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &ci| acc * x + ci)
}

/// Derivative `Σ i c_i x^(i−1)` of [`poly`].
fn poly_deriv<const N: usize>(c: &[f64; N], x: f64) -> f64 {
    c.iter()
        .enumerate()
        .skip(1)
        .rev()
        .fold(0.0, |acc, (i, &ci)| acc * x + i as f64 * ci)
}

/// Exponential continuation of `rho_n` beyond one bound of the validity range.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Edge {
    /// Bound height, km.
    h: f64,
    /// `rho_n` at the bound, kg/m³.
    rho: f64,
    /// `d ln rho_n / dh` used beyond the bound, 1/km (negative).
    slope: f64,
}

impl Edge {
    #[inline]
    fn rho_at(&self, h: f64) -> f64 {
        self.rho * (self.slope * (h - self.h)).exp()
    }
}

/// The tables of a data file that [`Gost2004::from_toml`] reads (`[model]`,
/// `[semiannual]`, `[diurnal]`, `[kp_poly]`, `[coeffs.*]`, `[ap_to_kp]`), without the
/// rest (the check tables, three quarters of the embedded file, are the tests').
/// Parsing only these makes the model's first use ≈ 4× cheaper (≈ 9 M instructions
/// before), which every process of a run pays once: the world and each of its N agents.
/// A table starts at a header line (`[name…]` or `[[name…]]` at the start of a line;
/// the rows of the file's multi-line arrays are indented) and runs to the next one;
/// lines before the first header are kept.
fn model_tables(text: &str) -> String {
    const USED: [&str; 6] = [
        "model",
        "semiannual",
        "diurnal",
        "kp_poly",
        "coeffs",
        "ap_to_kp",
    ];
    let mut out = String::with_capacity(text.len() / 3);
    let mut keep = true;
    for line in text.lines() {
        if line.starts_with('[') {
            let name = line.trim_start_matches('[');
            let end = name.find(['.', ']']).unwrap_or(name.len());
            keep = USED.contains(&name[..end].trim());
        }
        if keep && !line.trim_start().starts_with('#') {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// Lowest height at which the extrapolated density is evaluated, km.
const H_FLOOR_KM: f64 = 0.0;

/// The GOST R 25645.166-2004 density model with its coefficients (from the data file).
#[derive(Clone, Debug)]
pub struct Gost2004 {
    rho0: f64,
    omega_e: f64,
    h_min: f64,
    h_max: f64,
    f0_levels: [f64; NF0],
    semiannual: [f64; 9],
    n: [f64; 3],
    phi1: [f64; NF0],
    kp_daily: [[f64; 4]; NF0],
    kp_3h: [[f64; 4]; NF0],
    a: Group<[f64; 7]>,
    l: Group<[f64; 5]>,
    c: Group<[f64; 5]>,
    d: Group<[f64; 5]>,
    b: Group<[f64; 5]>,
    e: Group<[f64; 5]>,
    ap_table: Vec<f64>,
    kp_table: Vec<f64>,
    /// rho_n continuation below `h_min` and above `h_max`, per F0 column.
    edges: [(Edge, Edge); NF0],
}

impl Gost2004 {
    /// The model with the coefficients of the embedded data file
    /// `model/data/gost_r_25645_166_2004.toml` (parsed once, on first use).
    ///
    /// # Panics
    /// Only if the embedded data file is malformed (caught by the unit tests).
    pub fn standard() -> &'static Gost2004 {
        static MODEL: OnceLock<Gost2004> = OnceLock::new();
        MODEL.get_or_init(|| {
            Gost2004::from_toml(&model_tables(DATA_TOML))
                .unwrap_or_else(|e| panic!("embedded GOST R 25645.166-2004 data: {e}"))
        })
    }

    /// Parses a data file with the layout of `gost_r_25645_166_2004.toml`.
    ///
    /// # Errors
    /// TOML syntax errors, missing keys or wrong array lengths, or inconsistent values
    /// (unsorted F0 levels or Ap→Kp table, empty range).
    pub fn from_toml(text: &str) -> Result<Gost2004, String> {
        let raw: RawFile = toml::from_str(text).map_err(|e| e.to_string())?;
        let m = raw.model;
        if m.h_min_km.partial_cmp(&m.h_max_km) != Some(std::cmp::Ordering::Less) {
            return Err("h_min_km must be below h_max_km".into());
        }
        if !m.f0_levels_sfu.windows(2).all(|w| w[0] < w[1]) || m.f0_levels_sfu[0] <= 0.0 {
            return Err("f0_levels_sfu must be positive and increasing".into());
        }
        let (ap, kp) = (raw.ap_to_kp.ap, raw.ap_to_kp.kp);
        if ap.len() != kp.len() || ap.len() < 2 || !ap.windows(2).all(|w| w[0] < w[1]) {
            return Err("ap_to_kp: ap and kp must have equal length >= 2, ap increasing".into());
        }
        let c = raw.coeffs;
        let mut g = Gost2004 {
            rho0: m.rho0_kg_m3,
            omega_e: m.earth_rotation_rad_s,
            h_min: m.h_min_km,
            h_max: m.h_max_km,
            f0_levels: m.f0_levels_sfu,
            semiannual: raw.semiannual.a,
            n: raw.diurnal.n,
            phi1: raw.diurnal.phi1_rad,
            kp_daily: raw.kp_poly.daily_e5_e8,
            kp_3h: raw.kp_poly.three_hour_et5_et8,
            a: c.a,
            l: c.l,
            c: c.c,
            d: c.d,
            b: c.b,
            e: c.e,
            ap_table: ap,
            kp_table: kp,
            edges: [(
                Edge {
                    h: 0.0,
                    rho: 0.0,
                    slope: 0.0,
                },
                Edge {
                    h: 0.0,
                    rho: 0.0,
                    slope: 0.0,
                },
            ); NF0],
        };
        for j in 0..NF0 {
            let (lo, hi) = (g.h_min, g.h_max);
            let a_lo = g.a.at(j, lo);
            let a_hi = g.a.at(j, hi);
            // Scale-height limits: 3..50 km below the range, 20..5000 km above it.
            let s_lo = poly_deriv(&a_lo, lo).clamp(-1.0 / 3.0, -1.0 / 50.0);
            let s_hi = poly_deriv(&a_hi, hi).clamp(-1.0 / 20.0, -1.0 / 5000.0);
            g.edges[j] = (
                Edge {
                    h: lo,
                    rho: g.rho0 * poly(&a_lo, lo).exp(),
                    slope: s_lo,
                },
                Edge {
                    h: hi,
                    rho: g.rho0 * poly(&a_hi, hi).exp(),
                    slope: s_hi,
                },
            );
        }
        Ok(g)
    }

    /// The tabulated F0 levels, sfu (75, 100, 125, 150, 175, 200, 250).
    pub fn f0_levels(&self) -> &[f64; 7] {
        &self.f0_levels
    }

    /// Validity range of the standard, km (120, 1500).
    pub fn height_range_km(&self) -> (f64, f64) {
        (self.h_min, self.h_max)
    }

    /// Index of F0 = the level nearest to `f81` (data header, "F0 selection"); a value
    /// exactly half-way between two levels takes the higher one.  NaN gives index 0.
    pub fn f0_index(&self, f81: f64) -> usize {
        let mut best = 0;
        for j in 1..NF0 {
            if (f81 - self.f0_levels[j]).abs() <= (f81 - self.f0_levels[best]).abs() {
                best = j;
            }
        }
        best
    }

    /// The height polynomials of column `f0_index` at `h_km` (check tables 4–9):
    /// `rho_n = rho0 exp(Σ a_i h^i)`, `L, C, D, B, E = Σ g_i h^i` (i ≤ 4),
    /// `N = n0 + n1 h + n2 h²`, each with the lower-range set for `h ≤ h_switch` and the
    /// upper-range set above (data header, "ALTITUDE RANGES").
    ///
    /// Outside [120, 1500] km the polynomials L..E, N are evaluated at the nearest bound
    /// and `rho_n` is continued exponentially (module docs).
    ///
    /// # Panics
    /// If `f0_index >= 7`.
    pub fn height_factors(&self, f0_index: usize, h_km: f64) -> HeightFactors {
        let j = f0_index;
        let hc = h_km.clamp(self.h_min, self.h_max);
        let rho_n = if h_km < self.h_min {
            self.edges[j].0.rho_at(h_km.max(H_FLOOR_KM))
        } else if h_km > self.h_max {
            self.edges[j].1.rho_at(h_km)
        } else {
            self.rho0 * poly(&self.a.at(j, hc), hc).exp()
        };
        HeightFactors {
            rho_n,
            l: poly(&self.l.at(j, hc), hc),
            c: poly(&self.c.at(j, hc), hc),
            n: poly(&self.n, hc),
            d: poly(&self.d.at(j, hc), hc),
            b: poly(&self.b.at(j, hc), hc),
            e: poly(&self.e.at(j, hc), hc),
        }
    }

    /// Semi-annual variation `A(d) = Σ_{i=0..8} A_i d^i` (GOST Table 1), `d` = day of the
    /// year (1 = 1 January).
    pub fn semiannual(&self, day_of_year: f64) -> f64 {
        poly(&self.semiannual, day_of_year)
    }

    /// Geomagnetic factor `K4pp = e5 + e6 Kp + e7 Kp² + e8 Kp³` (daily Kp) or
    /// `et5 + et6 kp + et7 kp² + et8 kp³` (3-hour kp) for column `f0_index`
    /// (GOST Tables 2/3; check tables 10/11).
    ///
    /// # Panics
    /// If `f0_index >= 7`.
    pub fn k4pp(&self, f0_index: usize, kp: f64, index: KpIndex) -> f64 {
        match index {
            KpIndex::Daily => poly(&self.kp_daily[f0_index], kp),
            KpIndex::ThreeHour => poly(&self.kp_3h[f0_index], kp),
        }
    }

    /// Daily Kp from daily Ap (units of 2 nT) by linear interpolation in GOST Table A.1;
    /// clamped to the table (Ap ≤ 0 → 0, Ap ≥ 400 → 9).
    pub fn ap_to_kp(&self, ap: f64) -> f64 {
        let (t_ap, t_kp) = (&self.ap_table, &self.kp_table);
        let last = t_ap.len() - 1;
        if ap.is_nan() {
            return ap;
        }
        if ap <= t_ap[0] {
            return t_kp[0];
        }
        if ap >= t_ap[last] {
            return t_kp[last];
        }
        let i = t_ap.partition_point(|&x| x <= ap) - 1;
        let w = (ap - t_ap[i]) / (t_ap[i + 1] - t_ap[i]);
        t_kp[i] + w * (t_kp[i + 1] - t_kp[i])
    }

    /// Density in the standard's own variables (Greenwich coordinates, t, S), kg/m³:
    ///
    /// `rho = rho_n K0 (1 + K1 + K2 + K3 + K4)` with
    /// `K0 = 1 + L (F81 − F0)/F0`, `K1 = C cos(φ/2)^N`,
    /// `cos φ = (z sin δ + cos δ (x cos β + y sin β))/r`, `β = α − S − ω_E t + φ1`,
    /// `K2 = D A(d)`, `K3 = B (F10.7 − F81)/(F81 + |F10.7 − F81|)`, `K4 = E K4pp`
    /// (data header, "MODEL"; GOST R 25645.166-2004).  Out-of-range heights and the
    /// zero floor: module docs.
    pub fn density_standard(&self, st: &GostState, inp: &GostInputs, kp_index: KpIndex) -> f64 {
        let j = self.f0_index(inp.f81);
        let hf = self.height_factors(j, st.h_km);
        let f0 = self.f0_levels[j];
        let k0 = 1.0 + hf.l * (inp.f81 - f0) / f0;
        let beta = st.sun_ra - st.s_rad - self.omega_e * st.t_s + self.phi1[j];
        let half_cos = half_angle_cos_sq(&st.r_ecef, &apex_unit(beta, st.sun_dec));
        let k1 = hf.c * half_cos.powf(0.5 * hf.n);
        let k2 = hf.d * self.semiannual(st.day_of_year);
        let k3 = hf.b * flux_ratio(inp.f107, inp.f81);
        let k4 = hf.e * self.k4pp(j, inp.kp, kp_index);
        (hf.rho_n * k0 * (1.0 + k1 + k2 + k3 + k4)).max(0.0)
    }

    /// Density at an inertial (true-of-date equatorial) direction `r_dir`, kg/m³, with
    /// daily Kp: [`Gost2004::density_standard`] with the data header's "shortcut for
    /// inertial positions" `S = 0, t = 0`, i.e. `β = α + φ1` and
    /// `cos φ = (z sin δ + cos δ (x cos β + y sin β))/r` in inertial coordinates.
    ///
    /// `h_km` is the height (see the module docs on geodetic vs spherical), `sun_ra`,
    /// `sun_dec` the Sun's right ascension and declination (rad, e.g. from
    /// [`crate::time::sun_ra_dec`]), `day_of_year` the GOST day number `d`.
    /// For repeated calls with the same inputs use [`GostPrepared`].
    pub fn density(
        &self,
        h_km: f64,
        r_dir: V3,
        sun_ra: f64,
        sun_dec: f64,
        day_of_year: f64,
        inp: &GostInputs,
    ) -> f64 {
        let st = GostState {
            h_km,
            r_ecef: r_dir,
            t_s: 0.0,
            s_rad: 0.0,
            sun_ra,
            sun_dec,
            day_of_year,
        };
        self.density_standard(&st, inp, KpIndex::Daily)
    }

    /// Precomputes everything that depends only on the inputs (F0 column, K0, K3, K4
    /// constants, altitude segments): see [`GostPrepared`].
    pub fn prepare(&self, inp: &GostInputs, kp_index: KpIndex) -> GostPrepared {
        GostPrepared::from_model(self, inp, kp_index)
    }
}

/// Unit vector `(cos δ cos β, cos δ sin β, sin δ)` of the bulge apex.
#[inline]
fn apex_unit(beta: f64, dec: f64) -> V3 {
    let (sd, cd) = dec.sin_cos();
    let (sb, cb) = beta.sin_cos();
    V3::new(cd * cb, cd * sb, sd)
}

/// `cos²(φ/2) = (1 + cos φ)/2`, `cos φ = r · apex / |r|`
/// `= (z sin δ + cos δ (x cos β + y sin β))/r`, clamped to [0, 1] (0 for r = 0).
#[inline]
fn half_angle_cos_sq(r: &V3, apex: &V3) -> f64 {
    let norm = r.norm();
    if norm <= 0.0 || !norm.is_finite() {
        return 0.0;
    }
    let cos_phi = r.dot(apex) / norm;
    (0.5 * (1.0 + cos_phi)).clamp(0.0, 1.0)
}

/// `(F10.7 − F81)/(F81 + |F10.7 − F81|)` of K3 (0 if the denominator is not positive).
#[inline]
fn flux_ratio(f107: f64, f81: f64) -> f64 {
    let df = f107 - f81;
    let den = f81 + df.abs();
    if den > 0.0 {
        df / den
    } else {
        0.0
    }
}

/// One altitude interval of a [`GostPrepared`] with fixed coefficient sets.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Segment {
    /// Upper end of the interval, km (the interval is `(previous top, top]`).
    top: f64,
    /// `a0..a6` of `rho_n`.
    a: [f64; 7],
    /// `q0 · l_i`, `q0 = (F81 − F0)/F0`, so that `K0 = 1 + Σ k0_i h^i`.
    k0: [f64; 5],
    /// `c_i` of K1.
    c: [f64; 5],
    /// `d_i` of K2.
    d: [f64; 5],
    /// `q3 b_i + K4pp e_i`, so that `K3 + K4 = Σ k34_i h^i`.
    k34: [f64; 5],
}

/// Maximum number of altitude segments (6 switch heights per column + 1).
const MAX_SEGMENTS: usize = 8;

/// GOST R 25645.166-2004 with the space-weather inputs folded in, for fast repeated
/// evaluation (no allocation, no table lookups per call).
///
/// Holds the F0 column's coefficients split into altitude segments at the column's switch
/// heights, with `K0 = 1 + L (F81 − F0)/F0` and `K3 + K4 = B q3 + E K4pp` pre-scaled into
/// single polynomials.  Equal to [`Gost2004::density_standard`] up to rounding (~1e-15
/// relative).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GostPrepared {
    inputs: GostInputs,
    kp_index: KpIndex,
    f0: f64,
    rho0: f64,
    omega_e: f64,
    h_min: f64,
    h_max: f64,
    phi1: f64,
    n: [f64; 3],
    semiannual: [f64; 9],
    n_segments: usize,
    segments: [Segment; MAX_SEGMENTS],
    lower: Edge,
    upper: Edge,
}

impl GostPrepared {
    /// Prepared form of [`Gost2004::standard`] for `inp` with daily Kp.
    pub fn new(inp: &GostInputs) -> GostPrepared {
        GostPrepared::from_model(Gost2004::standard(), inp, KpIndex::Daily)
    }

    /// Prepared form of `model` for `inp` and the given Kp variant.
    pub fn from_model(model: &Gost2004, inp: &GostInputs, kp_index: KpIndex) -> GostPrepared {
        let j = model.f0_index(inp.f81);
        let f0 = model.f0_levels[j];
        let q0 = (inp.f81 - f0) / f0;
        let q3 = flux_ratio(inp.f107, inp.f81);
        let k4pp = model.k4pp(j, inp.kp, kp_index);

        // Switch heights of this column inside the range, sorted, then the range top.
        let mut tops: Vec<f64> = [
            model.a.h_switch_km[j],
            model.l.h_switch_km[j],
            model.c.h_switch_km[j],
            model.d.h_switch_km[j],
            model.b.h_switch_km[j],
            model.e.h_switch_km[j],
        ]
        .into_iter()
        .filter(|&s| s > model.h_min && s < model.h_max)
        .collect();
        tops.push(model.h_max);
        tops.sort_by(f64::total_cmp);
        tops.dedup();

        let mut segments = [Segment::default(); MAX_SEGMENTS];
        for (seg, &top) in segments.iter_mut().zip(&tops) {
            // Every switch height is a segment top, so the set chosen at `top` holds on
            // the whole segment (previous top, top].
            let l = model.l.at(j, top);
            let b = model.b.at(j, top);
            let e = model.e.at(j, top);
            *seg = Segment {
                top,
                a: model.a.at(j, top),
                k0: l.map(|x| q0 * x),
                c: model.c.at(j, top),
                d: model.d.at(j, top),
                k34: std::array::from_fn(|i| q3 * b[i] + k4pp * e[i]),
            };
        }
        let (lower, upper) = model.edges[j];
        GostPrepared {
            inputs: *inp,
            kp_index,
            f0,
            rho0: model.rho0,
            omega_e: model.omega_e,
            h_min: model.h_min,
            h_max: model.h_max,
            phi1: model.phi1[j],
            n: model.n,
            semiannual: model.semiannual,
            n_segments: tops.len(),
            segments,
            lower,
            upper,
        }
    }

    /// The inputs this form was prepared for.
    pub fn inputs(&self) -> &GostInputs {
        &self.inputs
    }

    /// The Kp variant this form was prepared for.
    pub fn kp_index(&self) -> KpIndex {
        self.kp_index
    }

    /// The selected F0 level, sfu.
    pub fn f0(&self) -> f64 {
        self.f0
    }

    /// Density at an inertial (true-of-date) direction `r_dir`, kg/m³: the same model as
    /// [`Gost2004::density`] (`rho = rho_n K0 (1 + K1 + K2 + K3 + K4)`, shortcut
    /// `β = α + φ1`), with the prepared inputs.
    #[inline]
    pub fn density(
        &self,
        h_km: f64,
        r_dir: V3,
        sun_ra: f64,
        sun_dec: f64,
        day_of_year: f64,
    ) -> f64 {
        self.density_apex(h_km, r_dir, self.bulge_apex(sun_ra, sun_dec), day_of_year)
    }

    /// Unit vector of the diurnal bulge apex in the inertial (true-of-date) frame:
    /// `(cos δ cos β, cos δ sin β, sin δ)`, `β = α + φ1` (data header shortcut).
    /// Depends only on the Sun, so it can be computed once per time step for all
    /// satellites and passed to [`GostPrepared::density_apex`].
    #[inline]
    pub fn bulge_apex(&self, sun_ra: f64, sun_dec: f64) -> V3 {
        apex_unit(sun_ra + self.phi1, sun_dec)
    }

    /// [`GostPrepared::density`] with the bulge apex precomputed by
    /// [`GostPrepared::bulge_apex`]: `cos φ = r̂ · apex`, kg/m³.
    #[inline]
    pub fn density_apex(&self, h_km: f64, r_dir: V3, apex: V3, day_of_year: f64) -> f64 {
        self.density_at(h_km, &r_dir, &apex, day_of_year)
    }

    /// Density in the standard's Greenwich variables (as [`Gost2004::density_standard`],
    /// `β = α − S − ω_E t + φ1`) with the prepared inputs, kg/m³.
    pub fn density_standard(&self, st: &GostState) -> f64 {
        let beta = st.sun_ra - st.s_rad - self.omega_e * st.t_s + self.phi1;
        let apex = apex_unit(beta, st.sun_dec);
        self.density_at(st.h_km, &st.r_ecef, &apex, st.day_of_year)
    }

    #[inline]
    fn density_at(&self, h_km: f64, r: &V3, apex: &V3, d: f64) -> f64 {
        let hc = h_km.clamp(self.h_min, self.h_max);
        let mut k = 0;
        while k + 1 < self.n_segments && hc > self.segments[k].top {
            k += 1;
        }
        let s = &self.segments[k];
        let rho_n = if h_km < self.h_min {
            self.lower.rho_at(h_km.max(H_FLOOR_KM))
        } else if h_km > self.h_max {
            self.upper.rho_at(h_km)
        } else {
            self.rho0 * poly(&s.a, hc).exp()
        };
        let k0 = 1.0 + poly(&s.k0, hc);
        let n = poly(&self.n, hc);
        let k1 = poly(&s.c, hc) * half_angle_cos_sq(r, apex).powf(0.5 * n);
        let k2 = poly(&s.d, hc) * poly(&self.semiannual, d);
        let k34 = poly(&s.k34, hc);
        (rho_n * k0 * (1.0 + k1 + k2 + k34)).max(0.0)
    }
}

/// 81-day weighted mean of the daily F10.7 (data header, "F81"):
/// `F81 = Σ W_i F_i / Σ W_i`, `W_i = 1 + 0.5 i/80`, `i = −80..0`
/// (`daily[0]` is the oldest day, weight 0.5; `daily[80]` the current day, weight 1;
/// `Σ W_i = 60.75`).
pub fn f81_weighted(daily: &[f64; 81]) -> f64 {
    let mut sum = 0.0;
    let mut wsum = 0.0;
    for (k, &f) in daily.iter().enumerate() {
        let w = 1.0 + 0.5 * (k as f64 - 80.0) / 80.0;
        sum += w * f;
        wsum += w;
    }
    sum / wsum
}

/// Exponential atmosphere `rho(h) = rho0 · exp(−(h − h0)/H)`, kg/m³ (h, h0, H in km).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Exponential {
    /// Density at the reference height, kg/m³.
    pub rho0: f64,
    /// Reference height h0, km.
    pub h0_km: f64,
    /// Scale height H, km.
    pub scale_km: f64,
}

impl Exponential {
    /// `rho(h) = rho0 · exp(−(h − h0)/H)`, kg/m³.
    #[inline]
    pub fn density(&self, h_km: f64) -> f64 {
        self.rho0 * (-(h_km - self.h0_km) / self.scale_km).exp()
    }
}

/// WGS-84 semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// Height above the WGS-84 ellipsoid of a geocentric position in metres, km.
///
/// The ellipsoid is symmetric about z, so an Earth-fixed or an inertial (equatorial)
/// position gives the same height.  Geodetic latitude by Bowring's (1976) formula,
/// iterated twice,
/// `tan φ = (z + e'² b sin³u) / (p − e² a cos³u)`, `tan u = (1 − f) tan φ`,
/// `p = √(x² + y²)` (first guess `tan u = a z / (b p)`), then
/// `h = p cos φ + z sin φ − a √(1 − e² sin² φ)` (valid at the poles and the equator).
/// Error < 1 mm for heights −10..40 000 km.
///
/// The simulator uses the spherical altitude [`spherical_height_km`] by default (as the
/// thesis, `R_E = 6.4·10⁶ m`); this function is the option matching the GOST definition.
pub fn geodetic_height_km(r_eci: V3) -> f64 {
    let a = WGS84_A_M;
    let f = WGS84_F;
    let b = a * (1.0 - f);
    let e2 = f * (2.0 - f);
    let ep2 = e2 / (1.0 - e2);
    let (x, y, z) = (r_eci.x, r_eci.y, r_eci.z);
    let p = x.hypot(y);
    if p < 1e-9 * a {
        return (z.abs() - b) / 1000.0;
    }
    let mut u = (a * z).atan2(b * p);
    let mut phi = 0.0;
    for _ in 0..2 {
        let (su, cu) = u.sin_cos();
        phi = (z + ep2 * b * su * su * su).atan2(p - e2 * a * cu * cu * cu);
        let (sp, cp) = phi.sin_cos();
        u = ((1.0 - f) * sp).atan2(cp);
    }
    let (sp, cp) = phi.sin_cos();
    (p * cp + z * sp - a * (1.0 - e2 * sp * sp).sqrt()) / 1000.0
}

/// Spherical altitude `|r| − R_E`, km, for a position in metres and an Earth radius
/// `earth_radius_m` in metres (the thesis uses `R_E = 6.4·10⁶ m`).
pub fn spherical_height_km(r: V3, earth_radius_m: f64) -> f64 {
    (r.norm() - earth_radius_m) / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_tables_alone_give_the_same_model_as_the_whole_file() {
        let tables = model_tables(DATA_TOML);
        let whole = Gost2004::from_toml(DATA_TOML).unwrap();
        let part = Gost2004::from_toml(&tables).unwrap();
        // Debug prints every f64 so that it reads back to the same value.
        assert_eq!(format!("{part:?}"), format!("{whole:?}"));
        assert_eq!(format!("{:?}", Gost2004::standard()), format!("{whole:?}"));
        // The check tables and the comments are left out.
        let header = |name: &str| {
            tables
                .lines()
                .any(|l| l.starts_with('[') && l.trim_start_matches('[').starts_with(name))
        };
        assert!(header("model") && header("coeffs.a") && header("ap_to_kp"));
        assert!(!header("check") && !header("errata") && !header("lags"));
        assert!(
            tables.len() * 4 < DATA_TOML.len(),
            "{} of {} bytes",
            tables.len(),
            DATA_TOML.len()
        );
    }

    /// The standard's check tables as transcribed in the data file (`[check]`).
    #[derive(Deserialize)]
    struct CheckFile {
        check: Check,
    }

    #[derive(Deserialize)]
    struct Check {
        heights_km: Vec<f64>,
        table4_rho_night_kg_m3: Vec<[f64; 7]>,
        #[serde(rename = "table5_K0prime")]
        table5: Vec<[f64; 7]>,
        #[serde(rename = "table6_K1prime")]
        table6: Vec<[f64; 7]>,
        #[serde(rename = "table7_K2prime")]
        table7: Vec<[f64; 7]>,
        #[serde(rename = "table8_K3prime")]
        table8: Vec<[f64; 7]>,
        #[serde(rename = "table9_K4prime")]
        table9: Vec<[f64; 7]>,
        kp_values: Vec<f64>,
        #[serde(rename = "table10_K4pp_daily")]
        table10: Vec<[f64; 7]>,
        #[serde(rename = "table11_K4pp_3h")]
        table11: Vec<[f64; 7]>,
        end_to_end: Vec<EndToEnd>,
    }

    #[derive(Deserialize)]
    struct EndToEnd {
        h_km: f64,
        f107: f64,
        f81: f64,
        kp_3h: f64,
        d: f64,
        x_m: f64,
        y_m: f64,
        z_m: f64,
        t_s: f64,
        #[serde(rename = "S_rad")]
        s_rad: f64,
        alpha_rad: f64,
        delta_rad: f64,
        rho_kg_m3: f64,
    }

    fn check() -> Check {
        let f: CheckFile = toml::from_str(DATA_TOML).expect("check section parses");
        f.check
    }

    fn gost() -> &'static Gost2004 {
        Gost2004::standard()
    }

    /// Largest |computed − table| over a check table of height polynomials.
    fn max_abs_err(table: &[[f64; 7]], heights: &[f64], f: impl Fn(&HeightFactors) -> f64) -> f64 {
        assert_eq!(table.len(), heights.len());
        let mut worst: f64 = 0.0;
        for (row, &h) in table.iter().zip(heights) {
            for (j, &want) in row.iter().enumerate() {
                let got = f(&gost().height_factors(j, h));
                worst = worst.max((got - want).abs());
            }
        }
        worst
    }

    #[test]
    fn data_file_parses() {
        let g = gost();
        assert_eq!(
            g.f0_levels(),
            &[75.0, 100.0, 125.0, 150.0, 175.0, 200.0, 250.0]
        );
        assert_eq!(g.height_range_km(), (120.0, 1500.0));
        assert!(Gost2004::from_toml("model = 1").is_err());
    }

    #[test]
    fn table4_night_density() {
        // Reference: GOST R 25645.166-2004 check Table 4 (rho_n, 3 significant digits),
        // transcribed in data/gost_r_25645_166_2004.toml [check].table4_rho_night_kg_m3.
        // Tolerance: half a unit of the third significant digit (plus 1e-9 relative).
        let c = check();
        assert_eq!(c.table4_rho_night_kg_m3.len(), 70);
        for (row, &h) in c.table4_rho_night_kg_m3.iter().zip(&c.heights_km) {
            for (j, &want) in row.iter().enumerate() {
                let got = gost().height_factors(j, h).rho_n;
                let unit = 10f64.powf(want.log10().floor() - 2.0);
                assert!(
                    (got - want).abs() <= 0.5 * unit * (1.0 + 1e-6) + 1e-9 * want,
                    "h {h} F0 #{j}: {got:e} vs table {want:e}"
                );
            }
        }
    }

    #[test]
    fn tables5_to_9_height_polynomials() {
        // Reference: GOST R 25645.166-2004 check Tables 5-9 (K0'=L, K1'=C, K2'=D, K3'=B,
        // K4'=E, 3 decimals), transcribed in the data file [check].table5..table9;
        // lower-range coefficients for h <= h_switch (data header).
        // Rounding alone allows 0.0005; the tables were evidently computed with slightly
        // different arithmetic, observed maxima are T5 0.00077 (F0 = 250, 1280/1420 km),
        // T7..T9 0.00050, so 0.0008 is used.  Table 6 (K1') is allowed 0.002 because the
        // printed c0 = -31.8442 (F0 = 175, upper range) misses it by 0.0019 (data file
        // errata); the other Table 6 columns are held to 0.0006.
        let c = check();
        let h = &c.heights_km;
        let t5 = max_abs_err(&c.table5, h, |f| f.l);
        let t6 = max_abs_err(&c.table6, h, |f| f.c);
        let t7 = max_abs_err(&c.table7, h, |f| f.d);
        let t8 = max_abs_err(&c.table8, h, |f| f.b);
        let t9 = max_abs_err(&c.table9, h, |f| f.e);
        let tol = 0.0008;
        assert!(t5 <= tol, "Table 5 max error {t5}");
        assert!(t6 <= 0.002, "Table 6 max error {t6}");
        assert!(t7 <= tol, "Table 7 max error {t7}");
        assert!(t8 <= tol, "Table 8 max error {t8}");
        assert!(t9 <= tol, "Table 9 max error {t9}");
        // Table 6 without the F0 = 175 column.
        let t6_rest = c
            .table6
            .iter()
            .zip(h)
            .flat_map(|(row, &hh)| {
                (0..7)
                    .filter(|&j| j != 4)
                    .map(move |j| (gost().height_factors(j, hh).c - row[j]).abs())
            })
            .fold(0.0, f64::max);
        assert!(t6_rest <= 0.0006, "Table 6 (F0 != 175) max error {t6_rest}");
    }

    #[test]
    fn tables10_11_k4pp() {
        // Reference: GOST R 25645.166-2004 check Tables 10 (daily Kp) and 11 (3-hour kp),
        // 3 decimals, Kp = 0, 1/3, ..., 7; transcribed in the data file [check].
        // Observed maximum 0.00052 (e.g. daily, F0 = 150, Kp = 0: e5 = -0.1315 printed
        // as -0.132), so 0.0006 instead of the pure-rounding 0.0005.
        let c = check();
        for (table, idx) in [
            (&c.table10, KpIndex::Daily),
            (&c.table11, KpIndex::ThreeHour),
        ] {
            assert_eq!(table.len(), c.kp_values.len());
            for (row, &kp) in table.iter().zip(&c.kp_values) {
                for (j, &want) in row.iter().enumerate() {
                    let got = gost().k4pp(j, kp, idx);
                    assert!(
                        (got - want).abs() <= 0.0006,
                        "{idx:?} Kp {kp} F0 #{j}: {got} vs {want}"
                    );
                }
            }
        }
    }

    fn e2e_state(v: &EndToEnd) -> (GostState, GostInputs) {
        (
            GostState {
                h_km: v.h_km,
                r_ecef: V3::new(v.x_m, v.y_m, v.z_m),
                t_s: v.t_s,
                s_rad: v.s_rad,
                sun_ra: v.alpha_rad,
                sun_dec: v.delta_rad,
                day_of_year: v.d,
            },
            GostInputs {
                f107: v.f107,
                f81: v.f81,
                kp: v.kp_3h,
            },
        )
    }

    #[test]
    fn end_to_end_vectors() {
        // Reference: the 16 [[check.end_to_end]] vectors of the data file, picked from
        // github Plakhotniuk/ballistics tests/utility/gost_density_extended.csv (that
        // project's implementation, 3-hour K4pp variant et5..et8).  Observed maximum
        // relative difference 8e-14 (plain and prepared).
        let c = check();
        assert_eq!(c.end_to_end.len(), 16);
        for v in &c.end_to_end {
            let (st, inp) = e2e_state(v);
            let plain = gost().density_standard(&st, &inp, KpIndex::ThreeHour);
            let prep = gost()
                .prepare(&inp, KpIndex::ThreeHour)
                .density_standard(&st);
            for got in [plain, prep] {
                let rel = (got / v.rho_kg_m3 - 1.0).abs();
                assert!(
                    rel < 1e-12,
                    "h {}: {got:e} vs {:e} (rel {rel:e})",
                    v.h_km,
                    v.rho_kg_m3
                );
            }
        }
    }

    #[test]
    fn inertial_shortcut_matches_greenwich_form() {
        // Rotating the Greenwich position by the sidereal angle S + ω_E t into the
        // inertial frame and using S = t = 0 (data header shortcut) gives the same density
        // (daily Kp here, so no external reference value).
        let c = check();
        for v in &c.end_to_end {
            let (mut st, inp) = e2e_state(v);
            st.t_s = 1234.5;
            let theta = st.s_rad + gost().omega_e * st.t_s;
            let (s, co) = theta.sin_cos();
            let r = st.r_ecef;
            let r_eci = V3::new(co * r.x - s * r.y, s * r.x + co * r.y, r.z);
            let ecef = gost().density_standard(&st, &inp, KpIndex::Daily);
            let eci = gost().density(st.h_km, r_eci, st.sun_ra, st.sun_dec, st.day_of_year, &inp);
            assert!((eci / ecef - 1.0).abs() < 1e-12, "{eci:e} vs {ecef:e}");
            let prep = GostPrepared::new(&inp);
            let p = prep.density(st.h_km, r_eci, st.sun_ra, st.sun_dec, st.day_of_year);
            assert!((p / ecef - 1.0).abs() < 1e-12, "{p:e} vs {ecef:e}");
            let apex = prep.bulge_apex(st.sun_ra, st.sun_dec);
            assert_eq!(
                prep.density_apex(st.h_km, r_eci, apex, st.day_of_year),
                prep.density(st.h_km, r_eci, st.sun_ra, st.sun_dec, st.day_of_year)
            );
        }
    }

    #[test]
    fn prepared_agrees_with_plain() {
        let g = gost();
        let mut n = 0;
        for &f81 in &[
            60.0, 80.0, 87.5, 101.0, 130.0, 149.0, 170.0, 210.0, 230.0, 300.0,
        ] {
            for &(f107, kp) in &[(f81 - 20.0, 0.0), (f81 + 35.0, 3.3), (f81, 7.0)] {
                let inp = GostInputs { f107, f81, kp };
                for idx in [KpIndex::Daily, KpIndex::ThreeHour] {
                    let p = g.prepare(&inp, idx);
                    assert_eq!(p.f0(), g.f0_levels()[g.f0_index(f81)]);
                    let mut h = -50.0;
                    while h <= 2000.0 {
                        for (k, dir) in [V3::new(1.0, 0.2, -0.3), V3::new(-0.4, 0.9, 0.6), V3::z()]
                            .into_iter()
                            .enumerate()
                        {
                            let (ra, dec, d) =
                                (0.7 * k as f64, 0.4 - 0.3 * k as f64, 1.0 + 120.0 * k as f64);
                            let st = GostState {
                                h_km: h,
                                r_ecef: dir * 7.0e6,
                                t_s: 500.0,
                                s_rad: 1.1,
                                sun_ra: ra,
                                sun_dec: dec,
                                day_of_year: d,
                            };
                            let a = g.density_standard(&st, &inp, idx);
                            let b = p.density_standard(&st);
                            assert!(
                                (a - b).abs() <= 1e-12 * a.abs(),
                                "h {h} inp {inp:?}: {a:e} vs {b:e}"
                            );
                            if idx == KpIndex::Daily {
                                let c = g.density(h, dir, ra, dec, d, &inp);
                                let e = p.density(h, dir, ra, dec, d);
                                assert!((c - e).abs() <= 1e-12 * c.abs(), "{c:e} vs {e:e}");
                            }
                            n += 1;
                        }
                        // Exact switch heights and bounds are included (step 5 km).
                        h += 5.0;
                    }
                }
            }
        }
        assert!(n > 10_000);
    }

    #[test]
    fn f0_selection_nearest_with_ties_up() {
        let g = gost();
        assert_eq!(g.f0_index(0.0), 0);
        assert_eq!(g.f0_index(87.4), 0);
        assert_eq!(g.f0_index(87.5), 1);
        assert_eq!(g.f0_index(112.5), 2);
        assert_eq!(g.f0_index(224.9), 5);
        assert_eq!(g.f0_index(225.0), 6);
        assert_eq!(g.f0_index(400.0), 6);
    }

    #[test]
    fn out_of_range_is_finite_positive_and_continuous() {
        let g = gost();
        let inp = GostInputs {
            f107: 150.0,
            f81: 140.0,
            kp: 3.0,
        };
        let p = g.prepare(&inp, KpIndex::Daily);
        let dir = V3::new(0.3, -0.5, 0.8);
        let rho = |h: f64| p.density(h, dir, 1.0, 0.2, 100.0);
        for h in [
            -1e9, -100.0, 0.0, 50.0, 119.999, 120.0, 1500.0, 1500.001, 3000.0, 1e5, 1e9,
        ] {
            let r = rho(h);
            assert!(r.is_finite() && r >= 0.0, "h {h}: {r}");
            let q = g.density(h, dir, 1.0, 0.2, 100.0, &inp);
            assert!(q.is_finite() && q >= 0.0, "h {h}: {q}");
        }
        // Continuous at the bounds, decreasing outside.
        assert!((rho(120.0 - 1e-9) / rho(120.0) - 1.0).abs() < 1e-9);
        assert!((rho(1500.0 + 1e-9) / rho(1500.0) - 1.0).abs() < 1e-9);
        assert!(rho(100.0) > rho(110.0) && rho(110.0) > rho(120.0));
        assert!(rho(1600.0) < rho(1500.0) && rho(2000.0) < rho(1600.0));
        assert_eq!(rho(-10.0), rho(0.0));
        // Scale heights of the continuation: 3..50 km below 120 km, 20..5000 km above 1500 km.
        for j in 0..7 {
            let (lo, hi) = g.edges[j];
            let h_lo = -1.0 / lo.slope;
            let h_hi = -1.0 / hi.slope;
            assert!((3.0..=50.0).contains(&h_lo), "F0 #{j}: H(120) = {h_lo}");
            assert!((20.0..=5000.0).contains(&h_hi), "F0 #{j}: H(1500) = {h_hi}");
        }
        // Degenerate geometry and inputs: no NaN.
        assert!(g
            .density(400.0, V3::zeros(), 0.0, 0.0, 1.0, &inp)
            .is_finite());
        let weird = GostInputs {
            f107: 0.0,
            f81: 0.0,
            kp: 0.0,
        };
        assert!(g.density(400.0, dir, 0.0, 0.0, 1.0, &weird).is_finite());
    }

    #[test]
    fn diurnal_bulge_and_activity_trends() {
        // Day side (towards the bulge apex) is denser than night side; more activity is
        // denser; values at 400 km are in the expected 1e-12 kg/m³ decade.
        let g = gost();
        let inp = GostInputs {
            f107: 150.0,
            f81: 150.0,
            kp: 2.0,
        };
        let (ra, dec): (f64, f64) = (1.0, 0.3);
        let beta = ra + g.phi1[3];
        let apex = V3::new(dec.cos() * beta.cos(), dec.cos() * beta.sin(), dec.sin());
        let day = g.density(400.0, apex, ra, dec, 80.0, &inp);
        let night = g.density(400.0, -apex, ra, dec, 80.0, &inp);
        assert!(day > 2.0 * night, "{day:e} {night:e}");
        assert!((1e-12..1e-11).contains(&day), "{day:e}");
        let storm = GostInputs { kp: 7.0, ..inp };
        assert!(g.density(400.0, apex, ra, dec, 80.0, &storm) > day);
        let hi = GostInputs {
            f107: 200.0,
            f81: 200.0,
            kp: 2.0,
        };
        assert!(g.density(400.0, apex, ra, dec, 80.0, &hi) > day);
    }

    #[test]
    fn ap_to_kp_table() {
        // GOST Table A.1 (data file [ap_to_kp]).
        let g = gost();
        assert_eq!(g.ap_to_kp(0.0), 0.0);
        assert!((g.ap_to_kp(15.0) - 3.0).abs() < 1e-12);
        assert!((g.ap_to_kp(13.5) - (8.0 / 3.0 + 1.0 / 6.0)).abs() < 1e-12);
        assert_eq!(g.ap_to_kp(1000.0), 9.0);
        assert_eq!(g.ap_to_kp(-1.0), 0.0);
    }

    #[test]
    fn f81_weights() {
        // Constant flux gives itself; weights W_i = 1 + 0.5 i/80 sum to 60.75.
        assert!((f81_weighted(&[120.0; 81]) - 120.0).abs() < 1e-12);
        let mut one = [0.0; 81];
        one[80] = 60.75;
        assert!((f81_weighted(&one) - 1.0).abs() < 1e-12);
        let mut old = [0.0; 81];
        old[0] = 60.75;
        assert!((f81_weighted(&old) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn exponential_model() {
        let m = Exponential {
            rho0: 1e-11,
            h0_km: 400.0,
            scale_km: 60.0,
        };
        assert_eq!(m.density(400.0), 1e-11);
        assert!((m.density(460.0) - 1e-11 / std::f64::consts::E).abs() < 1e-24);
    }

    /// Geodetic (lat, lon, h [m]) → ECEF [m] on WGS-84 (standard closed form).
    fn to_ecef(lat: f64, lon: f64, h: f64) -> V3 {
        let e2 = WGS84_F * (2.0 - WGS84_F);
        let (sp, cp) = lat.sin_cos();
        let n = WGS84_A_M / (1.0 - e2 * sp * sp).sqrt();
        V3::new(
            (n + h) * cp * lon.cos(),
            (n + h) * cp * lon.sin(),
            (n * (1.0 - e2) + h) * sp,
        )
    }

    #[test]
    fn geodetic_height_round_trip() {
        let mut worst: f64 = 0.0;
        for lat_deg in (-90..=90).step_by(5) {
            for &h in &[
                -10_000.0,
                0.0,
                120_000.0,
                400_000.0,
                1_500_000.0,
                40_000_000.0,
            ] {
                let lat = f64::from(lat_deg).to_radians();
                let r = to_ecef(lat, 0.7 * f64::from(lat_deg), h);
                worst = worst.max((geodetic_height_km(r) * 1000.0 - h).abs());
            }
        }
        assert!(worst < 1e-3, "worst error {worst} m");
        // Poles, equator, and rotation about z does not matter.
        assert!(
            (geodetic_height_km(V3::new(0.0, 0.0, 7.0e6)) - (7.0e6 - 6_356_752.314_245) / 1e3)
                .abs()
                < 1e-6
        );
        assert!((geodetic_height_km(V3::new(0.0, -7.0e6, 0.0)) - 621.863).abs() < 1e-9);
        let r = V3::new(4.0e6, 3.0e6, 4.5e6);
        let rz = V3::new(-3.0e6, 4.0e6, 4.5e6);
        assert!((geodetic_height_km(r) - geodetic_height_km(rz)).abs() < 1e-9);
        assert!(geodetic_height_km(V3::zeros()).is_finite());
        assert!((spherical_height_km(V3::new(6.8e6, 0.0, 0.0), 6.4e6) - 400.0).abs() < 1e-9);
    }

    #[test]
    fn geodetic_height_matches_end_to_end_heights() {
        // The end-to-end vectors (Plakhotniuk/ballistics) give h with the Greenwich
        // position; their h is the WGS-84 geodetic height (agreement observed: 1e-8 m).
        for v in &check().end_to_end {
            let h = geodetic_height_km(V3::new(v.x_m, v.y_m, v.z_m));
            assert!((h - v.h_km).abs() < 1e-6, "{h} vs {}", v.h_km);
        }
    }
}
