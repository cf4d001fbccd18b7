//! The KITTI tracking line: ground-truth labels (17 fields) and tracker results (18 fields,
//! the last one the score).
//!
//! `frame track_id type trunc occ alpha x1 y1 x2 y2 h w l x y z ry [score]`, the 3D box in the
//! rectified camera-0 frame (x right, y down, z forward), `x y z` the bottom-face centre.

use crate::error::{Error, ParseError};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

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
    /// 1-based line number in its file (for a line built in memory: the line it is written at).
    pub line_no: usize,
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
            line_no,
        })
    }

    /// Appends the line as the project writes it: the integer fields and truncation/occlusion
    /// as they are, every other number with [`DECIMALS`] decimals, the score only when present.
    pub fn write(&self, out: &mut String) {
        let [x1, y1, x2, y2] = self.bbox;
        let [h, w, l] = self.hwl;
        let [x, y, z] = self.xyz;
        let _ = write!(
            out,
            "{} {} {} {} {} {:.6} {x1:.6} {y1:.6} {x2:.6} {y2:.6} {h:.6} {w:.6} {l:.6} \
             {x:.6} {y:.6} {z:.6} {:.6}",
            self.frame, self.track_id, self.kind, self.trunc, self.occ, self.alpha, self.ry
        );
        if let Some(s) = self.score {
            let _ = write!(out, " {s:.6}");
        }
        out.push('\n');
    }

    /// The line as [`write`](Self::write) and [`parse`](Self::parse) bring it back: every
    /// number written with decimals rounded to [`DECIMALS`]. Evaluating lines in memory after
    /// this gives the numbers of evaluating the written file.
    pub fn quantized(mut self) -> Self {
        for v in [&mut self.alpha, &mut self.ry]
            .into_iter()
            .chain(&mut self.bbox)
            .chain(&mut self.hwl)
            .chain(&mut self.xyz)
            .chain(self.score.as_mut())
        {
            *v = round_decimals(*v);
        }
        self
    }
}

/// Decimal places of the real-valued fields the project writes (as KITTI's own label files).
pub const DECIMALS: usize = 6;

/// `x` rounded to [`DECIMALS`] decimals: the nearest `f64` to the decimal that `{:.6}` prints.
/// Scaling by 10⁶ and rounding gives it unless `x` lies (within the scaling's rounding error)
/// half-way between two decimals; there the printed decimal itself decides.
fn round_decimals(x: f64) -> f64 {
    const SCALE: f64 = 1e6;
    let scaled = x * SCALE;
    let n = scaled.round();
    // |scaled| < 1e9: the product's error is below 1.2e-7, far from the 1e-6 margin.
    if scaled.abs() < 1e9 && ((scaled - n).abs() - 0.5).abs() > 1e-6 {
        return n / SCALE;
    }
    format!("{x:.6}").parse().unwrap_or(x)
}

/// A tracking result file in memory: its path (relative to a results folder when built in
/// memory, the file read when read) and its lines (`None`: the file is missing).
#[derive(Debug, Clone, PartialEq)]
pub struct ResultFile {
    pub path: PathBuf,
    pub lines: Option<Vec<TrackingLine>>,
}

impl ResultFile {
    /// A file of lines built in memory, the lines [`as_written`].
    pub fn new(path: impl Into<PathBuf>, lines: impl IntoIterator<Item = TrackingLine>) -> Self {
        Self {
            path: path.into(),
            lines: Some(as_written(lines)),
        }
    }

    /// Writes `<dir>/<path>` (folders created; a missing file writes nothing) and returns
    /// the path written.
    pub fn write(&self, dir: &Path) -> crate::error::Result<PathBuf> {
        let path = dir.join(&self.path);
        let Some(lines) = &self.lines else {
            return Ok(path);
        };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        std::fs::write(&path, format_tracking_lines(lines)).map_err(|e| Error::io(&path, e))?;
        Ok(path)
    }

