//! The 3D protocol's score sweep as a picture (`eagermot eval --plot FILE`): per class, sMOTA
//! (thick) and MOTA (thin) at each recall threshold of the sweep (docs/evaluation.md A.8), whose
//! mean over the thresholds is sAMOTA — where a table of 40 rows per class is hard to read, for
//! instance the score drift's dips (docs/results.md).

use super::bev::{C_BACKGROUND, C_EGO, C_LABEL, C_RING, track_colour};
use super::raster::{Canvas, text_height, text_width};

/// One class's sweep: `(recall threshold, sMOTA, MOTA)` per point, as fractions.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepCurve {
    /// The legend's text (e.g. `car sAMOTA 96.46`).
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

/// The plot's size and margins, pixels.
const WIDTH: usize = 720;
const HEIGHT: usize = 480;
const LEFT: f64 = 56.0;
const RIGHT: f64 = 16.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 44.0;

/// Where a value lands: `x` recall in [0, 1], `y` between `y_min` and 1.
struct Axes {
    y_min: f64,
}

impl Axes {
    fn pixel(&self, x: f64, y: f64) -> [f64; 2] {
        let w = WIDTH as f64 - LEFT - RIGHT;
        let h = HEIGHT as f64 - TOP - BOTTOM;
        let y = y.clamp(self.y_min, 1.0);
        [
            LEFT + x.clamp(0.0, 1.0) * w,
            TOP + (1.0 - y) / (1.0 - self.y_min) * h,
        ]
    }
}

/// The lowest value the y axis shows: 0, or below it in steps of 0.2 down to −1 when a MOTA
/// is negative (lower values are drawn at the bottom edge).
fn y_min(curves: &[SweepCurve]) -> f64 {
    let lowest = (curves.iter().flat_map(|c| &c.points))
        .flat_map(|&(_, s, m)| [s, m])
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::min);
    ((lowest / 0.2).floor() * 0.2).max(-1.0)
}

/// The colour of the `k`-th curve.
pub fn curve_colour(k: usize) -> u8 {
    track_colour(k as i64)
}

/// Draws the sweep curves.
pub fn sweep_plot(title: &str, curves: &[SweepCurve]) -> Canvas {
    let mut c = Canvas::new(WIDTH, HEIGHT, C_BACKGROUND);
    let axes = Axes {
        y_min: y_min(curves),
    };
    draw_grid(&mut c, &axes);
    for (k, curve) in curves.iter().enumerate() {
        let colour = curve_colour(k);
        let pts: Vec<(f64, f64, f64)> = (curve.points.iter().copied())
            .filter(|&(r, s, m)| r.is_finite() && s.is_finite() && m.is_finite())
            .collect();
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            c.line(axes.pixel(a.0, a.2), axes.pixel(b.0, b.2), 1, colour);
            c.line(axes.pixel(a.0, a.1), axes.pixel(b.0, b.1), 3, colour);
        }
        if let [(r, s, _)] = pts[..] {
            c.circle(axes.pixel(r, s), 3.0, colour);
        }
    }
    c.text(LEFT as i64, 12, title, 2, C_EGO);
    draw_legend(&mut c, curves);
    c
}

/// Grid lines every 0.2 on both axes, labelled, and the axis names.
fn draw_grid(c: &mut Canvas, axes: &Axes) {
    for k in 0..=5 {
        let x = f64::from(k) * 0.2;
        let [px, py0] = axes.pixel(x, 1.0);
        let [_, py1] = axes.pixel(x, axes.y_min);
        c.line([px, py0], [px, py1], 1, C_RING);
        let label = format!("{x:.1}");
        c.text(
            px as i64 - text_width(&label, 1) / 2,
            py1 as i64 + 6,
            &label,
            1,
            C_LABEL,
        );
    }
    let mut y = 1.0;
    while y >= axes.y_min - 1e-9 {
        let [px0, py] = axes.pixel(0.0, y);
        let [px1, _] = axes.pixel(1.0, y);
        c.line([px0, py], [px1, py], 1, C_RING);
        let label = format!("{y:.1}");
        c.text(
            px0 as i64 - text_width(&label, 1) - 6,
            py as i64 - text_height(1) / 2,
            &label,
            1,
            C_LABEL,
        );
        y -= 0.2;
    }
    let x_name = "recall threshold";
    c.text(
        (WIDTH as i64 - text_width(x_name, 1)) / 2,
        HEIGHT as i64 - 14,
        x_name,
        1,
        C_LABEL,
    );
}

