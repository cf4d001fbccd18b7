//! One bird's-eye frame: the ground plane seen from above, forward up, the sensor's origin
//! marked; ground-truth boxes grey, tracks outlined in a colour of their id with a heading tick
//! and the id beside them, range rings every 10 m, a title and a legend. The evaluation's errors
//! are ringed, so that they show at any scale: a missed ground-truth box in yellow, a false
//! positive track in red.

use super::raster::{Canvas, Rgb, text_height};

/// The palette every frame is drawn with (indices are the `C_*` constants and the track
/// colours from [`C_TRACKS`]).
pub const PALETTE: [Rgb; 20] = [
    [16, 20, 24],    // background
    [44, 50, 58],    // rings
    [120, 128, 138], // ring labels, legend text
    [240, 240, 240], // ego, title
    [92, 98, 106],   // ground-truth fill
    [200, 206, 214], // ground-truth outline
    [242, 204, 96],  // missed ground truth (FN)
    [255, 72, 72],   // false positive track (FP)
    // Track colours: hues away from the error colours.
    [86, 180, 233],
    [0, 158, 115],
    [204, 121, 167],
    [120, 200, 80],
    [150, 130, 255],
    [0, 200, 200],
    [230, 140, 60],
    [100, 140, 255],
    [190, 230, 120],
    [255, 150, 200],
    [60, 210, 150],
    [170, 170, 255],
];
pub const C_BACKGROUND: u8 = 0;
pub const C_RING: u8 = 1;
pub const C_LABEL: u8 = 2;
pub const C_EGO: u8 = 3;
pub const C_GT_FILL: u8 = 4;
pub const C_GT: u8 = 5;
pub const C_MISSED: u8 = 6;
pub const C_FALSE: u8 = 7;
/// The first track colour; a track's is `C_TRACKS + id mod N_TRACK_COLOURS`.
pub const C_TRACKS: u8 = 8;
pub const N_TRACK_COLOURS: u8 = PALETTE.len() as u8 - C_TRACKS;

/// The colour of track `id`.
pub fn track_colour(id: i64) -> u8 {
    C_TRACKS + id.rem_euclid(i64::from(N_TRACK_COLOURS)) as u8
}

/// The part of the ground plane a frame shows, metres from the sensor: `lateral` to each side,
/// `ahead` forward and `behind` backward; `px_per_m` pixels a metre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub lateral: f64,
    pub ahead: f64,
    pub behind: f64,
    pub px_per_m: f64,
}

impl View {
    /// A view `width` pixels wide.
    pub fn new(lateral: f64, ahead: f64, behind: f64, width: usize) -> Self {
        Self {
            lateral,
            ahead,
            behind,
            px_per_m: width as f64 / (2.0 * lateral),
        }
    }

    pub fn width(&self) -> usize {
        (2.0 * self.lateral * self.px_per_m).round() as usize
    }

    pub fn height(&self) -> usize {
        ((self.ahead + self.behind) * self.px_per_m).round() as usize
    }

    /// The pixel of ground point `(x, z)`: `x` to the right, `z` forward (a KITTI camera's axes).
    pub fn pixel(&self, [x, z]: [f64; 2]) -> [f64; 2] {
        [
            (x + self.lateral) * self.px_per_m,
            (self.ahead - z) * self.px_per_m,
        ]
    }
}

/// A box on the ground: centre `(x, z)` as in [`View::pixel`], length along the heading, width,
/// and KITTI's `ry` (rotation about the camera's downward y axis; 0 heads along +x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundBox {
    pub center: [f64; 2],
    pub length: f64,
    pub width: f64,
    pub ry: f64,
}

impl GroundBox {
    /// The heading as a unit vector in `(x, z)`.
    fn heading(&self) -> [f64; 2] {
        [self.ry.cos(), -self.ry.sin()]
    }

    /// The four corners, `(x, z)`.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let [hx, hz] = self.heading();
        let (sx, sz) = (-hz, hx);
        let (l, w) = (self.length / 2.0, self.width / 2.0);
        let [cx, cz] = self.center;
        [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
            .map(|(a, b)| [cx + a * l * hx + b * w * sx, cz + a * l * hz + b * w * sz])
    }

