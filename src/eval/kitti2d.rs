//! Protocol B: the TrackEval KITTI 2D box protocol (`docs/evaluation.md`, Part B).
//!
//! Per class (car with distractor van, pedestrian with distractor person): the per-frame
//! preprocessing of B.2, then HOTA (B.4), CLEAR (B.5) and Identity (B.6) per sequence,
//! combined over the sequences as the reference does.

use super::{Class, EvalLine, SequenceInput};
use crate::error::{Error, ParseError, Result};
use crate::tracking::assignment::maximize;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

/// Machine epsilon of f64, the reference's `np.finfo('float').eps`.
const EPS: f64 = f64::EPSILON;
const N_ALPHA: usize = 19;

/// The localisation thresholds α_k = 0.05 + 0.05·k, k = 0..18.
pub fn alphas() -> [f64; N_ALPHA] {
    let mut a = [0.0; N_ALPHA];
    for (k, x) in a.iter_mut().enumerate() {
        *x = 0.05 + 0.05 * k as f64;
    }
    a
}

/// 2D IoU of boxes `[x1, y1, x2, y2]` (B.3): 0 when either area or the union is ≤ ε.
pub fn iou2d(a: &[f64; 4], b: &[f64; 4]) -> f64 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let area_a = (a[2] - a[0]) * (a[3] - a[1]);
    let area_b = (b[2] - b[0]) * (b[3] - b[1]);
    let union = area_a + area_b - inter;
    if area_a <= EPS || area_b <= EPS || union <= EPS {
        return 0.0;
    }
    let v = inter / union;
    if v.is_finite() { v } else { 0.0 }
}

/// Intersection over the own area of `own` (B.2 step 5); 0 when the own area is ≤ ε.
fn ioa(own: &[f64; 4], region: &[f64; 4]) -> f64 {
    let iw = (own[2].min(region[2]) - own[0].max(region[0])).max(0.0);
    let ih = (own[3].min(region[3]) - own[1].max(region[1])).max(0.0);
    let area = (own[2] - own[0]) * (own[3] - own[1]);
    if area <= EPS {
        return 0.0;
    }
    let v = iw * ih / area;
    if v.is_finite() { v } else { 0.0 }
}

/// Protocol B results of one class, combined over the sequences.
#[derive(Debug, Clone, Serialize)]
pub struct Kitti2dResult {
    /// HOTA and its components, means over the 19 α.
    pub hota: f64,
    pub deta: f64,
    pub assa: f64,
    pub loca: f64,
    pub detre: f64,
    pub detpr: f64,
    pub assre: f64,
    pub asspr: f64,
    pub owta: f64,
    /// At α = 0.05.
    pub hota0: f64,
    pub loca0: f64,
    pub hotaloca0: f64,
    pub alphas: Vec<f64>,
    pub hota_per_alpha: Vec<f64>,
    pub deta_per_alpha: Vec<f64>,
    pub assa_per_alpha: Vec<f64>,
    pub loca_per_alpha: Vec<f64>,
    pub hota_tp_per_alpha: Vec<u64>,
    pub hota_fn_per_alpha: Vec<u64>,
    pub hota_fp_per_alpha: Vec<u64>,
    /// CLEAR at IoU 0.5.
    pub mota: f64,
    pub motp: f64,
    pub moda: f64,
    /// TrackEval's CLEAR "sMOTA" (unrelated to Protocol A's).
    pub clr_smota: f64,
    pub idsw: u64,
    pub frag: u64,
    pub mt: u64,
    pub pt: u64,
    pub ml: u64,
    pub clr_tp: u64,
    pub clr_fn: u64,
    pub clr_fp: u64,
    /// Identity at IoU 0.5.
    pub idf1: f64,
    pub idr: f64,
    pub idp: f64,
    pub idtp: u64,
    pub idfn: u64,
    pub idfp: u64,
    /// After preprocessing.
    pub n_gt_dets: u64,
    pub n_tracker_dets: u64,
    pub n_gt_ids: u64,
    pub n_tracker_ids: u64,
}

struct FrameB {
    gt: Vec<usize>,
    trk: Vec<usize>,
    /// 2D IoU, `gt.len() x trk.len()`, row-major.
    sim: Vec<f64>,
}

