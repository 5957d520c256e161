//! 8-bit RGB images: the owned buffer [`Image`], and borrowed views of any RGB8 buffer with a
//! row stride ([`ImageView`] to read, [`ImageViewMut`] to draw into), so that the estimator
//! and the renderer can work on a buffer they do not own (a shared-memory sample) without a
//! copy.
//!
//! Layout everywhere: pixel (i, j) (column i, row j, both from the top left) is at bytes
//! `j·stride + 3·i .. +3`, R G B.

use std::io::BufWriter;
use std::path::Path;

/// Row-major 8-bit RGB image, rows packed: pixel (i, j) is at bytes `3·(j·width + i) .. +3`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `3 · width · height` bytes, R G B per pixel, rows top to bottom.
    pub data: Vec<u8>,
}

/// Why a buffer cannot be taken as an image of the given size, or an image is not of the
/// size expected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// The row stride is shorter than a row of RGB8 pixels.
    #[error("row stride {stride} bytes is less than 3 × width {width}")]
    Stride {
        /// Width, pixels.
        width: u32,
        /// Row stride, bytes.
        stride: usize,
    },
    /// The buffer is too short for `height` rows of `stride` bytes (the last row needs only
    /// `3 · width`).
    #[error("buffer of {len} bytes is too short for {width}x{height} pixels at a row stride of {stride} bytes (needs {needed})")]
    Short {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// Row stride, bytes.
        stride: usize,
        /// Buffer length, bytes.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// The image is not of the camera's resolution.
    #[error("image is {width}x{height} pixels, the camera's {expected_width}x{expected_height}")]
    Size {
        /// Width of the image, pixels.
        width: u32,
        /// Height of the image, pixels.
        height: u32,
        /// Width expected, pixels.
        expected_width: u32,
        /// Height expected, pixels.
        expected_height: u32,
    },
}

/// Check a buffer of `len` bytes for `width × height` RGB8 pixels at `stride` bytes a row.
fn check(width: u32, height: u32, stride: usize, len: usize) -> Result<(), ImageError> {
    let row = 3 * width as usize;
    if stride < row {
        return Err(ImageError::Stride { width, stride });
    }
    let needed = if height == 0 {
        0
    } else {
        (height as usize - 1) * stride + row
    };
    if len < needed {
        return Err(ImageError::Short {
            width,
            height,
            stride,
            len,
            needed,
        });
    }
    Ok(())
}

/// A borrowed, read-only RGB8 image: `height` rows of `stride` bytes, each starting with
/// `width` pixels of R G B (the rest of a row is padding and is not read).
#[derive(Debug, Clone, Copy)]
pub struct ImageView<'a> {
    data: &'a [u8],
    width: u32,
    height: u32,
    stride: usize,
}

impl<'a> ImageView<'a> {
    /// A view of `data` as `width × height` RGB8 pixels, `stride` bytes from one row to the
    /// next; an error if the stride or the buffer is too short.
    pub fn new(data: &'a [u8], width: u32, height: u32, stride: usize) -> Result<Self, ImageError> {
        check(width, height, stride, data.len())?;
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Bytes from one row to the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The bytes viewed (rows at multiples of the stride).
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// The `3 · width` bytes of row `j`.
    ///
    /// # Panics
    /// If `j` is not a row of the image.
    pub fn row(&self, j: u32) -> &'a [u8] {
        assert!(j < self.height, "row {j} outside the image");
        let k = j as usize * self.stride;
        &self.data[k..k + 3 * self.width as usize]
    }

    /// The colour of pixel (i, j).
    ///
    /// # Panics
    /// If (i, j) is outside the image.
    pub fn get(&self, i: u32, j: u32) -> [u8; 3] {
        assert!(i < self.width, "pixel ({i}, {j}) outside the image");
        let r = self.row(j);
        let k = 3 * i as usize;
        [r[k], r[k + 1], r[k + 2]]
    }

    /// An error unless the view is `width × height` pixels.
    pub fn expect_size(&self, width: u32, height: u32) -> Result<(), ImageError> {
        expect_size(self.width, self.height, width, height)
    }
}

fn expect_size(w: u32, h: u32, width: u32, height: u32) -> Result<(), ImageError> {
    if (w, h) == (width, height) {
        Ok(())
    } else {
        Err(ImageError::Size {
            width: w,
            height: h,
            expected_width: width,
            expected_height: height,
        })
    }
}