    /// The middle of the front edge.
    pub fn front(&self) -> [f64; 2] {
        let [hx, hz] = self.heading();
        [
            self.center[0] + hx * self.length / 2.0,
            self.center[1] + hz * self.length / 2.0,
        ]
    }
}

/// A ground-truth object of the frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GtMark {
    pub bbox: GroundBox,
    /// Unmatched in the evaluation (a false negative).
    pub missed: bool,
}

/// A reported track of the frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackMark {
    pub bbox: GroundBox,
    pub id: i64,
    /// Counted as a false positive in the evaluation.
    pub false_positive: bool,
}

/// Everything one frame shows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameMarks {
    /// The first line of the title (sequence and frame).
    pub title: String,
    /// The second line (counts).
    pub subtitle: String,
    pub gt: Vec<GtMark>,
    pub tracks: Vec<TrackMark>,
}

const TEXT: u32 = 2;
const MARGIN: i64 = 8;

/// Draws one frame.
pub fn draw(view: &View, marks: &FrameMarks) -> Canvas {
    let mut c = Canvas::new(view.width(), view.height(), C_BACKGROUND);
    draw_rings(&mut c, view);
    draw_ego(&mut c, view);
    for g in &marks.gt {
        draw_gt(&mut c, view, g);
    }
    for t in &marks.tracks {
        draw_track(&mut c, view, t);
    }
    draw_title(&mut c, marks);
    draw_legend(&mut c);
    c
}

/// Range rings every 10 m around the sensor, labelled ahead.
fn draw_rings(c: &mut Canvas, view: &View) {
    let o = view.pixel([0.0, 0.0]);
    let far = view.lateral.hypot(view.ahead.max(view.behind));
    let mut r = 10.0;
    while r <= far {
        c.circle(o, r * view.px_per_m, C_RING);
        let [x, y] = view.pixel([0.0, r]);
        c.text(x as i64 + 3, y as i64 + 3, &format!("{r:.0}"), 1, C_LABEL);
        r += 10.0;
    }
}

/// The sensor: a small triangle pointing forward.
fn draw_ego(c: &mut Canvas, view: &View) {
    let s = 1.5;
    let pts = [[0.0, s], [-0.7 * s, -s], [0.7 * s, -s]].map(|p| view.pixel(p));
    c.fill(&pts, C_EGO);
}

fn draw_gt(c: &mut Canvas, view: &View, g: &GtMark) {
    let pts = g.bbox.corners().map(|p| view.pixel(p));
    c.fill(&pts, C_GT_FILL);
    if g.missed {
        c.outline(&pts, 2, C_MISSED);
        ring(c, view, &g.bbox, C_MISSED);
    } else {
        c.outline(&pts, 1, C_GT);
    }
}

/// A circle around an error's box, at least [`RING_PX`] in radius.
fn ring(c: &mut Canvas, view: &View, b: &GroundBox, colour: u8) {
    let r = 0.5 * b.length.hypot(b.width) * view.px_per_m + 4.0;
    c.circle(view.pixel(b.center), r.max(RING_PX), colour);
}

/// The smallest ring around an error, pixels.
const RING_PX: f64 = 12.0;

fn draw_track(c: &mut Canvas, view: &View, t: &TrackMark) {
    let colour = if t.false_positive {
        C_FALSE
    } else {
        track_colour(t.id)
    };
    let pts = t.bbox.corners().map(|p| view.pixel(p));
    c.outline(&pts, 2, colour);
    if t.false_positive {
        ring(c, view, &t.bbox, C_FALSE);
    }
    c.line(
        view.pixel(t.bbox.center),
        view.pixel(t.bbox.front()),
        2,
        colour,
    );
    // The id beside the box's rightmost corner.
    let right = pts.iter().fold(
        [f64::NEG_INFINITY, 0.0],
        |m, p| {
            if p[0] > m[0] { *p } else { m }
        },
    );
    c.text(
        right[0] as i64 + 3,
        right[1] as i64 - text_height(1) / 2,
        &t.id.to_string(),
        1,
        colour,
    );
}

fn draw_title(c: &mut Canvas, marks: &FrameMarks) {
    c.text(MARGIN, MARGIN, &marks.title, TEXT, C_EGO);
    c.text(
        MARGIN,
        MARGIN + text_height(TEXT) + 6,
        &marks.subtitle,
        1,
        C_LABEL,
    );
}

