//! Protocol A: the KITTI 3D MOT protocol of AB3DMOT (`docs/evaluation.md`, Part A).
//!
//! Matching on 3D IoU (default gate 0.25), a recall sweep over track-average scores giving
//! sAMOTA / AMOTA / AMOTP, and MOTA, MOTP, IDS, FRAG, FP, FN at the best sweep threshold.
//! The reference's quirks are reproduced: the frame range 0..=END, substring type selection,
//! the score drift (sequential re-averaging and overwrite in every pass), the stale "matched"
//! flag, G = TP + FN including matched ignored GT, and the sweep's label bookkeeping.
//!
//! Per-frame 3D IoU matrices are computed once per class and reused by all passes.

use super::{Class, EvalLine, SequenceInput};
use crate::dataset::kitti::label::TrackingLine;
use crate::error::Result;
use crate::tracking::assignment::linear_sum_assignment;
use crate::tracking::geometry::convex_intersection_area;
use serde::Serialize;
use std::collections::HashMap;

/// A 3D box as KITTI writes it: size, bottom-face centre in the rectified camera frame
/// (y down), rotation about the camera y axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KittiBox3 {
    pub h: f64,
    pub w: f64,
    pub l: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub ry: f64,
}

impl KittiBox3 {
    /// From KITTI's `h w l`, bottom-face centre and `ry`.
    pub fn new(hwl: [f64; 3], xyz: [f64; 3], ry: f64) -> Self {
        KittiBox3 {
            h: hwl[0],
            w: hwl[1],
            l: hwl[2],
            x: xyz[0],
            y: xyz[1],
            z: xyz[2],
            ry,
        }
    }

    pub fn from_line(t: &TrackingLine) -> Self {
        Self::new(t.hwl, t.xyz, t.ry)
    }

    /// Footprint corners in the (x, z) plane: the length along (cos ry, −sin ry), the width
    /// along (sin ry, cos ry).
    pub fn footprint(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.ry.sin_cos();
        let corner = |u: f64, v: f64| [self.x + u * c + v * s, self.z - u * s + v * c];
        let (hl, hw) = (self.l / 2.0, self.w / 2.0);
        [
            corner(hl, hw),
            corner(hl, -hw),
            corner(-hl, -hw),
            corner(-hl, hw),
        ]
    }

    fn volume(&self) -> f64 {
        self.w * self.l * self.h
    }
}

/// 3D IoU of two KITTI boxes (A.4): footprint intersection times vertical overlap over the
/// union of the volumes. 0 when the union is not positive.
pub fn iou3d(a: &KittiBox3, b: &KittiBox3) -> f64 {
    let h_ov = (a.y.min(b.y) - (a.y - a.h).max(b.y - b.h)).max(0.0);
    if h_ov <= 0.0 {
        return 0.0;
    }
    // Quick rejection: footprints whose circumscribed circles are apart cannot intersect.
    let (dx, dz) = (a.x - b.x, a.z - b.z);
    let ra = 0.5 * a.l.hypot(a.w);
    let rb = 0.5 * b.l.hypot(b.w);
    let reach = (ra + rb) * (1.0 + 1e-9) + 1e-9;
    if dx * dx + dz * dz > reach * reach {
        return 0.0;
    }
    let i_bev = convex_intersection_area(&a.footprint(), &b.footprint());
    let inter = i_bev * h_ov;
    let union = a.volume() + b.volume() - inter;
    if union.is_nan() || union <= 0.0 || !inter.is_finite() {
        return 0.0;
    }
    let iou = inter / union;
    if iou.is_finite() { iou.max(0.0) } else { 0.0 }
}

/// Intersection over the tracker box's own area, Protocol A's DontCare test (A.3): 0 when the
/// intersection has no positive width or height; no "+1 pixel".
pub fn ioa_own(own: &[f64; 4], region: &[f64; 4]) -> f64 {
    let w = own[2].min(region[2]) - own[0].max(region[0]);
    let h = own[3].min(region[3]) - own[1].max(region[1]);
    if w <= 0.0 || h <= 0.0 {
        return 0.0;
    }
    let area = (own[2] - own[0]) * (own[3] - own[1]);
    let r = w * h / area;
    if r.is_finite() { r } else { 0.0 }
}

/// One point of the recall sweep (A.8), as the reference lists it.
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    pub threshold: f64,
    /// The recall label r_k (not the recall reached).
    pub recall_label: f64,
    pub smota: f64,
    pub mota: f64,
    pub motp: f64,
    pub ids: u64,
    pub frag: u64,
    pub tp: u64,
    pub fp: u64,
    #[serde(rename = "fn")]
    pub fn_: u64,
}