struct SeqB {
    frames: Vec<FrameB>,
    n_gt_ids: usize,
    n_trk_ids: usize,
    n_gt_dets: usize,
    n_trk_dets: usize,
}

fn as_int(v: f64) -> i64 {
    v.trunc() as i64
}

fn names(class: Class) -> Option<(&'static str, &'static str)> {
    match class {
        Class::Car => Some(("car", "van")),
        Class::Pedestrian => Some(("pedestrian", "person")),
        Class::Cyclist => None,
    }
}

/// B.1 and B.2 for one sequence.
fn preprocess(seq: &SequenceInput, class: Class) -> Result<SeqB> {
    let (c, d) = names(class)
        .ok_or_else(|| Error::Usage(format!("protocol B does not evaluate the class {class}")))?;
    let t_len = seq.n_frames as usize;
    check_frames(seq, t_len)?;
    let (gt_c, regions, trk_c) = candidates(seq, c, d, t_len);
    let mut gt_id_of: HashMap<i64, usize> = HashMap::new();
    let mut trk_id_of: HashMap<i64, usize> = HashMap::new();
    let mut frames = Vec::with_capacity(t_len);
    let (mut n_gt_dets, mut n_trk_dets) = (0, 0);
    for f in 0..t_len {
        let (gs, ts) = (&gt_c[f], &trk_c[f]);
        let (n, m) = (gs.len(), ts.len());
        let mut sim = vec![0.0; n * m];
        for (r, &g) in gs.iter().enumerate() {
            for (k, &t) in ts.iter().enumerate() {
                sim[r * m + k] = iou2d(&seq.gt[g].line.bbox, &seq.tracker[t].line.bbox);
            }
        }
        let remove = removed_tracker_boxes(seq, gs, ts, &sim, &regions[f], d)?;
        let keep_gt: Vec<usize> = (0..n)
            .filter(|&r| {
                let g = &seq.gt[gs[r]];
                g.kind == c && as_int(g.line.occ) <= 2 && as_int(g.line.trunc) <= 0
            })
            .collect();
        let keep_trk: Vec<usize> = (0..m).filter(|&k| !remove[k]).collect();
        let gt_lines = keep_gt.iter().map(|&r| &seq.gt[gs[r]]);
        let gt_ids = frame_ids(
            gt_lines,
            &mut gt_id_of,
            &seq.gt_path,
            "ground-truth id",
            f,
            "",
        )?;
        let trk_lines = keep_trk.iter().map(|&k| &seq.tracker[ts[k]]);
        let for_class = format!(" for {class}");
        let trk_path = &seq.tracker_path;
        let trk_ids = frame_ids(
            trk_lines,
            &mut trk_id_of,
            trk_path,
            "track id",
            f,
            &for_class,
        )?;
        let mk = keep_trk.len();
        let mut ksim = Vec::with_capacity(keep_gt.len() * mk);
        for &r in &keep_gt {
            for &k in &keep_trk {
                ksim.push(sim[r * m + k]);
            }
        }
        n_gt_dets += gt_ids.len();
        n_trk_dets += trk_ids.len();
        frames.push(FrameB {
            gt: gt_ids,
            trk: trk_ids,
            sim: ksim,
        });
    }
    Ok(SeqB {
        frames,
        n_gt_ids: gt_id_of.len(),
        n_trk_ids: trk_id_of.len(),
        n_gt_dets,
        n_trk_dets,
    })
}

/// B.1: a line beyond the sequence's frames is an error (of the lines the reference keeps:
/// ignore regions and lines with a non-negative id).
fn check_frames(seq: &SequenceInput, t_len: usize) -> Result<()> {
    let beyond = seq
        .gt
        .iter()
        .filter(|l| l.kind == "dontcare" || l.line.track_id >= 0)
        .map(|l| (&seq.gt_path, l))
        .chain(
            seq.tracker
                .iter()
                .filter(|l| l.line.track_id >= 0)
                .map(|l| (&seq.tracker_path, l)),
        )
        .find(|(_, l)| l.line.frame as usize >= t_len);
    match beyond {
        Some((path, l)) => Err(ParseError::new(
            path,
            l.line_no,
            format!(
                "frame {} is outside the sequence's {} frames",
                l.line.frame, t_len
            ),
        )
        .into()),
        None => Ok(()),
    }
}

