//! The KITTI tracking line: ground-truth labels (17 fields) and tracker results (18 fields,
//! the last one the score).
//!
//! `frame track_id type trunc occ alpha x1 y1 x2 y2 h w l x y z ry [score]`, the 3D box in the
//! rectified camera-0 frame (x right, y down, z forward), `x y z` the bottom-face centre.

use crate::error::ParseError;
use std::path::Path;

/// Ground-truth frame indices must stay below this (KITTI's longest sequence has 1059 frames);
/// the evaluators allocate per frame.
pub const MAX_FRAMES: u32 = 1_000_000;

/// One parsed line of a KITTI tracking label or result file.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingLine {
    pub frame: u32,
    pub track_id: i64,
    /// The type as written (Car, Van, Pedestrian, DontCare, ...).
    pub kind: String,
    pub trunc: f64,
    pub occ: f64,
    pub alpha: f64,
    /// x1 y1 x2 y2 in image_02 pixels.
    pub bbox: [f64; 4],
    /// h w l in metres.
    pub hwl: [f64; 3],
    /// Bottom-face centre in the rectified camera frame.
    pub xyz: [f64; 3],
    pub ry: f64,
    /// The 18th field; `None` for a 17-field line.
    pub score: Option<f64>,
    /// How many fields the line had (17 or 18).
    pub n_fields: usize,
}

impl TrackingLine {
    /// Parses one line. `file` and `line_no` (1-based) go into the error.
    pub fn parse(text: &str, file: &Path, line_no: usize) -> Result<Self, ParseError> {
        let err = |msg: String| ParseError::new(file, line_no, msg);
        let fields: Vec<&str> = text.split_whitespace().collect();
        if fields.len() != 17 && fields.len() != 18 {
            return Err(err(format!(
                "expected 17 or 18 fields, found {}",
                fields.len()
            )));
        }
        let num = |i: usize, name: &str| -> Result<f64, ParseError> {
            fields[i]
                .parse::<f64>()
                .map_err(|_| err(format!("field {name} is not a number: {:?}", fields[i])))
        };
        let frame = fields[0].parse::<u32>().map_err(|_| {
            err(format!(
                "frame is not a non-negative integer: {:?}",
                fields[0]
            ))
        })?;
        let track_id = match fields[1].parse::<i64>() {
            Ok(v) => v,
            // Some writers print ids as floats ("3.0"); accept an integral float.
            Err(_) => {
                let v = num(1, "track_id")?;
                if v.fract() != 0.0 || !v.is_finite() {
                    return Err(err(format!("track_id is not an integer: {:?}", fields[1])));
                }
                v as i64
            }
        };
        let mut vals = [0.0f64; 14];
        const NAMES: [&str; 14] = [
            "trunc", "occ", "alpha", "x1", "y1", "x2", "y2", "h", "w", "l", "x", "y", "z", "ry",
        ];
        for (k, v) in vals.iter_mut().enumerate() {
            *v = num(k + 3, NAMES[k])?;
            if !v.is_finite() {
                return Err(err(format!(
                    "field {} is not finite: {:?}",
                    NAMES[k],
                    fields[k + 3]
                )));
            }
        }
        let score = if fields.len() == 18 {
            let s = num(17, "score")?;
            if s.is_nan() {
                return Err(err("score is NaN".into()));
            }
            Some(s)
        } else {
            None
        };
        Ok(TrackingLine {
            frame,
            track_id,
            kind: fields[2].to_string(),
            trunc: vals[0],
            occ: vals[1],
            alpha: vals[2],
            bbox: [vals[3], vals[4], vals[5], vals[6]],
            hwl: [vals[7], vals[8], vals[9]],
            xyz: [vals[10], vals[11], vals[12]],
            ry: vals[13],
            score,
            n_fields: fields.len(),
        })
    }
}

/// Reads a whole tracking file. Blank lines are skipped; any malformed line is an error that
/// names the file and the line.
pub fn read_tracking_file(path: &Path) -> crate::error::Result<Vec<TrackingLine>> {
    let text = crate::error::read_to_string(path)?;
    parse_tracking_text(&text, path).map_err(Into::into)
}

/// Parses the text of a tracking file (see [`read_tracking_file`]).
pub fn parse_tracking_text(text: &str, path: &Path) -> Result<Vec<TrackingLine>, ParseError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        out.push(TrackingLine::parse(line, path, i + 1)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_label_and_result_lines() {
        let p = Path::new("x.txt");
        let gt = "0 2 Car 0 1 -1.5 100 150 200 220.5 1.5 1.6 3.9 1.0 1.6 10.0 0.1";
        let l = TrackingLine::parse(gt, p, 1).unwrap();
        assert_eq!(l.frame, 0);
        assert_eq!(l.track_id, 2);
        assert_eq!(l.kind, "Car");
        assert_eq!(l.bbox, [100.0, 150.0, 200.0, 220.5]);
        assert_eq!(l.hwl, [1.5, 1.6, 3.9]);
        assert_eq!(l.score, None);
        let r = format!("{gt} 0.75");
        assert_eq!(TrackingLine::parse(&r, p, 1).unwrap().score, Some(0.75));
    }

    #[test]
    fn errors_name_file_and_line() {
        let text = "0 2 Car 0 1 -1.5 100 150 200 220 1.5 1.6 3.9 1 1.6 10 0.1\n0 2 Car 0 1\n";
        let e = parse_tracking_text(text, Path::new("seq.txt")).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.to_string().starts_with("seq.txt:2:"), "{e}");
        let bad = "0 2 Car 0 1 -1.5 100 150 nan 220 1.5 1.6 3.9 1 1.6 10 0.1";
        assert!(TrackingLine::parse(bad, Path::new("a"), 7).is_err());
        let bad = "x 2 Car 0 1 -1.5 100 150 1 220 1.5 1.6 3.9 1 1.6 10 0.1";
        assert!(TrackingLine::parse(bad, Path::new("a"), 7).is_err());
    }
}
