//! Writing frames out: one PNG per frame (the `png` crate) into a folder and all frames as one
//! looping animated GIF (the `gif` crate; each frame gets its own 256-colour palette by
//! NeuQuant, so translucent rings and anti-aliased text keep their shades).

use super::RenderError;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Speed of the GIF colour quantizer (1 best .. 30 fastest); 10 is the crate's default.
const QUANTIZER_SPEED: i32 = 10;

/// Where frames go.
pub struct FrameWriter {
    size: u32,
    dir: Option<PathBuf>,
    digits: usize,
    gif: Option<(PathBuf, gif::Encoder<BufWriter<File>>)>,
    delay_cs: u16,
    /// PNG files written so far.
    pub pngs: Vec<PathBuf>,
    /// GIF frames written so far.
    pub gif_frames: usize,
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Io(format!("cannot write {}: {e}", path.display()))
}

impl FrameWriter {
    /// A writer of `size × size` frames: PNGs into `dir` (created if missing) named after the
    /// step with `digits` digits, and/or a GIF at `gif` with `delay_cs` centiseconds a frame.
    pub fn new(
        size: u32,
        dir: Option<&Path>,
        digits: usize,
        gif: Option<&Path>,
        delay_cs: u16,
    ) -> Result<Self, RenderError> {
        if let Some(dir) = dir {
            std::fs::create_dir_all(dir).map_err(|e| io_error(dir, e))?;
        }
        let side = u16::try_from(size)
            .map_err(|_| RenderError::Input(format!("size {size} is too large for a GIF")))?;
        let gif = match gif {
            None => None,
            Some(path) => {
                if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    std::fs::create_dir_all(parent).map_err(|e| io_error(parent, e))?;
                }
                let file = File::create(path).map_err(|e| io_error(path, e))?;
                let mut enc = gif::Encoder::new(BufWriter::new(file), side, side, &[])
                    .map_err(|e| io_error(path, e))?;
                enc.set_repeat(gif::Repeat::Infinite)
                    .map_err(|e| io_error(path, e))?;
                Some((path.to_path_buf(), enc))
            }
        };
        Ok(FrameWriter {
            size,
            dir: dir.map(Path::to_path_buf),
            digits,
            gif,
            delay_cs,
            pngs: Vec::new(),
            gif_frames: 0,
        })
    }

    /// Writes the frame of step `step` (`rgb`: `size × size × 3` bytes).
    pub fn write(&mut self, step: usize, rgb: &[u8]) -> Result<(), RenderError> {
        if let Some(dir) = &self.dir {
            let path = dir.join(format!("frame-{step:0w$}.png", w = self.digits));
            write_png(&path, self.size, rgb)?;
            self.pngs.push(path);
        }
        if let Some((path, enc)) = &mut self.gif {
            let side = self.size as u16;
            let mut frame = gif::Frame::from_rgb_speed(side, side, rgb, QUANTIZER_SPEED);
            frame.delay = self.delay_cs;
            enc.write_frame(&frame).map_err(|e| io_error(path, e))?;
            self.gif_frames += 1;
        }
        Ok(())
    }

    /// Finishes the GIF (trailer, flush); returns its path.
    pub fn finish(self) -> Result<Option<PathBuf>, RenderError> {
        match self.gif {
            None => Ok(None),
            Some((path, enc)) => {
                let writer = enc.into_inner().map_err(|e| io_error(&path, e))?;
                writer
                    .into_inner()
                    .map_err(|e| io_error(&path, e.error()))?;
                Ok(Some(path))
            }
        }
    }
}

/// Writes one RGB frame as a PNG.
pub fn write_png(path: &Path, size: u32, rgb: &[u8]) -> Result<(), RenderError> {
    let file = File::create(path).map_err(|e| io_error(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), size, size);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    let mut w = enc.write_header().map_err(|e| io_error(path, e))?;
    w.write_image_data(rgb).map_err(|e| io_error(path, e))?;
    w.finish().map_err(|e| io_error(path, e))
}
