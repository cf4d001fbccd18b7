//! A recorded window as a KITTI tracking result file (`<out>/<seq>.txt`), written as the
//! offline runs and the network tests write theirs: the frames' tracks (and late reports)
//! brought into the ego frame of their sweep, projected with the sequence's calibration.

use crate::dataset::SceneResults;
use crate::dataset::kitti::Sequence;
use crate::dataset::kitti::calib::{Calib, read_image_sizes};
use crate::error::{Error, Result};
use crate::net::convert::received_tracks;
use crate::net::query::TrackQuery;
use crate::net::recorder::{Store, Window};
use crate::net::wire::{self, Limits, TrackFrame};
use std::path::{Path, PathBuf};

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Export {
    /// Frames of the window (each filtered by the query's track parameters).
    pub frames: usize,
    /// Those that were driven by a sweep (a KITTI frame number): camera-only steps have none.
    pub sweeps: usize,
    pub path: PathBuf,
}

/// Exports the frames of `site` in the query's window (`since`/`until`; its other parameters
/// filter the tracks) from the database `db` as the result file of KITTI sequence `seq`, whose
/// calibration and image size are read from `data` (laid out like `data/kitti`).
pub fn export_kitti(
    db: &Path,
    site: &str,
    q: &TrackQuery,
    data: &Path,
    seq: &str,
    out: &Path,
) -> Result<Export> {
    let frames = read_window(db, site, q)?;
    let sequence = calibration_only(data, seq)?;
    let path = sequence.results(received_tracks(&frames)).write(out)?;
    Ok(Export {
        frames: frames.len(),
        sweeps: frames.iter().filter(|f| f.lidar_seq.is_some()).count(),
        path,
    })
}

/// The frames of `site` in the window, filtered, oldest first.
fn read_window(db: &Path, site: &str, q: &TrackQuery) -> Result<Vec<TrackFrame>> {
    let store = Store::open_read(db)?;
    let limits = Limits {
        max_bytes: usize::MAX,
        max_items: usize::MAX,
        ..Limits::default()
    };
    let mut frames = Vec::new();
    let mut bad = None;
    store.each_frame(site, Window::of(q), |p| {
        match wire::decode::<TrackFrame>(&p, &limits) {
            Ok(f) => frames.push(q.filter(&f)),
            Err(e) => bad = Some(e),
        }
        bad.is_none()
    })?;
    match bad {
        Some(e) => Err(Error::Data(format!(
            "{}: a stored frame of {site} does not decode: {e}",
            db.display()
        ))),
        None => Ok(frames),
    }
}

/// A sequence with only what writing results needs: its calibration and image size.
fn calibration_only(data: &Path, seq: &str) -> Result<Sequence> {
    let calib = Calib::from_file(&data.join("calib").join(format!("{seq}.txt")))?;
    let sizes_path = data.join("image_sizes.txt");
    let &(w, h) = read_image_sizes(&sizes_path)?.get(seq).ok_or_else(|| {
        Error::Data(format!(
            "{}: no line for sequence {seq}",
            sizes_path.display()
        ))
    })?;
    Ok(Sequence {
        name: seq.to_string(),
        camera: calib.camera(w, h),
        calib,
        poses: Vec::new(),
        frames: Vec::new(),
        skipped: Default::default(),
        warnings: Vec::new(),
    })
}
