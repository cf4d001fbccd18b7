//! The deterministic degraded tracker of docs/evaluation.md §C.3, shared by the whole-split
//! evaluator test (tests/eval_kitti.rs) and the evaluation timing example
//! (examples/eval_time.rs).

/// One ground-truth box, its fields as parsed: frame, id, type, truncation, occlusion, alpha
/// (as written) and `x1 y1 x2 y2 h w l x y z ry`.
pub struct GtBox<'a> {
    pub frame: i64,
    pub id: i64,
    pub kind: &'a str,
    pub trunc: i64,
    pub occ: i64,
    pub alpha: &'a str,
    pub v: [f64; 11],
}

impl<'a> GtBox<'a> {
    /// The fields of a ground-truth line split on spaces (at least 17); integers may be
    /// written as floats (`0.0`).
    pub fn parse(f: &[&'a str]) -> Result<GtBox<'a>, String> {
        if f.len() < 17 {
            return Err(format!("{} fields, expected 17", f.len()));
        }
        let num = |i: usize| {
            f[i].parse::<f64>()
                .map_err(|_| format!("field {i} is not a number: {:?}", f[i]))
        };
        let mut v = [0.0f64; 11];
        for (i, x) in v.iter_mut().enumerate() {
            *x = num(6 + i)?;
        }
        Ok(GtBox {
            frame: num(0)? as i64,
            id: num(1)? as i64,
            kind: f[2],
            trunc: num(3)? as i64,
            occ: num(4)? as i64,
            alpha: f[5],
            v,
        })
    }
}

/// The degraded tracker's result lines for one ground-truth box: the box shifted (3 px, 0.1 m
/// and 0.15 m) unless `(frame + id) % 7 == 0`, its id changed after frame 100, a score from the
/// id and frame; and a false positive 150 px / 5 m away when `(frame + id) % 11 == 0`.
pub fn degraded_lines(g: &GtBox) -> Vec<String> {
    let GtBox {
        frame: fr,
        id: k,
        kind,
        trunc,
        occ,
        alpha,
        v,
    } = *g;
    let [x1, y1, x2, y2, h, w, l, x, y, z, ry] = v;
    let mut out = Vec::new();
    if (fr + k) % 7 != 0 {
        let id = if fr < 100 { k } else { k + 1000 };
        let score = (1 + k % 5) as f64 + 0.1 * (fr % 3) as f64;
        out.push(format!(
            "{fr} {id} {kind} {trunc} {occ} {alpha} {:.6} {y1:.6} {:.6} {y2:.6} {h:.6} {w:.6} {l:.6} {:.6} {y:.6} {:.6} {ry:.6} {score:.6}",
            x1 + 3.0,
            x2 + 3.0,
            x + 0.1,
            z + 0.15
        ));
    }
    if (fr + k) % 11 == 0 {
        let score = 0.5 + 0.1 * (fr % 2) as f64;
        out.push(format!(
            "{fr} {} {kind} {trunc} {occ} {alpha} {:.6} {y1:.6} {:.6} {y2:.6} {h:.6} {w:.6} {l:.6} {:.6} {y:.6} {z:.6} {ry:.6} {score:.6}",
            k + 5000,
            x1 + 150.0,
            x2 + 150.0,
            x + 5.0
        ));
    }
    out
}