/// Per frame: the ground-truth candidates of the class `c` or its neighbour `d` (indices into
/// `seq.gt`), the ignore regions, and the tracker candidates of `c` (indices into
/// `seq.tracker`).
#[allow(clippy::type_complexity)]
fn candidates(
    seq: &SequenceInput,
    c: &str,
    d: &str,
    t_len: usize,
) -> (Vec<Vec<usize>>, Vec<Vec<[f64; 4]>>, Vec<Vec<usize>>) {
    let mut gt_c: Vec<Vec<usize>> = vec![Vec::new(); t_len];
    let mut regions: Vec<Vec<[f64; 4]>> = vec![Vec::new(); t_len];
    let mut trk_c: Vec<Vec<usize>> = vec![Vec::new(); t_len];
    for (i, l) in seq.gt.iter().enumerate() {
        let f = l.line.frame as usize;
        if l.kind == "dontcare" {
            regions[f].push(l.line.bbox);
        } else if l.line.track_id >= 0 && (l.kind == c || l.kind == d) {
            gt_c[f].push(i);
        }
    }
    for (i, l) in seq.tracker.iter().enumerate() {
        if l.line.track_id >= 0 && l.kind == c {
            trk_c[l.line.frame as usize].push(i);
        }
    }
    (gt_c, regions, trk_c)
}

/// B.2 for one frame: which tracker boxes are removed — those matched (IoU ≥ 0.5, optimal) to
/// a neighbour-class, occluded or truncated ground-truth box, and unmatched ones that are too
/// small or mostly inside an ignore region. `sim` is the IoU of GT `gs[r]` and tracker `ts[k]`
/// at `r · |ts| + k`.
fn removed_tracker_boxes(
    seq: &SequenceInput,
    gs: &[usize],
    ts: &[usize],
    sim: &[f64],
    regions: &[[f64; 4]],
    d: &str,
) -> Result<Vec<bool>> {
    let (n, m) = (gs.len(), ts.len());
    let mut matched = vec![false; m];
    let mut remove = vec![false; m];
    if n > 0 && m > 0 {
        let w: Vec<f64> = sim
            .iter()
            .map(|&s| if s < 0.5 - EPS { 0.0 } else { s })
            .collect();
        let pairs = maximize(&w, n, m)?;
        for (r, k) in pairs {
            if w[r * m + k] > EPS {
                matched[k] = true;
                let g = &seq.gt[gs[r]];
                if g.kind == d || as_int(g.line.occ) > 2 || as_int(g.line.trunc) > 0 {
                    remove[k] = true;
                }
            }
        }
    }
    for k in 0..m {
        if matched[k] {
            continue;
        }
        let b = &seq.tracker[ts[k]].line.bbox;
        if b[3] - b[1] <= 25.0 + EPS || regions.iter().any(|rg| ioa(b, rg) > 0.5 + EPS) {
            remove[k] = true;
        }
    }
    Ok(remove)
}

/// The dense ids (by first appearance, `id_of`) of one frame's kept lines; an id twice in the
/// frame is an error at its line (B.2: ids are unique per frame after preprocessing), worded
/// "`what` N occurs twice in frame F`suffix`".
fn frame_ids<'a>(
    lines: impl Iterator<Item = &'a EvalLine>,
    id_of: &mut HashMap<i64, usize>,
    path: &std::path::Path,
    what: &str,
    frame: usize,
    suffix: &str,
) -> Result<Vec<usize>> {
    let mut ids = Vec::new();
    for l in lines {
        let next = id_of.len();
        let id = *id_of.entry(l.line.track_id).or_insert(next);
        if ids.contains(&id) {
            let msg = format!(
                "{what} {} occurs twice in frame {frame}{suffix}",
                l.line.track_id
            );
            return Err(ParseError::new(path, l.line_no, msg).into());
        }
        ids.push(id);
    }
    Ok(ids)
}

