//! The evaluation report: per-class results of both protocols, a readable table and JSON.

use super::{Class, Kitti2dResult, Kitti3dResult};
use crate::error::Result;
use serde::Serialize;
use std::fmt::Write as _;

/// Results of one class.
#[derive(Debug, Clone, Serialize)]
pub struct ClassReport {
    pub class: Class,
    /// Protocol A; `None` when the reference evaluator would skip the class (see the note).
    pub kitti3d: Option<Kitti3dResult>,
    /// Why Protocol A skipped the class, or a remark about how it was scored.
    pub kitti3d_note: Option<String>,
    /// Protocol B; only for car and pedestrian.
    pub kitti2d: Option<Kitti2dResult>,
}

/// The result of [`super::evaluate_kitti`].
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The evaluated sequences.
    pub sequences: Vec<String>,
    pub classes: Vec<ClassReport>,
    /// Sequences without a result file: evaluated as an empty tracker output.
    pub missing_results: Vec<String>,
    /// Lines (ground truth and results) skipped because their type is unknown.
    pub skipped_unknown_type_lines: usize,
}

/// What a ratio column shows when it is undefined: the class has no ground truth in the
/// evaluated sequences, or the value is not finite.
const UNDEFINED: &str = "—";

/// A ratio as a percentage with 2 decimals; [`UNDEFINED`] when `defined` is false or the
/// value is not finite.
fn pct(v: f64, defined: bool) -> String {
    if defined && v.is_finite() {
        format!("{:.2}", v * 100.0)
    } else {
        UNDEFINED.into()
    }
}

impl Report {
    /// The results of one class, if it was evaluated.
    pub fn class(&self, class: Class) -> Option<&ClassReport> {
        self.classes.iter().find(|c| c.class == class)
    }

    /// Pretty-printed JSON.
    pub fn to_json(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }

    /// A readable table: one row per class, in the column order of the papers; percentages
    /// ×100 with 2 decimals, `—` for a class without ground truth in the evaluated sequences
    /// (its ratios are undefined; the counts are still shown).
    pub fn table(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Sequences: {} ({})",
            self.sequences.len(),
            self.sequences.join(" ")
        );
        let _ = writeln!(s);
        self.table_3d(&mut s);
        if self.classes.iter().any(|c| c.kitti2d.is_some()) {
            let _ = writeln!(s);
            self.table_2d(&mut s);
        }
        self.notes(&mut s);
        s
    }

    /// The Protocol A rows.
    fn table_3d(&self, s: &mut String) {
        let _ = writeln!(s, "Protocol A: KITTI 3D MOT (AB3DMOT), 3D IoU 0.25");
        let _ = writeln!(
            s,
            "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>5} {:>6} {:>7} {:>7} {:>7} {:>9}",
            "class",
            "sAMOTA",
            "AMOTA",
            "AMOTP",
            "MOTA",
            "MOTP",
            "IDS",
            "FRAG",
            "FP",
            "FN",
            "recall",
            "precision"
        );
        for c in &self.classes {
            let Some(r) = &c.kitti3d else {
                let _ = writeln!(s, "{:<11} skipped", c.class.name());
                continue;
            };
            let has_gt = r.n_gt > 0;
            let pct = |v: f64| pct(v, has_gt);
            let _ = writeln!(
                s,
                "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>5} {:>6} {:>7} {:>7} {:>7} {:>9}",
                c.class.name(),
                pct(r.samota),
                pct(r.amota),
                pct(r.amotp),
                pct(r.mota),
                pct(r.motp),
                r.ids,
                r.frag,
                r.fp,
                r.fn_,
                pct(r.recall),
                pct(r.precision)
            );
        }
        let without: Vec<String> = (self.classes.iter())
            .filter_map(|c| {
                let r = c.kitti3d.as_ref()?;
                (r.n_gt > 0)
                    .then(|| format!("{} {:.2}", c.class.name(), 100.0 * r.samota_without_drift))
            })
            .collect();
        if !without.is_empty() {
            let _ = writeln!(
                s,
                "sAMOTA without the protocol's score drift (docs/evaluation.md A.10.1, not a \
                 published number): {}",
                without.join(", ")
            );
        }
    }

    /// The Protocol B rows.
    fn table_2d(&self, s: &mut String) {
        let _ = writeln!(s, "Protocol B: KITTI 2D box (TrackEval)");
        let _ = writeln!(
            s,
            "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>5} {:>6} {:>7} {:>5} {:>5}",
            "class",
            "HOTA",
            "DetA",
            "AssA",
            "LocA",
            "MOTA",
            "MOTP",
            "IDSW",
            "Frag",
            "IDF1",
            "MT",
            "ML"
        );
        for c in &self.classes {
            let Some(r) = &c.kitti2d else { continue };
            let has_gt = r.clr_tp + r.clr_fn > 0;
            let pct = |v: f64| pct(v, has_gt);
            let _ = writeln!(
                s,
                "{:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>5} {:>6} {:>7} {:>5} {:>5}",
                c.class.name(),
                pct(r.hota),
                pct(r.deta),
                pct(r.assa),
                pct(r.loca),
                pct(r.mota),
                pct(r.motp),
                r.idsw,
                r.frag,
                pct(r.idf1),
                r.mt,
                r.ml
            );
        }
    }

    /// Notes: how Protocol A scored or skipped a class, missing result files, unknown types.
    fn notes(&self, s: &mut String) {
        let notes: Vec<String> = self
            .classes
            .iter()
            .filter_map(|c| c.kitti3d_note.as_ref().map(|n| format!("{}: {n}", c.class)))
            .collect();
        if !notes.is_empty()
            || !self.missing_results.is_empty()
            || self.skipped_unknown_type_lines > 0
        {
            let _ = writeln!(s);
        }
        for n in notes {
            let _ = writeln!(s, "Note: {n}");
        }
        if !self.missing_results.is_empty() {
            let _ = writeln!(
                s,
                "Missing result files (evaluated as empty): {}",
                self.missing_results.join(" ")
            );
        }
        if self.skipped_unknown_type_lines > 0 {
            let _ = writeln!(
                s,
                "Skipped lines with an unknown type: {}",
                self.skipped_unknown_type_lines
            );
        }
    }
}
