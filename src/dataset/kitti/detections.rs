//! Detection files, one per class and sequence: `<dir>/<class>/NNNN.txt`, the format told from
//! the content.
//!
//! 3D detections (KITTI camera frame: bottom centre, h w l, ry):
//! - PointRCNN, comma separated: `frame,type,x1,y1,x2,y2,score,h,w,l,x,y,z,ry,alpha`;
//! - KITTI label format with a frame, space separated:
//!   `frame type trunc occ alpha x1 y1 x2 y2 h w l x y z ry score` (17 fields), or the tracking
//!   format with an id (18 fields, the id ignored);
//! - a folder `<dir>/<class>/NNNN/` of per-frame KITTI object files `FFFFFF.txt`, lines
//!   `type trunc occ alpha x1 y1 x2 y2 h w l x y z ry score` (16 fields).
//!
//! 2D detections: `frame,x1,y1,x2,y2,score` (RRC; comma or space separated).
//!
//! A line that cannot be parsed is an error naming the file and line. A line with a NaN, an
//! infinite value, a non-positive size or an inverted box is skipped and counted.

use crate::error::{Error, ParseError, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A 3D detection as KITTI writes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamDetection3D {
    pub frame: u32,
    pub xyz: [f64; 3],
    pub hwl: [f64; 3],
    pub ry: f64,
    pub score: f64,
    pub bbox: [f64; 4],
}

/// A 2D detection as RRC writes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CamDetection2D {
    pub frame: u32,
    pub bbox: [f64; 4],
    pub score: f64,
}

/// Lines skipped for invalid values, with the first few places for the log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Skipped {
    pub count: usize,
    pub examples: Vec<String>,
}

impl Skipped {
    fn add(&mut self, file: &Path, line: usize, why: &str) {
        self.count += 1;
        if self.examples.len() < 5 {
            self.examples
                .push(format!("{}:{line}: {why}", file.display()));
        }
    }

    pub fn merge(&mut self, o: Skipped) {
        self.count += o.count;
        for e in o.examples {
            if self.examples.len() < 5 {
                self.examples.push(e);
            }
        }
    }
}

fn split(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

fn nums(f: &[&str], file: &Path, line: usize) -> std::result::Result<Vec<f64>, ParseError> {
    f.iter()
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| ParseError::new(file, line, format!("not a number: {s:?}")))
        })
        .collect()
}

fn frame_of(s: &str, file: &Path, line: usize) -> std::result::Result<u32, ParseError> {
    s.parse::<u32>()
        .or_else(|_| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.fract() == 0.0 && *v >= 0.0 && *v < u32::MAX as f64)
                .map(|v| v as u32)
                .ok_or(())
        })
        .map_err(|_| {
            ParseError::new(
                file,
                line,
                format!("frame is not a non-negative integer: {s:?}"),
            )
        })
        .and_then(|f| {
            // The tracker allocates per frame: one stray line must not ask for billions.
            if f >= super::label::MAX_FRAMES {
                Err(ParseError::new(
                    file,
                    line,
                    format!(
                        "frame {f} is implausibly large (limit {})",
                        super::label::MAX_FRAMES
                    ),
                ))
            } else {
                Ok(f)
            }
        })
}

/// Why a 3D detection's values are unusable, if they are.
fn invalid3d(d: &CamDetection3D) -> Option<&'static str> {
    let all = d.xyz.iter().chain(&d.hwl).chain([&d.ry, &d.score]);
    if all.clone().any(|v| !v.is_finite()) {
        return Some("non-finite value");
    }
    if d.hwl.iter().any(|v| *v <= 0.0) {
        return Some("non-positive size");
    }
    None
}

type Parsed<T> = std::result::Result<(Vec<T>, Skipped), ParseError>;

/// The loop every detection parser shares: each non-blank line (with its fields split by
/// [`split`] and its 1-based number) is parsed by `parse` (a malformed line is an error naming file and
/// line); a parsed detection `invalid` finds unusable is skipped and counted, not an error.
fn parse_lines<T>(
    text: &str,
    file: &Path,
    mut parse: impl FnMut(&str, &[&str], usize) -> std::result::Result<T, ParseError>,
    invalid: impl Fn(&T) -> Option<&'static str>,
) -> Parsed<T> {
    let mut out = Vec::new();
    let mut skipped = Skipped::default();
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let d = parse(line, &split(line), ln)?;
        match invalid(&d) {
            Some(why) => skipped.add(file, ln, why),
            None => out.push(d),
        }
    }
    Ok((out, skipped))
}