#[derive(Default)]
struct HotaAcc {
    tp: [u64; N_ALPHA],
    fn_: [u64; N_ALPHA],
    fp: [u64; N_ALPHA],
    /// Σ over sequences of the per-sequence value times its TP (the reference's weighting).
    loca_w: [f64; N_ALPHA],
    assa_w: [f64; N_ALPHA],
    assre_w: [f64; N_ALPHA],
    asspr_w: [f64; N_ALPHA],
}

/// HOTA (B.4) of one sequence, added to `acc`: the global alignment, the per-α matches, then
/// the association scores of the matched id pairs.
fn hota_sequence(s: &SeqB, acc: &mut HotaAcc) -> Result<()> {
    if s.n_trk_dets == 0 {
        for a in 0..N_ALPHA {
            acc.fn_[a] += s.n_gt_dets as u64;
        }
        return Ok(());
    }
    if s.n_gt_dets == 0 {
        for a in 0..N_ALPHA {
            acc.fp[a] += s.n_trk_dets as u64;
        }
        return Ok(());
    }
    let al = global_alignment(s);
    let m = hota_matches(s, &al, acc)?;
    let mut ass = [0.0f64; N_ALPHA];
    let mut assre = [0.0f64; N_ALPHA];
    let mut asspr = [0.0f64; N_ALPHA];
    for (&(i, j), c) in &m.counts {
        for a in 0..N_ALPHA {
            let mc = c[a] as f64;
            if c[a] == 0 {
                continue;
            }
            let (g, t) = (al.gt_count[i] as f64, al.trk_count[j] as f64);
            ass[a] += mc * (mc / (g + t - mc).max(1.0));
            assre[a] += mc * (mc / g.max(1.0));
            asspr[a] += mc * (mc / t.max(1.0));
        }
    }
    for a in 0..N_ALPHA {
        let t = m.tp[a] as f64;
        let tmax = t.max(1.0);
        acc.tp[a] += m.tp[a];
        acc.assa_w[a] += ass[a] / tmax * t;
        acc.assre_w[a] += assre[a] / tmax * t;
        acc.asspr_w[a] += asspr[a] / tmax * t;
        acc.loca_w[a] += m.loc[a].max(1e-10) / t.max(1e-10) * t;
    }
    Ok(())
}

/// HOTA's global alignment of one sequence: how often each id occurs, and the alignment score
/// of every (GT id, tracker id) pair from their potential matches over the frames.
struct Alignment {
    /// `score[g · n_trk_ids + t]`.
    score: Vec<f64>,
    gt_count: Vec<u64>,
    trk_count: Vec<u64>,
}

/// HOTA's per-α matches of one sequence (on the aligned similarity, optimal per frame): TP
/// count and summed similarity per α, and the matches of every id pair per α. FN and FP go
/// into `acc` directly. The id pairs are kept in order, so that the association sums are
/// added in the same order on every run (a hash map's order changed their last bits).
struct HotaMatches {
    tp: [u64; N_ALPHA],
    loc: [f64; N_ALPHA],
    counts: BTreeMap<(usize, usize), [u64; N_ALPHA]>,
}

/// The global alignment (B.4): potential matches `sim / (row sum + column sum − sim)` summed
/// per id pair, then `A = pot / (n_g + n_t − pot)`.
fn global_alignment(s: &SeqB) -> Alignment {
    let (ng, nt) = (s.n_gt_ids, s.n_trk_ids);
    let mut pot = vec![0.0f64; ng * nt];
    let mut gc = vec![0u64; ng];
    let mut tc = vec![0u64; nt];
    for fr in &s.frames {
        let (n, m) = (fr.gt.len(), fr.trk.len());
        for &g in &fr.gt {
            gc[g] += 1;
        }
        for &t in &fr.trk {
            tc[t] += 1;
        }
        if n == 0 || m == 0 {
            continue;
        }
        let rs: Vec<f64> = fr.sim.chunks_exact(m).map(|row| row.iter().sum()).collect();
        let mut cs = vec![0.0f64; m];
        for row in fr.sim.chunks_exact(m) {
            for (c, v) in cs.iter_mut().zip(row) {
                *c += v;
            }
        }
        for i in 0..n {
            for j in 0..m {
                let v = fr.sim[i * m + j];
                let den = cs[j] + rs[i] - v;
                if den > EPS {
                    pot[fr.gt[i] * nt + fr.trk[j]] += v / den;
                }
            }
        }
    }
    let mut score = vec![0.0f64; ng * nt];
    for i in 0..ng {
        for j in 0..nt {
            let p = pot[i * nt + j];
            score[i * nt + j] = p / ((gc[i] + tc[j]) as f64 - p);
        }
    }
    Alignment {
        score,
        gt_count: gc,
        trk_count: tc,
    }
}