/// A borrowed, writable RGB8 image (layout as [`ImageView`]), e.g. a loaned shared-memory
/// sample to render into.
#[derive(Debug)]
pub struct ImageViewMut<'a> {
    data: &'a mut [u8],
    width: u32,
    height: u32,
    stride: usize,
}

impl<'a> ImageViewMut<'a> {
    /// A writable view of `data` as `width × height` RGB8 pixels, `stride` bytes from one row
    /// to the next; an error if the stride or the buffer is too short.
    pub fn new(
        data: &'a mut [u8],
        width: u32,
        height: u32,
        stride: usize,
    ) -> Result<Self, ImageError> {
        check(width, height, stride, data.len())?;
        Ok(Self {
            data,
            width,
            height,
            stride,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Bytes from one row to the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// The `3 · width` bytes of row `j`, to write.
    ///
    /// # Panics
    /// If `j` is not a row of the image.
    pub fn row_mut(&mut self, j: u32) -> &mut [u8] {
        assert!(j < self.height, "row {j} outside the image");
        let k = j as usize * self.stride;
        &mut self.data[k..k + 3 * self.width as usize]
    }

    /// The rows, top to bottom, `3 · width` bytes each.
    pub fn rows_mut(&mut self) -> impl Iterator<Item = &mut [u8]> {
        let row = 3 * self.width as usize;
        self.data
            .chunks_mut(self.stride.max(1))
            .take(self.height as usize)
            .map(move |r| &mut r[..row])
    }

    /// The 3 bytes of pixel (i, j), to write.
    ///
    /// # Panics
    /// If (i, j) is outside the image.
    #[inline]
    pub fn pixel_mut(&mut self, i: u32, j: u32) -> &mut [u8] {
        debug_assert!(i < self.width && j < self.height);
        let k = j as usize * self.stride + 3 * i as usize;
        &mut self.data[k..k + 3]
    }

    /// Read-only view of the same pixels.
    pub fn as_view(&self) -> ImageView<'_> {
        ImageView {
            data: self.data,
            width: self.width,
            height: self.height,
            stride: self.stride,
        }
    }

    /// An error unless the view is `width × height` pixels.
    pub fn expect_size(&self, width: u32, height: u32) -> Result<(), ImageError> {
        expect_size(self.width, self.height, width, height)
    }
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

    /// The whole image as a read-only view.
    pub fn view(&self) -> ImageView<'_> {
        ImageView {
            data: &self.data,
            width: self.width,
            height: self.height,
            stride: 3 * self.width as usize,
        }
    }

    /// The whole image as a writable view.
    pub fn view_mut(&mut self) -> ImageViewMut<'_> {
        ImageViewMut {
            stride: 3 * self.width as usize,
            data: &mut self.data,
            width: self.width,
            height: self.height,
        }
    }

    /// The colour of pixel (i, j).
    ///
    /// # Panics
    /// If (i, j) is outside the image.
    pub fn get(&self, i: u32, j: u32) -> [u8; 3] {
        self.view().get(i, j)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_check_their_buffers_and_read_through_the_stride() {
        // 2×2 pixels, rows of 8 bytes (2 of padding).
        let mut buf: Vec<u8> = (0..14).collect();
        let v = ImageView::new(&buf, 2, 2, 8).expect("fits");
        assert_eq!(v.get(1, 1), [11, 12, 13]);
        assert_eq!(v.row(1), &[8, 9, 10, 11, 12, 13]);
        assert!(matches!(
            ImageView::new(&buf, 2, 2, 5),
            Err(ImageError::Stride { .. })
        ));
        assert!(matches!(
            ImageView::new(&buf[..13], 2, 2, 8),
            Err(ImageError::Short { needed: 14, .. })
        ));
        let mut m = ImageViewMut::new(&mut buf, 2, 2, 8).expect("fits");
        m.pixel_mut(0, 1).copy_from_slice(&[1, 2, 3]);
        assert_eq!(m.rows_mut().count(), 2);
        assert_eq!(m.as_view().get(0, 1), [1, 2, 3]);
        assert!(m.expect_size(2, 3).is_err());
        assert_eq!(buf[6..8], [6, 7], "padding untouched");
    }
}
