//! The sensor a mix output was made for, read back: `mix` writes the sensor into every line of
//! `OUT/mix.jsonl`, and a reader of OUT (`info`, `stats`, `eval`, `convert`, `mix`) takes it from
//! the first line ([`crate::input::formats::mix_record`]), so that a mix of nuScenes or of a
//! recording keeps its own range image instead of SemanticKITTI's. The line is untrusted: its
//! sizes pass the command line's limits.

use super::SensorRecord;
use crate::core::error::{Error, Result};
use std::path::Path;

/// The sensor `root/mix.jsonl`'s first line records, if `root` is a mix output that records one.
pub fn read(root: &Path) -> Result<Option<SensorRecord>> {
    let Some((path, v)) = crate::input::formats::mix_record::first_line(root)? else {
        return Ok(None);
    };
    let bad = |m: String| Error::invalid(&path, m);
    let Some(s) = v.get("sensor").filter(|s| !s.is_null()) else {
        return Ok(None);
    };
    let rec: SensorRecord =
        serde_json::from_value(s.clone()).map_err(|e| bad(format!("line 1's sensor: {e}")))?;
    check(&rec).map_err(|m| bad(format!("line 1's sensor: {m}")))?;
    Ok(Some(rec))
}

/// The record's sizes within the command line's limits, its angles finite and ordered.
fn check(r: &SensorRecord) -> std::result::Result<(), String> {
    crate::core::limits::check_range(r.beams, r.width, crate::core::limits::DEFAULT_SCAN_BYTES)
        .map_err(|e| format!("beams x width {} x {}: {e}", r.beams, r.width))?;
    let ordered = |up: f64, down: f64| up.is_finite() && down.is_finite() && up > down;
    if !ordered(r.up_deg, r.down_deg) || r.up_deg > 90.0 || r.down_deg < -90.0 {
        return Err(format!(
            "up_deg {} and down_deg {} are not a FOV within ±90°",
            r.up_deg, r.down_deg
        ));
    }
    if let Some([up, down]) = r.fov_deg {
        if !ordered(up, down) || up > 90.0 || down < -90.0 {
            return Err(format!("fov_deg [{up}, {down}] is not a FOV within ±90°"));
        }
    }
    if let Some(e) = &r.elevations {
        if e.len() != r.beams || e.iter().any(|x| !x.is_finite()) {
            return Err(format!("{} elevations for {} beams", e.len(), r.beams));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn a_mix_records_sensor_is_read_and_checked() {
        let d = tempfile::tempdir().unwrap();
        assert_eq!(read(d.path()).unwrap(), None, "no mix.jsonl");
        let p = d.path().join(crate::input::formats::mix_record::MIX_RECORD);
        let line = |sensor: &str| format!("{{\"output\":\"000000\",\"sensor\":{sensor}}}\n{{}}\n");
        let good = r#"{"name":"os1-64-gen1","beams":64,"up_deg":16.611,"down_deg":-16.611,"width":2048,"ring_order":"top-first"}"#;
        std::fs::write(&p, line(good)).unwrap();
        let r = read(d.path()).unwrap().unwrap();
        assert_eq!((r.name.as_str(), r.range().height), ("os1-64-gen1", 64));
        std::fs::write(&p, line("null")).unwrap();
        assert_eq!(read(d.path()).unwrap(), None);
        for (sensor, needle) in [
            (good.replace("2048", "100000"), "beams x width"),
            (good.replace("16.611,", "99,"), "not a FOV"),
            (good.replace("64,", "-1,"), "sensor"),
        ] {
            std::fs::write(&p, line(&sensor)).unwrap();
            let e = read(d.path()).unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("mix.jsonl"), "{e}");
        }
    }
}