/// A detection from the 15 numbers of the KITTI object format after the type:
/// `trunc occ alpha x1 y1 x2 y2 h w l x y z ry score` (callers check the count).
fn from_object_fields(frame: u32, v: &[f64]) -> CamDetection3D {
    CamDetection3D {
        frame,
        bbox: [v[3], v[4], v[5], v[6]],
        hwl: [v[7], v[8], v[9]],
        xyz: [v[10], v[11], v[12]],
        ry: v[13],
        score: v[14],
    }
}

/// Parses the text of a 3D detection file (PointRCNN or KITTI label format with a frame).
pub fn parse_det3d(text: &str, file: &Path) -> Parsed<CamDetection3D> {
    parse_lines(
        text,
        file,
        |line, f, ln| match (f.len(), line.contains(',')) {
            (15, true) => {
                let v = nums(&f[2..], file, ln)?;
                Ok(CamDetection3D {
                    frame: frame_of(f[0], file, ln)?,
                    bbox: [v[0], v[1], v[2], v[3]],
                    score: v[4],
                    hwl: [v[5], v[6], v[7]],
                    xyz: [v[8], v[9], v[10]],
                    ry: v[11],
                })
            }
            (17 | 18, false) => {
                // Optional id after the frame.
                let o = f.len() - 17;
                let v = nums(&f[2 + o..], file, ln)?;
                Ok(from_object_fields(frame_of(f[0], file, ln)?, &v))
            }
            (n, comma) => {
                let want = if comma {
                    "15 comma-separated (PointRCNN)"
                } else {
                    "17 or 18 space-separated (KITTI)"
                };
                Err(ParseError::new(
                    file,
                    ln,
                    format!("expected {want} fields, found {n}"),
                ))
            }
        },
        invalid3d,
    )
}

/// Parses a per-frame KITTI object file (16 fields: `type trunc occ alpha x1 y1 x2 y2 h w l x y
/// z ry score`).
pub fn parse_object_file(text: &str, frame: u32, file: &Path) -> Parsed<CamDetection3D> {
    parse_lines(
        text,
        file,
        |_, f, ln| {
            if f.len() != 16 {
                return Err(ParseError::new(
                    file,
                    ln,
                    format!("expected 16 fields, found {}", f.len()),
                ));
            }
            Ok(from_object_fields(frame, &nums(&f[1..], file, ln)?))
        },
        invalid3d,
    )
}

/// Parses a 2D detection file (`frame,x1,y1,x2,y2,score`; extra trailing fields ignored).
pub fn parse_det2d(text: &str, file: &Path) -> Parsed<CamDetection2D> {
    parse_lines(
        text,
        file,
        |_, f, ln| {
            if f.len() < 6 {
                return Err(ParseError::new(
                    file,
                    ln,
                    format!(
                        "expected `frame,x1,y1,x2,y2,score`, found {} fields",
                        f.len()
                    ),
                ));
            }
            let v = nums(&f[1..6], file, ln)?;
            Ok(CamDetection2D {
                frame: frame_of(f[0], file, ln)?,
                bbox: [v[0], v[1], v[2], v[3]],
                score: v[4],
            })
        },
        |d| {
            let b = &d.bbox;
            if b.iter().chain([&d.score]).any(|x| !x.is_finite()) {
                Some("non-finite value")
            } else if b[2] <= b[0] || b[3] <= b[1] {
                Some("empty or inverted box")
            } else {
                None
            }
        },
    )
}

/// Reads one class's 3D detections of a sequence: `<dir>/<class>/<seq>.txt`, or the folder
/// `<dir>/<class>/<seq>/` of per-frame object files. `Ok(None)` when neither exists.
pub fn read_det3d(
    dir: &Path,
    class: &str,
    seq: &str,
) -> Result<Option<(Vec<CamDetection3D>, Skipped)>> {
    let file = dir.join(class).join(format!("{seq}.txt"));
    if file.is_file() {
        let text = crate::error::read_to_string(&file)?;
        return Ok(Some(parse_det3d(&text, &file)?));
    }
    let folder = dir.join(class).join(seq);
    if folder.is_dir() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
            .map_err(|e| Error::io(&folder, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "txt"))
            .collect();
        files.sort();
        let mut all = Vec::new();
        let mut skipped = Skipped::default();
        for f in files {
            let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("");
            let frame = frame_of(stem, &f, 0)?;
            let text = crate::error::read_to_string(&f)?;
            let (d, s) = parse_object_file(&text, frame, &f)?;
            all.extend(d);
            skipped.merge(s);
        }
        return Ok(Some((all, skipped)));
    }
    Ok(None)
}