/// The classes' colours and labels, bottom right (where the sweep's MOTA is high and its
/// sMOTA too); "thick: sMOTA, thin: MOTA" under them.
fn draw_legend(c: &mut Canvas, curves: &[SweepCurve]) {
    let line_h = text_height(1) + 6;
    let widest = (curves.iter())
        .map(|k| text_width(&k.label, 1))
        .chain([text_width(KEY, 1)])
        .max()
        .unwrap_or(0);
    let x = WIDTH as i64 - RIGHT as i64 - widest - 36;
    let mut y = HEIGHT as i64 - BOTTOM as i64 - 12 - line_h * (curves.len() as i64 + 1);
    for (k, curve) in curves.iter().enumerate() {
        let mid = (y + text_height(1) / 2) as f64;
        c.line([x as f64, mid], [x as f64 + 18.0, mid], 3, curve_colour(k));
        c.text(x + 24, y, &curve.label, 1, C_EGO);
        y += line_h;
    }
    c.text(x + 24, y, KEY, 1, C_LABEL);
}

const KEY: &str = "thick: smota, thin: mota";

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(label: &str, smota: f64, mota: f64) -> SweepCurve {
        SweepCurve {
            label: label.into(),
            points: (1..=40)
                .map(|k| (f64::from(k) * 0.025, smota, mota))
                .collect(),
        }
    }

    #[test]
    fn each_curve_is_drawn_at_its_values_in_its_colour() {
        let curves = [flat("car", 0.9, 0.5), flat("pedestrian", 0.3, -0.3)];
        let c = sweep_plot("sweep", &curves);
        assert_eq!((c.width, c.height), (WIDTH, HEIGHT));
        // A MOTA of −0.3 brings the axis down to −0.4.
        let axes = Axes { y_min: -0.4 };
        let at = |x: f64, y: f64| {
            let [u, v] = axes.pixel(x, y);
            c.get(u.round() as i64, v.round() as i64)
        };
        assert_eq!(at(0.5, 0.9), Some(curve_colour(0)));
        assert_eq!(at(0.5, 0.5), Some(curve_colour(0)));
        assert_eq!(at(0.5, 0.3), Some(curve_colour(1)));
        assert_eq!(at(0.5, -0.3), Some(curve_colour(1)));
        assert_eq!(at(0.5, 0.7), Some(C_BACKGROUND));
        // sMOTA thick (3 px), MOTA thin (1 px).
        let [u, v] = axes.pixel(0.5, 0.9);
        assert_eq!(
            c.get(u.round() as i64, v.round() as i64 + 1),
            Some(curve_colour(0))
        );
        let [u, v] = axes.pixel(0.5, 0.5);
        assert_eq!(
            c.get(u.round() as i64, v.round() as i64 + 1),
            Some(C_BACKGROUND)
        );
    }

    #[test]
    fn the_y_axis_starts_at_0_unless_a_value_is_below() {
        assert_eq!(y_min(&[flat("a", 0.5, 0.1)]), 0.0);
        assert!((y_min(&[flat("a", 0.5, -0.05)]) + 0.2).abs() < 1e-12);
        assert_eq!(y_min(&[flat("a", 0.5, -7.0)]), -1.0);
        assert_eq!(y_min(&[]), 0.0);
    }
}