/// The per-frame matches of HOTA (B.4): optimal on `alignment × similarity`, a pair counting
/// at α when its similarity is ≥ α.
fn hota_matches(s: &SeqB, al: &Alignment, acc: &mut HotaAcc) -> Result<HotaMatches> {
    let nt = s.n_trk_ids;
    let alpha = alphas();
    let mut out = HotaMatches {
        tp: [0u64; N_ALPHA],
        loc: [0.0f64; N_ALPHA],
        counts: BTreeMap::new(),
    };
    for fr in &s.frames {
        let (n, m) = (fr.gt.len(), fr.trk.len());
        if n == 0 {
            for a in 0..N_ALPHA {
                acc.fp[a] += m as u64;
            }
            continue;
        }
        if m == 0 {
            for a in 0..N_ALPHA {
                acc.fn_[a] += n as u64;
            }
            continue;
        }
        let mut score = vec![0.0f64; n * m];
        for i in 0..n {
            for j in 0..m {
                score[i * m + j] = al.score[fr.gt[i] * nt + fr.trk[j]] * fr.sim[i * m + j];
            }
        }
        let pairs = maximize(&score, n, m)?;
        for (a, &alpha_a) in alpha.iter().enumerate() {
            let mut k = 0u64;
            for &(i, j) in &pairs {
                let v = fr.sim[i * m + j];
                if v >= alpha_a - EPS {
                    k += 1;
                    out.loc[a] += v;
                    out.counts
                        .entry((fr.gt[i], fr.trk[j]))
                        .or_insert([0; N_ALPHA])[a] += 1;
                }
            }
            out.tp[a] += k;
            acc.fn_[a] += n as u64 - k;
            acc.fp[a] += m as u64 - k;
        }
    }
    Ok(out)
}

#[derive(Default)]
struct ClearAcc {
    tp: u64,
    fn_: u64,
    fp: u64,
    idsw: u64,
    mt: u64,
    pt: u64,
    ml: u64,
    frag: u64,
    motp_sum: f64,
}

fn clear_sequence(s: &SeqB, acc: &mut ClearAcc) -> Result<()> {
    if s.n_trk_dets == 0 {
        acc.fn_ += s.n_gt_dets as u64;
        acc.ml += s.n_gt_ids as u64;
        return Ok(());
    }
    if s.n_gt_dets == 0 {
        acc.fp += s.n_trk_dets as u64;
        return Ok(());
    }
    const NONE: usize = usize::MAX;
    let ng = s.n_gt_ids;
    let mut present = vec![0u64; ng];
    let mut matched = vec![0u64; ng];
    let mut starts = vec![0u64; ng];
    let mut last = vec![NONE; ng];
    let mut prev = vec![NONE; ng];
    let mut motp_sum = 0.0f64;
    for fr in &s.frames {
        let (n, m) = (fr.gt.len(), fr.trk.len());
        if n == 0 {
            acc.fp += m as u64;
            continue;
        }
        if m == 0 {
            acc.fn_ += n as u64;
            for &g in &fr.gt {
                present[g] += 1;
            }
            continue;
        }
        let mut score = vec![0.0f64; n * m];
        for i in 0..n {
            for j in 0..m {
                let v = fr.sim[i * m + j];
                score[i * m + j] = if v < 0.5 - EPS {
                    0.0
                } else {
                    1000.0 * f64::from(u8::from(prev[fr.gt[i]] == fr.trk[j])) + v
                };
            }
        }
        let pairs = maximize(&score, n, m)?;
        let pairs: Vec<(usize, usize)> = pairs
            .into_iter()
            .filter(|&(i, j)| score[i * m + j] > EPS)
            .collect();
        for &(i, j) in &pairs {
            let (g, t) = (fr.gt[i], fr.trk[j]);
            if last[g] != NONE && last[g] != t {
                acc.idsw += 1;
            }
        }
        for &g in &fr.gt {
            present[g] += 1;
        }
        let was_tracked: Vec<bool> = prev.iter().map(|&p| p != NONE).collect();
        prev.fill(NONE);
        for &(i, j) in &pairs {
            let (g, t) = (fr.gt[i], fr.trk[j]);
            matched[g] += 1;
            last[g] = t;
            prev[g] = t;
            motp_sum += fr.sim[i * m + j];
        }
        for &(i, _) in &pairs {
            let g = fr.gt[i];
            if !was_tracked[g] {
                starts[g] += 1;
            }
        }
        let k = pairs.len() as u64;
        acc.tp += k;
        acc.fn_ += n as u64 - k;
        acc.fp += m as u64 - k;
    }
    let (mut mt, mut pt) = (0u64, 0u64);
    for g in 0..ng {
        if present[g] == 0 {
            continue;
        }
        let r = matched[g] as f64 / present[g] as f64;
        if r > 0.8 {
            mt += 1;
        } else if r >= 0.2 {
            pt += 1;
        }
    }
    acc.mt += mt;
    acc.pt += pt;
    acc.ml += ng as u64 - mt - pt;
    acc.frag += starts.iter().map(|&x| x.saturating_sub(1)).sum::<u64>();
    acc.motp_sum += motp_sum;
    Ok(())
}

