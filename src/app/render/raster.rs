//! An indexed-colour canvas and the few shapes the pictures need: lines, filled and outlined
//! polygons, circles and a 5×7 bitmap font. Indexed, because both outputs are: a PNG with a
//! palette and GIF frames share one palette without a colour quantiser.

/// An RGB colour.
pub type Rgb = [u8; 3];

/// A picture of `width × height` palette indices, row-major, (0, 0) top left.
#[derive(Debug, Clone, PartialEq)]
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with palette index `background`.
    pub fn new(width: usize, height: usize, background: u8) -> Self {
        Self {
            width,
            height,
            pixels: vec![background; width * height],
        }
    }

    /// The index at `(x, y)`; `None` outside.
    pub fn get(&self, x: i64, y: i64) -> Option<u8> {
        self.offset(x, y).map(|o| self.pixels[o])
    }

    fn offset(&self, x: i64, y: i64) -> Option<usize> {
        let (x, y) = (usize::try_from(x).ok()?, usize::try_from(y).ok()?);
        (x < self.width && y < self.height).then(|| y * self.width + x)
    }

    /// Sets one pixel; outside the canvas nothing happens.
    pub fn set(&mut self, x: i64, y: i64, c: u8) {
        if let Some(o) = self.offset(x, y) {
            self.pixels[o] = c;
        }
    }

    /// A `w`-pixel-wide line from `a` to `b` (pixel coordinates; far ends are clipped).
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], w: u32, c: u8) {
        let pad = f64::from(w) + 1.0;
        let bounds = [
            -pad,
            -pad,
            self.width as f64 + pad,
            self.height as f64 + pad,
        ];
        let Some((a, b)) = clip(a, b, bounds) else {
            return;
        };
        let steps = (b[0] - a[0]).abs().max((b[1] - a[1]).abs()).ceil().min(1e5) as usize;
        let r = i64::from(w.saturating_sub(1) / 2);
        let extra = i64::from(w.saturating_sub(1) % 2);
        for k in 0..=steps {
            let t = if steps == 0 {
                0.0
            } else {
                k as f64 / steps as f64
            };
            let x = (a[0] + t * (b[0] - a[0])).round() as i64;
            let y = (a[1] + t * (b[1] - a[1])).round() as i64;
            for dy in -r..=r + extra {
                for dx in -r..=r + extra {
                    self.set(x + dx, y + dy, c);
                }
            }
        }
    }

    /// The closed outline through `pts`.
    pub fn outline(&mut self, pts: &[[f64; 2]], w: u32, c: u8) {
        for (k, &p) in pts.iter().enumerate() {
            self.line(p, pts[(k + 1) % pts.len()], w, c);
        }
    }

    /// Fills the polygon `pts` (even-odd rule, pixel centres inside).
    pub fn fill(&mut self, pts: &[[f64; 2]], c: u8) {
        if pts.len() < 3 || !pts.iter().flatten().all(|v| v.is_finite()) {
            return;
        }
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[1]), hi.max(p[1]))
            });
        let y0 = lo.floor().max(0.0) as i64;
        let y1 = hi.ceil().min(self.height as f64) as i64;
        let mut xs = Vec::new();
        for y in y0..y1 {
            let yc = y as f64 + 0.5;
            xs.clear();
            for (k, p) in pts.iter().enumerate() {
                let q = pts[(k + 1) % pts.len()];
                if (p[1] <= yc) != (q[1] <= yc) {
                    xs.push(p[0] + (yc - p[1]) / (q[1] - p[1]) * (q[0] - p[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for span in xs.chunks_exact(2) {
                // Pixels whose centre x + 0.5 is in [span0, span1).
                let x0 = (span[0] - 0.5).ceil().max(0.0) as i64;
                let x1 = (span[1] - 0.5).ceil().min(self.width as f64) as i64;
                for x in x0..x1 {
                    self.set(x, y, c);
                }
            }
        }
    }

    /// A circle outline of radius `r` around `o`.
    pub fn circle(&mut self, o: [f64; 2], r: f64, c: u8) {
        if !(r.is_finite() && r > 0.0) {
            return;
        }
        let n = ((r * 8.0).ceil() as usize).clamp(16, 4096);
        let at = |k: usize| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            [o[0] + r * a.cos(), o[1] + r * a.sin()]
        };
        for k in 0..n {
            self.line(at(k), at(k + 1), 1, c);
        }
    }

    /// `text` with its top-left corner at `(x, y)`, each font pixel `scale` pixels; letters
    /// are drawn as capitals, characters without a glyph as a space. Returns the width drawn.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: u32, c: u8) -> i64 {
        let s = i64::from(scale.max(1));
        let mut cx = x;
        for ch in text.chars() {
            if let Some(rows) = glyph(ch) {
                for (ry, row) in rows.iter().enumerate() {
                    for rx in 0..5 {
                        if row & (0b10000 >> rx) != 0 {
                            for dy in 0..s {
                                for dx in 0..s {
                                    self.set(cx + rx * s + dx, y + ry as i64 * s + dy, c);
                                }
                            }
                        }
                    }
                }
            }
            cx += 6 * s;
        }
        cx - x
    }
}

/// The part of segment `a`–`b` inside `[x0, y0, x1, y1]` (Liang–Barsky); `None` when none is
/// (or a coordinate is not finite).
fn clip(a: [f64; 2], b: [f64; 2], [x0, y0, x1, y1]: [f64; 4]) -> Option<([f64; 2], [f64; 2])> {
    if !a.iter().chain(&b).all(|v| v.is_finite()) {
        return None;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-d[0], a[0] - x0),
        (d[0], x1 - a[0]),
        (-d[1], a[1] - y0),
        (d[1], y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p < 0.0 {
            t0 = t0.max(q / p);
        } else {
            t1 = t1.min(q / p);
        }
    }
    (t0 <= t1).then(|| {
        let at = |t: f64| [a[0] + t * d[0], a[1] + t * d[1]];
        (at(t0), at(t1))
    })
}

/// The width of `text` drawn at `scale`, pixels.
pub fn text_width(text: &str, scale: u32) -> i64 {
    text.chars().count() as i64 * 6 * i64::from(scale.max(1))
}

/// The height of a line of text at `scale`, pixels.
pub fn text_height(scale: u32) -> i64 {
    7 * i64::from(scale.max(1))
}

/// The 5×7 glyph of `ch` (rows top to bottom, bit 4 the left column); `None`: blank.
fn glyph(ch: char) -> Option<[u8; 7]> {
    let g = match ch.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '/' => [0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F],
        '#' => [0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A],
        _ => return None,
    };
    Some(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(c: &Canvas, v: u8) -> usize {
        c.pixels.iter().filter(|&&p| p == v).count()
    }

    #[test]
    fn a_line_covers_its_ends_and_stays_inside() {
        let mut c = Canvas::new(20, 10, 0);
        c.line([2.0, 3.0], [15.0, 3.0], 1, 1);
        assert_eq!(c.get(2, 3), Some(1));
        assert_eq!(c.get(15, 3), Some(1));
        assert_eq!(count(&c, 1), 14);
        // Far outside: clipped, no panic.
        c.line([-1e9, 5.0], [1e9, 5.0], 3, 2);
        assert_eq!(c.get(0, 4), Some(2));
        assert_eq!(c.get(19, 6), Some(2));
        c.line([f64::NAN, 0.0], [1.0, 1.0], 1, 3);
        assert_eq!(count(&c, 3), 0);
    }

    #[test]
    fn a_filled_square_has_its_area() {
        let mut c = Canvas::new(40, 40, 0);
        c.fill(&[[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]], 5);
        assert_eq!(count(&c, 5), 100);
        // A diamond of half-diagonal 10: area 200.
        let mut d = Canvas::new(40, 40, 0);
        d.fill(&[[20.0, 10.0], [30.0, 20.0], [20.0, 30.0], [10.0, 20.0]], 5);
        assert_eq!(count(&d, 5), 200);
    }

    #[test]
    fn text_draws_every_character_it_knows() {
        let mut c = Canvas::new(400, 20, 0);
        let all = "0123456789 ABCDEFGHIJKLMNOPQRSTUVWXYZ.,:-+/%()=_#";
        let w = c.text(0, 0, all, 1, 1);
        assert_eq!(w, text_width(all, 1));
        // Each glyph has ink, and no two glyphs are the same.
        let glyphs: Vec<Vec<u8>> = (0..all.chars().count() as i64)
            .filter(|&k| all.chars().nth(k as usize) != Some(' '))
            .map(|k| {
                (0..7)
                    .flat_map(|y| (0..5).map(move |x| (x, y)))
                    .map(|(x, y)| c.get(k * 6 + x, y).unwrap_or(0))
                    .collect()
            })
            .collect();
        assert!(glyphs.iter().all(|g| g.contains(&1)));
        for (i, a) in glyphs.iter().enumerate() {
            for b in &glyphs[i + 1..] {
                assert_ne!(a, b);
            }
        }
        // Lower case is drawn as capitals, at a scale.
        let mut a = Canvas::new(40, 20, 0);
        let mut b = Canvas::new(40, 20, 0);
        a.text(1, 1, "car", 2, 1);
        b.text(1, 1, "CAR", 2, 1);
        assert_eq!(a, b);
        assert_eq!(count(&a, 1) % 4, 0);
    }
}
