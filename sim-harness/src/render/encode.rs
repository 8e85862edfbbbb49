//! Writing frames out: one PNG per frame (the `png` crate) into a folder and all frames as one
//! looping animated GIF (the `gif` crate; each frame gets its own 256-colour palette by
//! NeuQuant, so translucent rings and anti-aliased text keep their shades).
//!
//! Every file is staged ([`policy_files::io::Outputs`]) and renamed into place only when the
//! whole render succeeded: a failing render leaves no frames, no GIF and no folder it made.

use super::RenderError;
use policy_files::io::{FileError, Outputs, Staged};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Speed of the GIF colour quantizer (1 best .. 30 fastest); 10 is the crate's default.
const QUANTIZER_SPEED: i32 = 10;

/// Where frames go.
pub struct FrameWriter {
    size: u32,
    dir: Option<PathBuf>,
    digits: usize,
    gif: Option<(PathBuf, gif::Encoder<BufWriter<Staged>>)>,
    outputs: Outputs,
    delay_cs: u16,
    /// PNG files written so far.
    pub pngs: Vec<PathBuf>,
    /// GIF frames written so far.
    pub gif_frames: usize,
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> RenderError {
    RenderError::Io(format!("cannot write {}: {e}", path.display()))
}

fn file_error(e: FileError) -> RenderError {
    RenderError::Io(format!("cannot write {e}"))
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
        let side = u16::try_from(size)
            .map_err(|_| RenderError::Option(format!("--size {size} is too large for a GIF")))?;
        let mut outputs = Outputs::new();
        if let Some(dir) = dir {
            outputs.create_dir_all(dir).map_err(file_error)?;
        }
        let gif = match gif {
            None => None,
            Some(path) => {
                if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                    outputs.create_dir_all(parent).map_err(file_error)?;
                }
                let file = Staged::new(path).map_err(file_error)?;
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
            outputs,
            delay_cs,
            pngs: Vec::new(),
            gif_frames: 0,
        })
    }

    /// Writes the frame of step `step` (`rgb`: `size × size × 3` bytes).
    pub fn write(&mut self, step: usize, rgb: &[u8]) -> Result<(), RenderError> {
        if let Some(dir) = &self.dir {
            let path = dir.join(format!("frame-{step:0w$}.png", w = self.digits));
            let png = encode_png(&path, self.size, rgb)?;
            self.outputs.write(&path, &png).map_err(file_error)?;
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

    /// Finishes the GIF (trailer, flush) and puts every file in place; returns the GIF's
    /// path.
    pub fn finish(self) -> Result<Option<PathBuf>, RenderError> {
        let mut outputs = self.outputs;
        let gif = match self.gif {
            None => None,
            Some((path, enc)) => {
                let writer = enc.into_inner().map_err(|e| io_error(&path, e))?;
                let staged = writer
                    .into_inner()
                    .map_err(|e| io_error(&path, e.error()))?;
                outputs.add(staged).map_err(file_error)?;
                Some(path)
            }
        };
        outputs.commit().map_err(file_error)?;
        Ok(gif)
    }
}

/// One RGB frame as PNG bytes (`path` names it in errors).
fn encode_png(path: &Path, size: u32, rgb: &[u8]) -> Result<Vec<u8>, RenderError> {
    let mut bytes = Vec::new();
    let mut enc = png::Encoder::new(&mut bytes, size, size);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::Best);
    let mut w = enc.write_header().map_err(|e| io_error(path, e))?;
    w.write_image_data(rgb).map_err(|e| io_error(path, e))?;
    w.finish().map_err(|e| io_error(path, e))?;
    Ok(bytes)
}

/// Writes one RGB frame as a PNG, all or nothing.
pub fn write_png(path: &Path, size: u32, rgb: &[u8]) -> Result<(), RenderError> {
    let png = encode_png(path, size, rgb)?;
    policy_files::io::write_atomic(path, &png).map_err(file_error)
}