/// Protocol A results of one class, pooled over the sequences.
#[derive(Debug, Clone, Serialize)]
pub struct Kitti3dResult {
    pub samota: f64,
    /// sAMOTA with each track's average score computed once from its boxes' own scores, not
    /// re-averaged pass after pass: the protocol without the score drift (A.10.1). Not a
    /// published number; it tells how much of `samota` the drift took.
    pub samota_without_drift: f64,
    pub amota: f64,
    pub amotp: f64,
    /// The single-threshold numbers below come from the final pass at `best_threshold`.
    pub mota: f64,
    pub motp: f64,
    pub moda: f64,
    pub ids: u64,
    pub frag: u64,
    pub fp: u64,
    #[serde(rename = "fn")]
    pub fn_: u64,
    /// Matched pairs, including matches to ignored GT.
    pub tp: u64,
    pub ignored_tp: u64,
    pub ignored_fn: u64,
    /// Non-ignored GT boxes.
    pub n_gt: u64,
    /// tp / (tp + fn).
    pub recall: f64,
    /// tp / (tp + fp).
    pub precision: f64,
    pub f1: f64,
    /// Fractions of the non-ignored GT trajectories.
    pub mt: f64,
    pub pt: f64,
    pub ml: f64,
    pub mt_count: u64,
    pub pt_count: u64,
    pub ml_count: u64,
    pub n_gt_trajectories: u64,
    pub n_ignored_trajectories: u64,
    pub best_threshold: f64,
    /// TP and FN of the full pass (τ = −10000); their sum is the sweep's G.
    pub full_pass_tp: u64,
    pub full_pass_fn: u64,
    pub n_sweep_points: usize,
    pub sweep: Vec<SweepPoint>,
}

/// The threshold of the "full" pass.
const FULL_PASS_THRESHOLD: f64 = -10000.0;
const NUM_SAMPLE_POINTS: usize = 41;
const NONE: usize = usize::MAX;

fn accepted_types(class: Class) -> &'static [&'static str] {
    match class {
        Class::Car => &["car", "van", "dontcare"],
        Class::Pedestrian => &["pedestrian", "person_sitting", "dontcare"],
        Class::Cyclist => &["cyclist", "dontcare"],
    }
}

fn neighbour_type(class: Class) -> Option<&'static str> {
    match class {
        Class::Car => Some("van"),
        Class::Pedestrian => Some("person_sitting"),
        Class::Cyclist => None,
    }
}

/// A.2: the lower-cased type contains one of the accepted strings.
fn selected(class: Class, kind: &str) -> bool {
    accepted_types(class).iter().any(|s| kind.contains(s))
}

/// The reference reads trunc and occ with `int(float(..))`.
fn as_int(v: f64) -> i64 {
    v.trunc() as i64
}

#[derive(Clone)]
struct Gt {
    ignored: bool,
    /// Index of the box's line in the sequence's ground truth.
    line: usize,
}

#[derive(Clone)]
struct Trk {
    track: usize,
    /// Index of the box's line in the sequence's tracker lines.
    line: usize,
    score: f64,
    /// Neighbour type, small, or in a DontCare region: ignored when unmatched and never
    /// matched before.
    ignorable: bool,
    /// Matched in some pass so far (the stale flag of A.10, quirk 3).
    valid: bool,
}

#[derive(Clone)]
struct FrameA {
    gt: Vec<usize>,
    trk: Vec<usize>,
    /// 1 − IoU3D, `gt.len() x trk.len()`, row-major.
    cost: Vec<f64>,
}

#[derive(Clone)]
struct SeqA {
    gts: Vec<Gt>,
    trks: Vec<Trk>,
    /// Box indices of each track, in frame order (file order within a frame).
    tracks: Vec<Vec<usize>>,
    frames: Vec<FrameA>,
    /// GT box indices of each GT object, in frame order.
    objects: Vec<Vec<usize>>,
}

/// Prepares one sequence for a class; `Err(note)` when the reference would skip the class.
fn prepare(seq: &SequenceInput, class: Class) -> std::result::Result<SeqA, String> {
    let n_eval = evaluated_frames(seq, class);
    let mut frames: Vec<FrameA> = (0..n_eval)
        .map(|_| FrameA {
            gt: Vec::new(),
            trk: Vec::new(),
            cost: Vec::new(),
        })
        .collect();
    let mut dc: Vec<Vec<[f64; 4]>> = vec![Vec::new(); n_eval];
    let gt = load_gt(seq, class, &mut frames, &mut dc);
    let sel = select_tracker_lines(seq, class)?;
    let trk = load_tracker(sel, class, &mut frames, &dc);
    for fr in frames.iter_mut() {
        let m = fr.trk.len();
        let mut cost = Vec::with_capacity(fr.gt.len() * m);
        for &g in &fr.gt {
            for &t in &fr.trk {
                cost.push(1.0 - iou3d(&gt.boxes[g], &trk.boxes[t]));
            }
        }
        fr.cost = cost;
    }
    Ok(SeqA {
        gts: gt.gts,
        trks: trk.trks,
        tracks: trk.tracks,
        frames,
        objects: gt.objects,
    })
}