/// The colour key, bottom left.
fn draw_legend(c: &mut Canvas) {
    let items = [
        (C_GT, "ground truth"),
        (C_MISSED, "missed (FN)"),
        (C_TRACKS, "track (id)"),
        (C_FALSE, "false positive (FP)"),
    ];
    let h = text_height(1) + 6;
    let mut y = c.height as i64 - MARGIN - h * items.len() as i64;
    for (colour, label) in items {
        for dy in 0..text_height(1) {
            for dx in 0..12 {
                c.set(MARGIN + dx, y + dy, colour);
            }
        }
        c.text(MARGIN + 18, y, label, 1, C_LABEL);
        y += h;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> View {
        View::new(20.0, 40.0, 0.0, 400)
    }

    #[test]
    fn the_view_maps_metres_to_pixels() {
        let v = view();
        assert_eq!((v.width(), v.height()), (400, 400));
        assert_eq!(v.pixel([0.0, 0.0]), [200.0, 400.0]);
        assert_eq!(v.pixel([-20.0, 40.0]), [0.0, 0.0]);
        assert_eq!(v.pixel([5.0, 10.0]), [250.0, 300.0]);
    }

    #[test]
    fn a_box_heads_along_x_at_ry_0_and_along_z_at_minus_half_pi() {
        let b = GroundBox {
            center: [0.0, 10.0],
            length: 4.0,
            width: 2.0,
            ry: 0.0,
        };
        assert_eq!(b.front(), [2.0, 10.0]);
        let ahead = GroundBox {
            ry: -std::f64::consts::FRAC_PI_2,
            ..b
        };
        let f = ahead.front();
        assert!((f[0]).abs() < 1e-12 && (f[1] - 12.0).abs() < 1e-12, "{f:?}");
        let xs = ahead.corners().map(|p| p[0]);
        assert!(xs.iter().all(|x| (x.abs() - 1.0).abs() < 1e-12), "{xs:?}");
    }

    #[test]
    fn tracks_and_errors_are_drawn_where_they_are_in_their_colours() {
        let v = view();
        let at = |x: f64, z: f64| GroundBox {
            center: [x, z],
            length: 4.0,
            width: 2.0,
            ry: 0.0,
        };
        let marks = FrameMarks {
            title: "0014 frame 3".into(),
            subtitle: "2 tracks".into(),
            gt: vec![
                GtMark {
                    bbox: at(-10.0, 20.0),
                    missed: false,
                },
                GtMark {
                    bbox: at(10.0, 30.0),
                    missed: true,
                },
            ],
            tracks: vec![
                TrackMark {
                    bbox: at(-10.0, 20.0),
                    id: 7,
                    false_positive: false,
                },
                TrackMark {
                    bbox: at(0.0, 15.0),
                    id: 8,
                    false_positive: true,
                },
            ],
        };
        let c = draw(&v, &marks);
        let px = |x: f64, z: f64| {
            let [u, w] = v.pixel([x, z]);
            c.get(u.round() as i64, w.round() as i64)
        };
        // Inside the matched GT box: its fill; on its left edge the track's outline.
        assert_eq!(px(-10.0, 20.5), Some(C_GT_FILL));
        assert_eq!(px(-12.0, 20.5), Some(track_colour(7)));
        // The missed box's edge is drawn in the FN colour, the false track's in the FP colour,
        // and both are ringed (the ring's radius: half the diagonal + 4 px).
        assert_eq!(px(8.0, 30.5), Some(C_MISSED));
        assert_eq!(px(-2.0, 15.5), Some(C_FALSE));
        let r = 0.5 * 4f64.hypot(2.0) + 0.4;
        assert_eq!(px(10.0, 30.0 + r), Some(C_MISSED));
        assert_eq!(px(0.0, 15.0 - r), Some(C_FALSE));
        // A matched track is not ringed.
        assert_eq!(px(-10.0, 20.0 + r), Some(C_BACKGROUND));
        // Nothing where nothing is.
        assert_eq!(px(5.0, 5.5), Some(C_BACKGROUND));
    }
}