#[derive(Default)]
struct IdAcc {
    idtp: u64,
    idfn: u64,
    idfp: u64,
}

fn identity_sequence(s: &SeqB, acc: &mut IdAcc) -> Result<()> {
    if s.n_trk_dets == 0 {
        acc.idfn += s.n_gt_dets as u64;
        return Ok(());
    }
    if s.n_gt_dets == 0 {
        acc.idfp += s.n_trk_dets as u64;
        return Ok(());
    }
    let (ng, nt) = (s.n_gt_ids, s.n_trk_ids);
    let mut pot = vec![0.0f64; ng * nt];
    for fr in &s.frames {
        let m = fr.trk.len();
        for (i, &g) in fr.gt.iter().enumerate() {
            for (j, &t) in fr.trk.iter().enumerate() {
                if fr.sim[i * m + j] >= 0.5 {
                    pot[g * nt + t] += 1.0;
                }
            }
        }
    }
    let pairs = maximize(&pot, ng, nt)?;
    let idtp: u64 = pairs.iter().map(|&(i, j)| pot[i * nt + j] as u64).sum();
    acc.idtp += idtp;
    acc.idfn += s.n_gt_dets as u64 - idtp;
    acc.idfp += s.n_trk_dets as u64 - idtp;
    Ok(())
}