/// The ground truth of a class in one sequence, as [`prepare`] builds it.
struct GtLoad {
    gts: Vec<Gt>,
    boxes: Vec<KittiBox3>,
    /// GT box indices of each object, in frame order.
    objects: Vec<Vec<usize>>,
}

/// The tracker boxes of a class in one sequence, as [`prepare`] builds them.
struct TrkLoad {
    trks: Vec<Trk>,
    boxes: Vec<KittiBox3>,
    /// Tracker box indices of each track.
    tracks: Vec<Vec<usize>>,
}

/// How many frames are evaluated: frames 0..=END (A.1), or up to the last GT frame of the
/// class if that is later.
fn evaluated_frames(seq: &SequenceInput, class: Class) -> usize {
    let last_gt = seq
        .gt
        .iter()
        .filter(|l| selected(class, &l.kind))
        .map(|l| l.line.frame as usize + 1)
        .max();
    (seq.n_frames as usize + 1).max(last_gt.unwrap_or(0))
}

/// The class's ground truth (A.2, A.3): boxes into their frames, DontCare regions into `dc`,
/// the ignored flag (occluded, truncated or the neighbour class), boxes grouped by object.
fn load_gt(
    seq: &SequenceInput,
    class: Class,
    frames: &mut [FrameA],
    dc: &mut [Vec<[f64; 4]>],
) -> GtLoad {
    let neighbour = neighbour_type(class);
    let mut gts = Vec::new();
    let mut boxes = Vec::new();
    let mut gt_frame: Vec<usize> = Vec::new();
    let mut objects: Vec<Vec<usize>> = Vec::new();
    let mut obj_of: HashMap<i64, usize> = HashMap::new();
    for (line, l) in seq.gt.iter().enumerate() {
        if !selected(class, &l.kind) {
            continue;
        }
        let t = &l.line;
        if t.track_id == -1 && l.kind != "dontcare" {
            continue;
        }
        let f = t.frame as usize;
        if l.kind == "dontcare" {
            dc[f].push(t.bbox);
            continue;
        }
        let obj = *obj_of.entry(t.track_id).or_insert_with(|| {
            objects.push(Vec::new());
            objects.len() - 1
        });
        let idx = gts.len();
        objects[obj].push(idx);
        frames[f].gt.push(idx);
        gts.push(Gt {
            ignored: as_int(t.occ) > 2 || as_int(t.trunc) > 0 || Some(l.kind.as_str()) == neighbour,
            line,
        });
        boxes.push(KittiBox3::from_line(t));
        gt_frame.push(f);
    }
    // Objects must list their boxes in frame order; GT files are not necessarily sorted.
    for o in objects.iter_mut() {
        o.sort_by_key(|&i| (gt_frame[i], i));
    }
    GtLoad {
        gts,
        boxes,
        objects,
    }
}

/// The class's tracker lines (A.2) with their indices, in frame order, file order within a
/// frame; a (frame, id) twice is the note of a skipped class (A.1).
fn select_tracker_lines(
    seq: &SequenceInput,
    class: Class,
) -> std::result::Result<Vec<(usize, &EvalLine)>, String> {
    let mut sel: Vec<(usize, &EvalLine)> = Vec::new();
    let mut seen: HashMap<(u32, i64), usize> = HashMap::new();
    for (line, l) in seq.tracker.iter().enumerate() {
        if !selected(class, &l.kind) {
            continue;
        }
        if l.line.track_id == -1 && l.kind != "dontcare" {
            continue;
        }
        if let Some(first) = seen.insert((l.line.frame, l.line.track_id), l.line_no) {
            return Err(format!(
                "{}:{}: track id {} occurs twice in frame {} (first on line {first}); \
                 the reference evaluator skips the class",
                seq.tracker_path.display(),
                l.line_no,
                l.line.track_id,
                l.line.frame
            ));
        }
        sel.push((line, l));
    }
    sel.sort_by_key(|(_, l)| l.line.frame);
    Ok(sel)
}

