//! The pictures' files: an indexed PNG per frame (the `png` crate) and an animated GIF of all
//! frames with one global palette (the `gif` crate), both from [`bev::PALETTE`].

use super::bev::{self, View};
use super::raster::Canvas;
use crate::error::{Error, Result};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The palette as the encoders take it: r, g, b, r, g, b, …
fn palette_bytes() -> Vec<u8> {
    bev::PALETTE.iter().flatten().copied().collect()
}

/// Writes `canvas` as an 8-bit indexed PNG.
pub fn write_png(path: &Path, canvas: &Canvas) -> Result<()> {
    let err = |e: png::EncodingError| match e {
        png::EncodingError::IoError(e) => Error::io(path, e),
        other => Error::io(path, std::io::Error::other(other)),
    };
    let (w, h) = canvas_dimensions(path, canvas)?;
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let mut out = BufWriter::new(file);
    let mut encoder = png::Encoder::new(&mut out, u32::from(w), u32::from(h));
    encoder.set_color(png::ColorType::Indexed);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_palette(palette_bytes());
    let mut png = encoder.write_header().map_err(err)?;
    png.write_image_data(&canvas.pixels).map_err(err)?;
    png.finish().map_err(err)?;
    out.flush().map_err(|e| Error::io(path, e))
}

/// A picture's size as the formats store it (GIF: 16 bits a side).
fn dimensions(path: &Path, width: usize, height: usize) -> Result<(u16, u16)> {
    match (u16::try_from(width), u16::try_from(height)) {
        (Ok(w), Ok(h)) => Ok((w, h)),
        _ => Err(Error::Usage(format!(
            "{}: a picture of {width} × {height} pixels cannot be written",
            path.display()
        ))),
    }
}

/// [`dimensions`] of a canvas whose pixels fill it.
fn canvas_dimensions(path: &Path, canvas: &Canvas) -> Result<(u16, u16)> {
    if canvas.pixels.len() != canvas.width * canvas.height {
        return Err(Error::Usage(format!(
            "{}: {} pixels for a picture of {} × {}",
            path.display(),
            canvas.pixels.len(),
            canvas.width,
            canvas.height
        )));
    }
    dimensions(path, canvas.width, canvas.height)
}

/// An animated GIF written frame by frame, looping.
pub struct GifWriter {
    path: PathBuf,
    encoder: gif::Encoder<BufWriter<std::fs::File>>,
    /// Frame time, hundredths of a second.
    delay: u16,
}

impl GifWriter {
    /// Creates `path` for frames of `view`'s size, each shown `frame_time` seconds.
    pub fn create(path: &Path, view: &View, frame_time: f64) -> Result<Self> {
        let (w, h) = dimensions(path, view.width(), view.height())?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
        let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
        let mut encoder = gif::Encoder::new(BufWriter::new(file), w, h, &palette_bytes())
            .map_err(|e| gif_error(path, e))?;
        encoder
            .set_repeat(gif::Repeat::Infinite)
            .map_err(|e| gif_error(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            encoder,
            delay: (frame_time * 100.0).round().clamp(1.0, 65_535.0) as u16,
        })
    }

    /// Appends one frame.
    pub fn add(&mut self, canvas: &Canvas) -> Result<()> {
        let (w, h) = canvas_dimensions(&self.path, canvas)?;
        // The canvas's own pixels, borrowed (no copy of the frame).
        let frame = gif::Frame {
            width: w,
            height: h,
            delay: self.delay,
            buffer: std::borrow::Cow::Borrowed(&canvas.pixels),
            ..gif::Frame::default()
        };
        self.encoder
            .write_frame(&frame)
            .map_err(|e| gif_error(&self.path, e))
    }

    /// Writes the trailer and flushes the file.
    pub fn finish(self) -> Result<()> {
        let path = self.path;
        let mut out = self.encoder.into_inner().map_err(|e| gif_error(&path, e))?;
        out.flush().map_err(|e| Error::io(&path, e))
    }
}

fn gif_error(path: &Path, e: gif::EncodingError) -> Error {
    match e {
        gif::EncodingError::Io(e) => Error::io(path, e),
        other => Error::io(path, std::io::Error::other(other)),
    }
}
