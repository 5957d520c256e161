//! An 8-bit RGB image and PNG output.

use std::io::BufWriter;
use std::path::Path;

/// Row-major 8-bit RGB image: pixel (i, j) is at bytes `3·(j·width + i) .. +3`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `3 · width · height` bytes, R G B per pixel, rows top to bottom.
    pub data: Vec<u8>,
}

/// Why a PNG could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PngError {
    /// Creating or writing the file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The encoder failed.
    #[error("PNG encoding failed: {0}")]
    Encode(#[from] png::EncodingError),
}

impl Image {
    /// A black image of `width × height` pixels.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0; 3 * width as usize * height as usize],
        }
    }

    /// The colour of pixel (i, j).
    ///
    /// # Panics
    /// If (i, j) is outside the image.
    pub fn get(&self, i: u32, j: u32) -> [u8; 3] {
        assert!(
            i < self.width && j < self.height,
            "pixel ({i}, {j}) outside the image"
        );
        let k = 3 * (j as usize * self.width as usize + i as usize);
        [self.data[k], self.data[k + 1], self.data[k + 2]]
    }

    /// Save as an 8-bit RGB PNG.
    pub fn save_png(&self, path: impl AsRef<Path>) -> Result<(), PngError> {
        let path = path.as_ref();
        let io = |source| PngError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut enc = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        writer.write_image_data(&self.data)?;
        writer.finish()?;
        Ok(())
    }
}