/// The tracker boxes into their frames (those beyond the evaluated frames only count towards
/// score averages, A.1), grouped by track, with the ignorable flag (A.3: neighbour class, at
/// most 25 px high, or mostly inside a DontCare region).
fn load_tracker(
    sel: Vec<(usize, &EvalLine)>,
    class: Class,
    frames: &mut [FrameA],
    dc: &[Vec<[f64; 4]>],
) -> TrkLoad {
    let neighbour = neighbour_type(class);
    let mut trks = Vec::with_capacity(sel.len());
    let mut boxes = Vec::with_capacity(sel.len());
    let mut tracks: Vec<Vec<usize>> = Vec::new();
    let mut track_of: HashMap<i64, usize> = HashMap::new();
    for (line, l) in sel {
        let t = &l.line;
        let track = *track_of.entry(t.track_id).or_insert_with(|| {
            tracks.push(Vec::new());
            tracks.len() - 1
        });
        let idx = trks.len();
        tracks[track].push(idx);
        let f = t.frame as usize;
        let mut ignorable = false;
        if let Some(fr) = frames.get_mut(f) {
            fr.trk.push(idx);
            let height = (t.bbox[1] - t.bbox[3]).abs();
            ignorable = Some(l.kind.as_str()) == neighbour
                || height <= 25.0
                || dc[f].iter().any(|d| ioa_own(&t.bbox, d) > 0.5);
        }
        trks.push(Trk {
            track,
            line,
            score: t.score.unwrap_or(-1.0),
            ignorable,
            valid: false,
        });
        boxes.push(KittiBox3::from_line(t));
    }
    TrkLoad {
        trks,
        boxes,
        tracks,
    }
}

#[derive(Debug, Default, Clone)]
struct PassStats {
    tp: u64,
    fp: u64,
    fn_: u64,
    n_gt: u64,
    itp: u64,
    ifn: u64,
    sum_iou: f64,
    ids: u64,
    frag: u64,
    mt: u64,
    pt: u64,
    ml: u64,
    n_traj: u64,
    n_ign_traj: u64,
    scores: Vec<f64>,
}

impl PassStats {
    fn mota(&self) -> f64 {
        if self.n_gt == 0 {
            return f64::NEG_INFINITY;
        }
        1.0 - (self.fn_ + self.fp + self.ids) as f64 / self.n_gt as f64
    }
    fn moda(&self) -> f64 {
        if self.n_gt == 0 {
            return f64::NEG_INFINITY;
        }
        1.0 - (self.fn_ + self.fp) as f64 / self.n_gt as f64
    }
    fn motp(&self) -> f64 {
        if self.tp == 0 {
            0.0
        } else {
            self.sum_iou / self.tp as f64
        }
    }
    fn smota(&self, r: f64) -> f64 {
        if self.n_gt == 0 {
            return 0.0;
        }
        let n = self.n_gt as f64;
        let e = (self.fn_ + self.fp + self.ids) as f64;
        let v = 1.0 - (e - (1.0 - r) * n) / (r * n);
        if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) }
    }
}

/// The errors of a pass, each a line of a sequence: `(index into the inputs, index into that
/// sequence's ground truth or tracker lines)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PassErrors {
    /// The threshold of the pass.
    pub threshold: f64,
    /// Non-ignored GT boxes left unmatched (FN).
    pub missed: Vec<(usize, usize)>,
    /// Tracker boxes counted as FP.
    pub false_positives: Vec<(usize, usize)>,
}

/// One pass at threshold `tau` over all sequences (A.5, A.6); `errors`, when given, receives
/// its FN and FP boxes.
fn run_pass(
    seqs: &mut [SeqA],
    tau: f64,
    max_cost: f64,
    drift: Drift,
    mut errors: Option<&mut PassErrors>,
) -> Result<PassStats> {
    let mut st = PassStats::default();
    let mut scratch = Scratch::default();
    for (si, seq) in seqs.iter_mut().enumerate() {
        let kept = track_scores(seq, tau, drift);
        scratch.gt_match.clear();
        scratch.gt_match.resize(seq.gts.len(), NONE);
        for f in 0..seq.frames.len() {
            let mut errs = errors.as_deref_mut().map(|e| (si, e));
            count_frame(seq, f, &kept, max_cost, &mut scratch, &mut st, &mut errs)?;
        }
        count_trajectories(seq, &scratch.gt_match, &mut st);
    }
    Ok(st)
}

/// Whether step 1 of a pass overwrites the boxes' scores with their track's average.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Drift {
    /// As the reference: overwritten, so the average drifts pass after pass (A.10.1).
    Reference,
    /// Not overwritten: every pass averages the boxes' own scores, to the same value.
    Without,
}

/// Step 1 of a pass (A.5): every track's score becomes the sequential average of its boxes'
/// current scores (with `Drift::Reference`, the boxes are overwritten with it: the drift);
/// returns which tracks are kept at `tau` (a NaN average always is).
fn track_scores(seq: &mut SeqA, tau: f64, drift: Drift) -> Vec<bool> {
    let mut kept = vec![true; seq.tracks.len()];
    for (k, boxes) in seq.tracks.iter().enumerate() {
        let mut sum = 0.0f64;
        for &b in boxes {
            sum += seq.trks[b].score;
        }
        let v = sum / boxes.len() as f64;
        if drift == Drift::Reference {
            for &b in boxes {
                seq.trks[b].score = v;
            }
        }
        kept[k] = v.partial_cmp(&tau) != Some(std::cmp::Ordering::Less);
    }
    kept
}

