//! `show_samples.csv` (`[show]`, docs/show.md): every pixel's look from each site
//! through each pass.

use std::path::Path;

/// The columns of `show_samples.csv` (world::show::SAMPLES_HEADER).
pub const COLUMNS: [&str; 19] = [
    "site",
    "pass",
    "t_s",
    "sat",
    "az_deg",
    "el_deg",
    "range_km",
    "sunlit",
    "mag",
    "mag_aimed",
    "status",
    "flown",
    "spot_east_km",
    "spot_north_km",
    "spot_across_km",
    "spot_along_km",
    "spot_az_deg",
    "sun_alt_deg",
    "sun_az_deg",
];

/// One sample of one pixel.
#[derive(Clone, Debug)]
pub struct Sample {
    pub site: String,
    pub pass: usize,
    pub t: f64,
    pub sat: usize,
    pub az: f64,
    pub el: f64,
    pub mag: Option<f64>,
    pub aimed: Option<f64>,
    pub status: String,
    /// In the show attitude for this site.
    pub flown: bool,
    /// (east, north, across, along, azimuth of the along axis), km and degrees.
    pub spot: Option<[f64; 5]>,
    pub sun_alt: f64,
    pub sun_az: f64,
}

/// Reads `show_samples.csv`; an error names the file and the line.
pub fn load(path: &Path) -> Result<Vec<Sample>, String> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{name}: {e}"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    if header != COLUMNS {
        return Err(format!(
            "{name}: unexpected header (expected {})",
            COLUMNS.join(",")
        ));
    }
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let bad = |what: &str| format!("{name}:{}: {what}", i + 2);
        if f.len() != COLUMNS.len() {
            return Err(bad(&format!(
                "{} fields, expected {}",
                f.len(),
                COLUMNS.len()
            )));
        }
        let num = |k: usize| -> Result<f64, String> {
            f[k].parse::<f64>()
                .map_err(|_| bad(&format!("{} = {:?} is not a number", COLUMNS[k], f[k])))
        };
        let opt = |k: usize| -> Result<Option<f64>, String> {
            if f[k].is_empty() {
                Ok(None)
            } else {
                num(k).map(Some)
            }
        };
        let spot = match (opt(12)?, opt(13)?, opt(14)?, opt(15)?, opt(16)?) {
            (Some(a), Some(b), Some(c), Some(d), Some(e)) => Some([a, b, c, d, e]),
            _ => None,
        };
        out.push(Sample {
            site: f[0].to_string(),
            pass: num(1)? as usize,
            t: num(2)?,
            sat: num(3)? as usize,
            az: num(4)?,
            el: num(5)?,
            mag: opt(8)?.filter(|m| m.is_finite()),
            aimed: opt(9)?.filter(|m| m.is_finite()),
            status: f[10].to_string(),
            flown: f[11] == "1",
            spot,
            sun_alt: num(17)?,
            sun_az: num(18)?,
        });
    }
    Ok(out)
}
