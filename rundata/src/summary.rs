//! `summary.json`: what the plots and the page use of it.

use crate::csv::file_name;
use std::path::Path;

/// What the plots use from `summary.json`; every field may be absent.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub scenario: Option<String>,
    pub mode: Option<String>,
    pub satellites: Option<f64>,
    pub converged_h: Option<f64>,
    pub converged_strict_h: Option<f64>,
    pub image_formed_h: Option<f64>,
    /// The same times for the live swarm's image.
    pub live_converged_h: Option<f64>,
    pub live_image_formed_h: Option<f64>,
    /// Satellites that left the swarm: (time h, satellite, reason).
    pub left_swarm: Vec<(f64, usize, String)>,
    pub spacing_m: Option<f64>,
    /// The faults injected: (time h, action, satellite).
    pub faults: Vec<(f64, String, usize)>,
    /// The same, whole, as the live page marks them.
    pub marks: Vec<msgs::frame::FaultMark>,
    /// The whole file (null when there is none).
    pub raw: serde_json::Value,
}

impl Summary {
    /// A missing file gives an empty summary; an unparsable one is an error.
    pub fn load(path: &Path) -> Result<Self, String> {
        let name = file_name(path);
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Self::default()),
            Err(e) => return Err(format!("{name}: cannot read: {e}")),
        };
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("{name}: not valid JSON: {e}"))?;
        let num = |k: &str| v.get(k).and_then(|x| x.as_f64()).filter(|x| x.is_finite());
        let text = |k: &str| {
            v.get(k).and_then(|x| match x {
                serde_json::Value::String(s) => Some(s.clone()),
                serde_json::Value::Null => None,
                other => Some(other.to_string()),
            })
        };
        Ok(Summary {
            scenario: text("scenario"),
            mode: text("mode"),
            satellites: num("satellites"),
            converged_h: num("converged_h"),
            converged_strict_h: num("converged_strict_h"),
            image_formed_h: num("image_formed_h"),
            live_converged_h: num("live_converged_h"),
            live_image_formed_h: num("live_image_formed_h"),
            left_swarm: v
                .get("left_swarm")
                .and_then(|f| f.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|f| {
                            Some((
                                f.get("t_h")?.as_f64()?,
                                f.get("sat")?.as_u64()? as usize,
                                f.get("reason")?.as_str()?.to_string(),
                            ))
                        })
                        .collect()
                })
                .unwrap_or_default(),
            spacing_m: num("spacing_m").filter(|s| *s > 0.0),
            faults: v
                .get("faults")
                .and_then(|f| f.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|f| {
                            Some((
                                f.get("at_h")?.as_f64()?,
                                f.get("action")?.as_str()?.to_string(),
                                f.get("sat")?.as_u64()? as usize,
                            ))
                        })
                        .collect()
                })
                .unwrap_or_default(),
            marks: v
                .get("faults")
                .and_then(|f| f.as_array())
                .map(|a| {
                    a.iter()
                        .filter_map(|f| world::frame::fault_mark(f, "scenario"))
                        .collect()
                })
                .unwrap_or_default(),
            raw: v,
        })
    }
}
