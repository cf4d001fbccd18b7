//! Score calibration for KITTI detection folders (docs/algorithm.md §0.1): the tables are
//! fitted on every sequence of the folder (`<det3d>/<class>/*`, `<det2d>/<class>/*.txt`), so
//! that a score means the same in every sequence and whichever sequences a run tracks. Fitted
//! once per folder and class in a process.

use super::detections::{read_det2d, read_det3d};
use super::sequence::Sources;
use crate::error::{Error, Result};
use crate::tracking::calibration::{ScoreTable, ScoreTables};
use crate::tracking::config::TrackerConfig;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// A fitted table: the folder, the class, 3D (true) or 2D.
type Key = (PathBuf, String, bool);

fn cache() -> &'static Mutex<HashMap<Key, Arc<ScoreTable>>> {
    static CACHE: OnceLock<Mutex<HashMap<Key, Arc<ScoreTable>>>> = OnceLock::new();
    CACHE.get_or_init(Mutex::default)
}

/// The tables of the run's detection folders, one per configured class and kind.
pub fn folder_tables(src: &Sources, cfg: &TrackerConfig) -> Result<ScoreTables> {
    let mut t = ScoreTables::default();
    for (_, class) in cfg.class_ids() {
        t.d3.push(table(&src.det3d, class, true)?.as_ref().clone());
        let d2 = match &src.det2d {
            Some(dir) => table(dir, class, false)?.as_ref().clone(),
            None => ScoreTable::default(),
        };
        t.d2.push(d2);
    }
    Ok(t)
}

/// The table of one folder and class, from the cache or fitted now.
fn table(dir: &Path, class: &str, is_3d: bool) -> Result<Arc<ScoreTable>> {
    let key = (dir.to_path_buf(), class.to_string(), is_3d);
    if let Some(t) = cache().lock().ok().and_then(|c| c.get(&key).cloned()) {
        return Ok(t);
    }
    let t = Arc::new(ScoreTable::fit(folder_scores(dir, class, is_3d)?));
    if let Ok(mut c) = cache().lock() {
        c.insert(key, t.clone());
    }
    Ok(t)
}

/// Every score of a class's detection folder: the sequences are its `NNNN.txt` files (and, in
/// 3D, `NNNN/` folders of per-frame files). A missing folder has no scores.
fn folder_scores(dir: &Path, class: &str, is_3d: bool) -> Result<Vec<f64>> {
    let folder = dir.join(class);
    if !folder.is_dir() {
        return Ok(Vec::new());
    }
    let mut seqs: Vec<String> = std::fs::read_dir(&folder)
        .map_err(|e| Error::io(&folder, e))?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let p = e.path();
            let name = p.file_stem()?.to_str()?.to_string();
            let is_txt = p.extension().is_some_and(|x| x == "txt");
            (is_txt || (is_3d && p.is_dir())).then_some(name)
        })
        .collect();
    seqs.sort();
    seqs.dedup();
    let mut scores = Vec::new();
    for seq in &seqs {
        if is_3d {
            if let Some((d, _)) = read_det3d(dir, class, seq)? {
                scores.extend(d.iter().map(|x| x.score));
            }
        } else if let Some((d, _)) = read_det2d(dir, class, seq)? {
            scores.extend(d.iter().map(|x| x.score));
        }
    }
    Ok(scores)
}