/// Buffers reused from frame to frame.
#[derive(Default)]
struct Scratch {
    /// The track each GT box of the sequence is matched to (`NONE`: unmatched).
    gt_match: Vec<usize>,
    sub: Vec<f64>,
    cols: Vec<usize>,
    trk_matched: Vec<bool>,
}

/// Steps 2 and 3 of a pass (A.5) in frame `f`: the assignment of GT to the kept tracker boxes,
/// then TP, FN, FP and the ignored counts; each matched GT box's track into `sc.gt_match`.
fn count_frame(
    seq: &mut SeqA,
    f: usize,
    kept: &[bool],
    max_cost: f64,
    sc: &mut Scratch,
    st: &mut PassStats,
    errors: &mut Option<(usize, &mut PassErrors)>,
) -> Result<()> {
    let fr = &seq.frames[f];
    let n = fr.gt.len();
    let mt = fr.trk.len();
    sc.cols.clear();
    sc.cols
        .extend((0..mt).filter(|&k| kept[seq.trks[fr.trk[k]].track]));
    let m = sc.cols.len();
    sc.trk_matched.clear();
    sc.trk_matched.resize(m, false);
    let mut gt_done = vec![false; n];
    if n > 0 && m > 0 {
        let big = n.min(m) as f64 + 2.0;
        sc.sub.clear();
        for i in 0..n {
            for &c in &sc.cols {
                let x = fr.cost[i * mt + c];
                sc.sub.push(if x <= max_cost { x } else { big });
            }
        }
        for (i, k) in linear_sum_assignment(&sc.sub, n, m)? {
            let c = sc.sub[i * m + k];
            if c > max_cost {
                continue;
            }
            let g = fr.gt[i];
            let trk = &mut seq.trks[fr.trk[sc.cols[k]]];
            trk.valid = true;
            sc.trk_matched[k] = true;
            gt_done[i] = true;
            sc.gt_match[g] = trk.track;
            st.tp += 1;
            st.sum_iou += 1.0 - c;
            st.scores.push(trk.score);
            if seq.gts[g].ignored {
                st.itp += 1;
            }
        }
    }
    for (i, &g) in fr.gt.iter().enumerate() {
        let ign = seq.gts[g].ignored;
        st.n_gt += u64::from(!ign);
        match (gt_done[i], ign) {
            (true, _) => {}
            (false, true) => st.ifn += 1,
            (false, false) => {
                st.fn_ += 1;
                if let Some((si, e)) = errors {
                    e.missed.push((*si, seq.gts[g].line));
                }
            }
        }
    }
    for (k, &c) in sc.cols.iter().enumerate() {
        let trk = &seq.trks[fr.trk[c]];
        if !sc.trk_matched[k] && (!trk.ignorable || trk.valid) {
            st.fp += 1;
            if let Some((si, e)) = errors {
                e.false_positives.push((*si, trk.line));
            }
        }
    }
    Ok(())
}