    /// Reads `<dir>/<rel>`; a missing file gives `lines: None`.
    pub fn read(dir: &Path, rel: &Path) -> crate::error::Result<Self> {
        let path = dir.join(rel);
        let lines = read_optional_tracking_file(&path)?;
        Ok(Self { path, lines })
    }
}

/// Lines built in memory as a file written from them reads back: numbered by position, their
/// numbers [`quantized`](TrackingLine::quantized).
pub fn as_written(lines: impl IntoIterator<Item = TrackingLine>) -> Vec<TrackingLine> {
    lines
        .into_iter()
        .enumerate()
        .map(|(i, mut l)| {
            l.line_no = i + 1;
            l.quantized()
        })
        .collect()
}

/// The text of a tracking file: the lines, each written by [`TrackingLine::write`].
pub fn format_tracking_lines(lines: &[TrackingLine]) -> String {
    let mut s = String::with_capacity(lines.len() * 120);
    for l in lines {
        l.write(&mut s);
    }
    s
}

/// Reads a whole tracking file. Blank lines are skipped; any malformed line is an error that
/// names the file and the line.
pub fn read_tracking_file(path: &Path) -> crate::error::Result<Vec<TrackingLine>> {
    let text = crate::error::read_to_string(path)?;
    parse_tracking_text(&text, path).map_err(Into::into)
}

/// Reads a tracking file that may be missing (`None`), as a tracker's result file may be.
pub fn read_optional_tracking_file(path: &Path) -> crate::error::Result<Option<Vec<TrackingLine>>> {
    match crate::error::read_optional(path)? {
        Some(text) => Ok(Some(parse_tracking_text(&text, path)?)),
        None => Ok(None),
    }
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
    fn written_lines_read_back_as_quantized() {
        // Pseudo-random values of every magnitude a line holds, including half-way cases.
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let unit = (state >> 11) as f64 / (1u64 << 53) as f64;
            let exp = ((state >> 3) % 12) as i32 - 6;
            (unit - 0.5) * 10f64.powi(exp)
        };
        let p = Path::new("m.txt");
        for i in 0..20_000 {
            let mut l = TrackingLine {
                frame: i,
                track_id: i64::from(i) - 3,
                kind: "Car".into(),
                trunc: 0.0,
                occ: f64::from(i % 4),
                alpha: next(),
                bbox: [next(), next(), next(), next()],
                hwl: [next(), next(), next()],
                xyz: [next(), next(), next()],
                ry: next(),
                score: (i % 5 != 0).then(&mut next),
                n_fields: if i % 5 != 0 { 18 } else { 17 },
                line_no: 1,
            };
            if i % 7 == 0 {
                // Half-way between two decimals, and its neighbours.
                let half = (f64::from(i) + 0.5) / 1e6;
                l.xyz[0] = half;
                l.xyz[1] = f64::from_bits(half.to_bits() + 1);
                l.xyz[2] = f64::from_bits(half.to_bits() - 1);
                l.score = Some(-half * 1000.0);
                l.n_fields = 18;
            }
            let mut text = String::new();
            l.write(&mut text);
            let back = TrackingLine::parse(text.trim_end(), p, 1).unwrap();
            let q = l.clone().quantized();
            assert_eq!(back, q, "{text}");
            // Writing the quantized line writes the same text.
            let mut again = String::new();
            q.write(&mut again);
            assert_eq!(again, text);
        }
        let line = TrackingLine::parse(
            "3 7 Pedestrian 0 3 -1.5 1 2 3 4 1.7 0.6 0.8 1 1.5 9 0.25 -2.5",
            p,
            1,
        )
        .unwrap();
        assert_eq!(
            format_tracking_lines(&[line]),
            "3 7 Pedestrian 0 3 -1.500000 1.000000 2.000000 3.000000 4.000000 1.700000 \
             0.600000 0.800000 1.000000 1.500000 9.000000 0.250000 -2.500000\n"
        );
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