/// Protocol B for one class (car or pedestrian) over all sequences.
pub fn evaluate_class(inputs: &[SequenceInput], class: Class) -> Result<Kitti2dResult> {
    let mut h = HotaAcc::default();
    let mut c = ClearAcc::default();
    let mut id = IdAcc::default();
    let (mut n_gt_dets, mut n_trk_dets, mut n_gt_ids, mut n_trk_ids) = (0u64, 0u64, 0u64, 0u64);
    for seq in inputs {
        let s = preprocess(seq, class)?;
        hota_sequence(&s, &mut h)?;
        clear_sequence(&s, &mut c)?;
        identity_sequence(&s, &mut id)?;
        n_gt_dets += s.n_gt_dets as u64;
        n_trk_dets += s.n_trk_dets as u64;
        n_gt_ids += s.n_gt_ids as u64;
        n_trk_ids += s.n_trk_ids as u64;
    }

    let mut deta = [0.0; N_ALPHA];
    let mut detre = [0.0; N_ALPHA];
    let mut detpr = [0.0; N_ALPHA];
    let mut assa = [0.0; N_ALPHA];
    let mut assre = [0.0; N_ALPHA];
    let mut asspr = [0.0; N_ALPHA];
    let mut loca = [0.0; N_ALPHA];
    let mut hota = [0.0; N_ALPHA];
    let mut owta = [0.0; N_ALPHA];
    for a in 0..N_ALPHA {
        let (tp, fn_, fp) = (h.tp[a] as f64, h.fn_[a] as f64, h.fp[a] as f64);
        assa[a] = h.assa_w[a] / tp.max(1.0);
        assre[a] = h.assre_w[a] / tp.max(1.0);
        asspr[a] = h.asspr_w[a] / tp.max(1.0);
        loca[a] = h.loca_w[a].max(1e-10) / tp.max(1e-10);
        detre[a] = tp / (tp + fn_).max(1.0);
        detpr[a] = tp / (tp + fp).max(1.0);
        deta[a] = tp / (tp + fn_ + fp).max(1.0);
        hota[a] = (deta[a] * assa[a]).sqrt();
        owta[a] = (detre[a] * assa[a]).sqrt();
    }
    let mean = |v: &[f64; N_ALPHA]| v.iter().sum::<f64>() / N_ALPHA as f64;

    let gt_total = (c.tp + c.fn_).max(1) as f64;
    let tp = c.tp as f64;
    let idtp = id.idtp as f64;
    Ok(Kitti2dResult {
        hota: mean(&hota),
        deta: mean(&deta),
        assa: mean(&assa),
        loca: mean(&loca),
        detre: mean(&detre),
        detpr: mean(&detpr),
        assre: mean(&assre),
        asspr: mean(&asspr),
        owta: mean(&owta),
        hota0: hota[0],
        loca0: loca[0],
        hotaloca0: hota[0] * loca[0],
        alphas: alphas().to_vec(),
        hota_per_alpha: hota.to_vec(),
        deta_per_alpha: deta.to_vec(),
        assa_per_alpha: assa.to_vec(),
        loca_per_alpha: loca.to_vec(),
        hota_tp_per_alpha: h.tp.to_vec(),
        hota_fn_per_alpha: h.fn_.to_vec(),
        hota_fp_per_alpha: h.fp.to_vec(),
        mota: (tp - c.fp as f64 - c.idsw as f64) / gt_total,
        motp: c.motp_sum / tp.max(1.0),
        moda: (tp - c.fp as f64) / gt_total,
        clr_smota: (c.motp_sum - c.fp as f64 - c.idsw as f64) / gt_total,
        idsw: c.idsw,
        frag: c.frag,
        mt: c.mt,
        pt: c.pt,
        ml: c.ml,
        clr_tp: c.tp,
        clr_fn: c.fn_,
        clr_fp: c.fp,
        idf1: idtp / (idtp + 0.5 * id.idfp as f64 + 0.5 * id.idfn as f64).max(1.0),
        idr: idtp / (idtp + id.idfn as f64).max(1.0),
        idp: idtp / (idtp + id.idfp as f64).max(1.0),
        idtp: id.idtp,
        idfn: id.idfn,
        idfp: id.idfp,
        n_gt_dets,
        n_tracker_dets: n_trk_dets,
        n_gt_ids,
        n_tracker_ids: n_trk_ids,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn c1_iou2d() {
        let a = [500.0, 150.0, 600.0, 220.0];
        let b = [525.0, 150.0, 625.0, 220.0];
        assert!((iou2d(&a, &b) - 0.6).abs() < 1e-15);
        assert_eq!(iou2d(&a, &a), 1.0);
        assert_eq!(iou2d(&a, &[0.0, 0.0, 0.0, 10.0]), 0.0);
        assert_eq!(iou2d(&a, &[700.0, 150.0, 800.0, 220.0]), 0.0);
    }

    #[test]
    fn alpha_values() {
        let a = alphas();
        assert_eq!(a[0], 0.05);
        assert!((a[18] - 0.95).abs() < 1e-15);
    }

    #[test]
    fn ioa_regions() {
        assert_eq!(
            ioa(&[120.0, 110.0, 280.0, 190.0], &[100.0, 100.0, 300.0, 200.0]),
            1.0
        );
        assert_eq!(ioa(&[0.0, 0.0, 0.0, 10.0], &[0.0, 0.0, 10.0, 10.0]), 0.0);
    }
}