/// A.6 for one sequence: IDS, FRAG and MT/PT/ML of every GT trajectory from its matches.
fn count_trajectories(seq: &SeqA, gt_match: &[usize], st: &mut PassStats) {
    let mut ms: Vec<Option<usize>> = Vec::new();
    let mut ig: Vec<bool> = Vec::new();
    for obj in &seq.objects {
        st.n_traj += 1;
        ms.clear();
        ig.clear();
        for &g in obj {
            ms.push((gt_match[g] != NONE).then_some(gt_match[g]));
            ig.push(seq.gts[g].ignored);
        }
        let (ids, frag, class) = trajectory(&ms, &ig);
        st.ids += ids;
        st.frag += frag;
        match class {
            Traj::Ignored => st.n_ign_traj += 1,
            Traj::Mt => st.mt += 1,
            Traj::Pt => st.pt += 1,
            Traj::Ml => st.ml += 1,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Traj {
    Ignored,
    Mt,
    Pt,
    Ml,
}

/// IDS, FRAG and the MT/PT/ML class of one GT trajectory (A.6). `ms[j]` is the tracker track
/// matched at entry j, `ig[j]` the GT ignored flag.
fn trajectory(ms: &[Option<usize>], ig: &[bool]) -> (u64, u64, Traj) {
    let len = ms.len();
    if len == 0 || ig.iter().all(|&x| x) {
        return (0, 0, Traj::Ignored);
    }
    if ms.iter().all(|m| m.is_none()) {
        return (0, 0, Traj::Ml);
    }
    let (mut ids, mut frag) = (0u64, 0u64);
    let mut last = ms[0];
    let mut tracked = u64::from(ms[0].is_some());
    for j in 1..len {
        if ig[j] {
            last = None;
            continue;
        }
        if last.is_some() && ms[j - 1].is_some() && ms[j].is_some() && ms[j] != last {
            ids += 1;
        }
        if j < len - 1
            && ms[j - 1] != ms[j]
            && last.is_some()
            && ms[j].is_some()
            && ms[j + 1].is_some()
        {
            frag += 1;
        }
        if ms[j].is_some() {
            tracked += 1;
            last = ms[j];
        }
    }
    if len > 1 && !ig[len - 1] && ms[len - 1].is_some() && ms[len - 2] != ms[len - 1] {
        frag += 1;
    }
    let n_ign = ig.iter().filter(|&&x| x).count();
    let ratio = tracked as f64 / (len - n_ign) as f64;
    let class = if ratio > 0.8 {
        Traj::Mt
    } else if ratio < 0.2 {
        Traj::Ml
    } else {
        Traj::Pt
    };
    (ids, frag, class)
}

/// The sweep points (A.8): thresholds and recall labels from the full pass's scores and G.
pub fn sweep_thresholds(scores: &[f64], g: u64) -> Vec<(f64, f64)> {
    let mut s = scores.to_vec();
    s.sort_by(|a, b| b.total_cmp(a));
    let n = s.len();
    let g = g as f64;
    let step = 1.0 / (NUM_SAMPLE_POINTS as f64 - 1.0);
    let mut c = 0.0f64;
    let mut out = Vec::new();
    for (i, &score) in s.iter().enumerate() {
        let l = (i + 1) as f64 / g;
        let r = if i < n - 1 { (i + 2) as f64 / g } else { l };
        if i < n - 1 && (r - c) < (c - l) {
            continue;
        }
        out.push((score, c));
        c += step;
    }
    if !out.is_empty() {
        out.remove(0);
    }
    out
}

/// Protocol A for one class over all sequences, at the 3D IoU gate `iou_threshold`
/// (0.25 by default). Returns the result, or `None` with the reason when the reference would
/// skip the class (a repeated (frame, track id)); a note also accompanies a result computed
/// for a tracker without any line of the class (the reference skips such a class).
pub fn evaluate_class(
    inputs: &[SequenceInput],
    class: Class,
    iou_threshold: f64,
) -> Result<(Option<Kitti3dResult>, Option<String>)> {
    evaluate(inputs, class, iou_threshold, None)
}

/// The FN and FP boxes behind the MOTA of [`evaluate_class`] (its final pass); `None` when the
/// reference would skip the class.
pub fn final_pass_errors(
    inputs: &[SequenceInput],
    class: Class,
    iou_threshold: f64,
) -> Result<Option<PassErrors>> {
    let mut errors = PassErrors::default();
    let (r, _) = evaluate(inputs, class, iou_threshold, Some(&mut errors))?;
    Ok(r.map(|r| PassErrors {
        threshold: r.best_threshold,
        ..errors
    }))
}

/// What accompanies a result computed where the reference evaluator would skip the class
/// (missing result files, no tracker line of the class).
fn evaluation_note(inputs: &[SequenceInput], seqs: &[SeqA], class: Class) -> Option<String> {
    let mut notes = Vec::new();
    if inputs.iter().any(|s| s.tracker_missing) {
        notes.push(
            "result files are missing (evaluated as empty); the reference evaluator would skip \
             the class"
                .to_string(),
        );
    }
    if seqs.iter().all(|s| s.trks.is_empty()) {
        notes.push(format!(
            "no tracker line for {class}: the reference evaluator skips the class; \
             the numbers are those of an empty tracker"
        ));
    }
    (!notes.is_empty()).then(|| notes.join("; "))
}

/// The sum of sMOTA over the sweep `points` with the passes run without the score drift, on
/// sequences no pass has run on yet: the full pass first (for the stale flags of A.10.3),
/// then one pass per point.
fn smota_sum_without_drift(seqs: &mut [SeqA], points: &[(f64, f64)], max_cost: f64) -> Result<f64> {
    run_pass(seqs, FULL_PASS_THRESHOLD, max_cost, Drift::Without, None)?;
    let mut sum = 0.0f64;
    for &(tau, r) in points {
        sum += run_pass(seqs, tau, max_cost, Drift::Without, None)?.smota(r);
    }
    Ok(sum)
}

/// [`evaluate_class`], the final pass's errors into `errors` when given.
fn evaluate(
    inputs: &[SequenceInput],
    class: Class,
    iou_threshold: f64,
    errors: Option<&mut PassErrors>,
) -> Result<(Option<Kitti3dResult>, Option<String>)> {
    let mut seqs = Vec::with_capacity(inputs.len());
    for s in inputs {
        match prepare(s, class) {
            Ok(p) => seqs.push(p),
            Err(note) => return Ok((None, Some(note))),
        }
    }
    // Before any pass has overwritten a score.
    let mut undrifted = seqs.clone();
    let note = evaluation_note(inputs, &seqs, class);
    let max_cost = 1.0 - iou_threshold;

    let full = run_pass(
        &mut seqs,
        FULL_PASS_THRESHOLD,
        max_cost,
        Drift::Reference,
        None,
    )?;
    let points = sweep_thresholds(&full.scores, full.tp + full.fn_);
    let s_smota_without_drift = smota_sum_without_drift(&mut undrifted, &points, max_cost)?;
    let mut sweep = Vec::with_capacity(points.len());
    let (mut best_mota, mut best_tau) = (0.0f64, FULL_PASS_THRESHOLD);
    let (mut s_smota, mut s_mota, mut s_motp) = (0.0f64, 0.0f64, 0.0f64);
    for &(tau, r) in &points {
        let p = run_pass(&mut seqs, tau, max_cost, Drift::Reference, None)?;
        let pt = SweepPoint {
            threshold: tau,
            recall_label: r,
            smota: p.smota(r),
            mota: p.mota(),
            motp: p.motp(),
            ids: p.ids,
            frag: p.frag,
            tp: p.tp,
            fp: p.fp,
            fn_: p.fn_,
        };
        s_smota += pt.smota;
        s_mota += pt.mota;
        s_motp += pt.motp;
        if pt.mota > best_mota {
            best_mota = pt.mota;
            best_tau = tau;
        }
        sweep.push(pt);
    }
    let fin = run_pass(&mut seqs, best_tau, max_cost, Drift::Reference, errors)?;
    let denom = (NUM_SAMPLE_POINTS - 1) as f64;
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let recall = ratio(fin.tp, fin.tp + fin.fn_);
    let precision = ratio(fin.tp, fin.tp + fin.fp);
    let f1 = if recall + precision > 0.0 {
        2.0 * recall * precision / (recall + precision)
    } else {
        0.0
    };
    let n_traj = fin.n_traj - fin.n_ign_traj;
    Ok((
        Some(Kitti3dResult {
            samota: s_smota / denom,
            samota_without_drift: s_smota_without_drift / denom,
            amota: s_mota / denom,
            amotp: s_motp / denom,
            mota: fin.mota(),
            motp: fin.motp(),
            moda: fin.moda(),
            ids: fin.ids,
            frag: fin.frag,
            fp: fin.fp,
            fn_: fin.fn_,
            tp: fin.tp,
            ignored_tp: fin.itp,
            ignored_fn: fin.ifn,
            n_gt: fin.n_gt,
            recall,
            precision,
            f1,
            mt: ratio(fin.mt, n_traj),
            pt: ratio(fin.pt, n_traj),
            ml: ratio(fin.ml, n_traj),
            mt_count: fin.mt,
            pt_count: fin.pt,
            ml_count: fin.ml,
            n_gt_trajectories: fin.n_traj,
            n_ignored_trajectories: fin.n_ign_traj,
            best_threshold: best_tau,
            full_pass_tp: full.tp,
            full_pass_fn: full.fn_,
            n_sweep_points: sweep.len(),
            sweep,
        }),
        note,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(x: f64, y: f64, z: f64, h: f64, w: f64, l: f64, ry: f64) -> KittiBox3 {
        KittiBox3 {
            h,
            w,
            l,
            x,
            y,
            z,
            ry,
        }
    }

    #[test]
    fn c1_geometry() {
        let a = b(0.0, 1.6, 10.0, 1.5, 1.6, 3.9, 0.0);
        let o = b(0.03, 1.6, 10.04, 1.5, 1.6, 3.9, 0.0);
        let want = 3.87 * 1.56 * 1.5 / (2.0 * 9.36 - 3.87 * 1.56 * 1.5);
        assert!((iou3d(&a, &o) - want).abs() < 1e-12);
        assert!((iou3d(&a, &o) - 0.937046).abs() < 5e-7);
        // 90° rotation about the same centre.
        let a = b(1.0, 2.0, 5.0, 1.5, 2.0, 4.0, 0.0);
        let r = b(1.0, 2.0, 5.0, 1.5, 2.0, 4.0, std::f64::consts::FRAC_PI_2);
        assert!((iou3d(&a, &r) - 1.0 / 3.0).abs() < 1e-12);
        // y shifted by 0.5 m with h = 1.5.
        let s = b(1.0, 2.5, 5.0, 1.5, 2.0, 4.0, 0.0);
        assert!((iou3d(&a, &s) - 0.5).abs() < 1e-12);
        // ry = π/2, z shifted by 2 m: the length lies along z.
        let p = b(1.0, 2.0, 5.0, 1.5, 2.0, 4.0, std::f64::consts::FRAC_PI_2);
        let q = b(1.0, 2.0, 7.0, 1.5, 2.0, 4.0, std::f64::consts::FRAC_PI_2);
        assert!((iou3d(&p, &q) - 1.0 / 3.0).abs() < 1e-12);
        // Identical rotated boxes: exactly 1 (the reference's clipping fails here).
        let t = b(3.0, 1.0, 20.0, 1.5, 1.6, 3.9, 0.3);
        assert!((iou3d(&t, &t) - 1.0).abs() < 1e-12);
        // Far apart, degenerate.
        assert_eq!(iou3d(&a, &b(50.0, 2.0, 5.0, 1.5, 2.0, 4.0, 0.0)), 0.0);
        let z = b(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        assert_eq!(iou3d(&z, &z), 0.0);
    }

    #[test]
    fn footprint_orientation() {
        let f = b(0.0, 0.0, 0.0, 1.0, 2.0, 4.0, 0.0).footprint();
        // ry = 0: length along +x.
        assert_eq!(f[0], [2.0, 1.0]);
        let f = b(0.0, 0.0, 0.0, 1.0, 2.0, 4.0, std::f64::consts::FRAC_PI_2).footprint();
        assert!((f[0][0] - 1.0).abs() < 1e-12 && (f[0][1] + 2.0).abs() < 1e-12);
    }

    #[test]
    fn ioa() {
        assert_eq!(
            ioa_own(&[120.0, 110.0, 280.0, 190.0], &[100.0, 100.0, 300.0, 200.0]),
            1.0
        );
        assert_eq!(
            ioa_own(&[0.0, 0.0, 10.0, 10.0], &[5.0, 0.0, 20.0, 10.0]),
            0.5
        );
        assert_eq!(
            ioa_own(&[0.0, 0.0, 10.0, 10.0], &[10.0, 0.0, 20.0, 10.0]),
            0.0
        );
    }

    fn run(ms: &[Option<usize>]) -> (u64, u64) {
        let ig = vec![false; ms.len()];
        let (i, f, _) = trajectory(ms, &ig);
        (i, f)
    }

    #[test]
    fn a6_table() {
        let (o, n) = (Some(1), None);
        let two = Some(2);
        assert_eq!(run(&[o, o, two, two]), (1, 1));
        assert_eq!(run(&[o, o, o, o, two]), (1, 1));
        assert_eq!(run(&[o, two, n]), (1, 0));
        assert_eq!(run(&[o, n, o, o]), (0, 1));
        assert_eq!(run(&[o, n, two, two]), (0, 1));
        assert_eq!(run(&[o, n, o]), (0, 1));
        assert_eq!(run(&[n, o, o]), (0, 0));
        assert_eq!(run(&[n, o]), (0, 1));
        assert_eq!(run(&[o, n, two, n]), (0, 0));
        // Two tracks that swap ids: one switch for each GT object.
        assert_eq!(run(&[o, o, two, two]).0 + run(&[two, two, o, o]).0, 2);
    }

    #[test]
    fn trajectory_classes() {
        let (o, n, two) = (Some(1), None, Some(2));
        assert_eq!(trajectory(&[o, o], &[true, true]).2, Traj::Ignored);
        assert_eq!(trajectory(&[n, n], &[false, false]).2, Traj::Ml);
        assert_eq!(trajectory(&[o, o, o, o, o], &[false; 5]).2, Traj::Mt);
        assert_eq!(trajectory(&[o, n, n, n, n], &[false; 5]).2, Traj::Pt);
        // Entry 0 counts when ignored (quirk): tracked 2 of 1 non-ignored entries.
        assert_eq!(trajectory(&[o, o], &[true, false]).2, Traj::Mt);
        // An ignored entry resets the last id: no switch.
        assert_eq!(
            trajectory(&[o, o, two, two], &[false, true, false, false]).0,
            0
        );
    }

    #[test]
    fn sweep_labels() {
        // 50 equal scores, G = 50: 40 points, labels by repeated addition.
        let t = sweep_thresholds(&[1.0; 50], 50);
        assert_eq!(t.len(), 40);
        assert_eq!(t[39].1, 1.0000000000000004);
        assert_eq!(t[0].1, 0.025);
        // N = 10: 9 points.
        assert_eq!(sweep_thresholds(&[1.0; 10], 10).len(), 9);
        assert_eq!(sweep_thresholds(&[1.0; 39], 39).len(), 38);
        assert_eq!(sweep_thresholds(&[1.0; 40], 40).len(), 39);
        // Gap: 45 matches of G = 50: 36 points, labels up to 0.9.
        let t = sweep_thresholds(&[1.0; 45], 50);
        assert_eq!(t.len(), 36);
        assert!((t[35].1 - 0.9).abs() < 1e-12);
        assert!(sweep_thresholds(&[], 10).is_empty());
        // Descending order of thresholds.
        let t = sweep_thresholds(&[1.0, 3.0, 2.0, 5.0], 4);
        assert!(t.windows(2).all(|w| w[0].0 >= w[1].0));
    }
}