/// Reads one class's 2D detections of a sequence, `Ok(None)` when the file does not exist.
pub fn read_det2d(
    dir: &Path,
    class: &str,
    seq: &str,
) -> Result<Option<(Vec<CamDetection2D>, Skipped)>> {
    let file = dir.join(class).join(format!("{seq}.txt"));
    if !file.is_file() {
        return Ok(None);
    }
    let text = crate::error::read_to_string(&file)?;
    Ok(Some(parse_det2d(&text, &file)?))
}

/// Groups items by frame.
pub fn by_frame<T: Copy>(items: &[T], frame: impl Fn(&T) -> u32) -> BTreeMap<u32, Vec<T>> {
    let mut m: BTreeMap<u32, Vec<T>> = BTreeMap::new();
    for it in items {
        m.entry(frame(it)).or_default().push(*it);
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implausible_frame_numbers_are_errors_with_file_and_line() {
        let p = Path::new("d.txt");
        let ok = "0,2,786.7,180.1,1241.0,374.0,12.2,1.52,1.68,4.45,2.93,1.60,6.42,-1.58,-2.01\n";
        let bad = ok.replacen('0', "4000000000", 1);
        let e = parse_det3d(&format!("{ok}{bad}"), p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.txt:2") && e.contains("implausibly large"),
            "{e}"
        );
        let e = parse_det2d("0,1,1,5,5,0.9\n999999999,1,1,5,5,0.9\n", p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.txt:2") && e.contains("implausibly large"),
            "{e}"
        );
    }

    #[test]
    fn formats_are_told_from_content() {
        let p = Path::new("d.txt");
        let prcnn = "0,2,786.7,180.1,1241.0,374.0,12.2,1.52,1.68,4.45,2.93,1.60,6.42,-1.58,-2.01\n";
        let (d, s) = parse_det3d(prcnn, p).unwrap();
        assert_eq!(s.count, 0);
        assert_eq!(d[0].hwl, [1.52, 1.68, 4.45]);
        assert_eq!(d[0].score, 12.2);
        let kitti =
            "3 Car 0 0 -2.01 786.7 180.1 1241.0 374.0 1.52 1.68 4.45 2.93 1.60 6.42 -1.58 12.2\n";
        let (k, _) = parse_det3d(kitti, p).unwrap();
        assert_eq!(k[0].frame, 3);
        assert_eq!((k[0].xyz, k[0].score), ([2.93, 1.60, 6.42], 12.2));
        let track =
            "3 7 Car 0 0 -2.01 786.7 180.1 1241.0 374.0 1.52 1.68 4.45 2.93 1.60 6.42 -1.58 12.2\n";
        assert_eq!(parse_det3d(track, p).unwrap().0, k);
    }

    #[test]
    fn bad_values_are_skipped_and_bad_lines_are_errors() {
        let p = Path::new("d.txt");
        let t = "0,2,1,1,2,2,5,1.5,-1.6,4,1,1,10,0,0\n0,2,1,1,2,2,nan,1.5,1.6,4,1,1,10,0,0\n0,2,1,1,2,2,5,1.5,1.6,4,1,1,10,0,0\n";
        let (d, s) = parse_det3d(t, p).unwrap();
        assert_eq!((d.len(), s.count), (1, 2));
        assert!(s.examples[0].starts_with("d.txt:1:"));
        let e = parse_det3d("0,2,1,1\n", p).unwrap_err();
        assert_eq!(e.line, 1);
        let e = parse_det3d("ok,2,1,1,2,2,5,1.5,1.6,4,1,1,10,0,0\n", p).unwrap_err();
        assert!(e.to_string().contains("frame"));
        let (d2, s2) = parse_det2d("0,1,2,3,4,0.9\n1,5,5,4,8,0.9\n", p).unwrap();
        assert_eq!((d2.len(), s2.count), (1, 1));
        assert!(parse_det2d("0,1,2,x,4,0.9\n", p).is_err());
    }
}
