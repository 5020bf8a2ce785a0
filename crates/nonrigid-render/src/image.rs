//! Image buffers (a depth image and an 8-bit RGBA image) and their PNG encoding.
//!
//! PNG encoding uses the `png` crate with fixed settings (8-bit RGBA or 16-bit grey, default
//! compression, the Paeth filter on every row), so equal pixels give equal bytes: thumbnails can be
//! cached and compared by content.

use crate::RenderError;

/// A depth image: camera-space depth per pixel (see [`crate::camera`]), row-major from the top
/// row; `f32::INFINITY` where no surface is seen.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `width * height` depths.
    pub depth: Vec<f32>,
}

impl DepthImage {
    /// Depth at `(column, row)`; `+inf` for background. Panics when out of range, like slice indexing.
    pub fn get(&self, column: u32, row: u32) -> f32 {
        self.depth[row as usize * self.width as usize + column as usize]
    }

    /// Whether a depth value is a surface (finite) rather than background.
    pub fn is_foreground(depth: f32) -> bool {
        depth.is_finite()
    }

    /// Number of pixels where a surface is seen.
    pub fn foreground_count(&self) -> usize {
        self.depth.iter().filter(|d| d.is_finite()).count()
    }

    /// A 16-bit greyscale PNG for inspection: the nearest foreground depth white (65535), the
    /// farthest 1, background 0 (black); a constant-depth image is all 65535 where foreground.
    pub fn to_grey_png(&self) -> Result<Vec<u8>, RenderError> {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &d in self.depth.iter().filter(|d| d.is_finite()) {
            lo = lo.min(d);
            hi = hi.max(d);
        }
        let span = hi - lo;
        let mut bytes = Vec::with_capacity(self.depth.len() * 2);
        for &d in &self.depth {
            let v: u16 = if !d.is_finite() {
                0
            } else if span > 0.0 {
                (65535.0 - 65534.0 * ((d - lo) / span)).round() as u16
            } else {
                65535
            };
            bytes.extend_from_slice(&v.to_be_bytes());
        }
        encode_png(
            &bytes,
            self.width,
            self.height,
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
        )
    }
}

/// An 8-bit RGBA image with straight (not premultiplied) alpha, row-major from the top row.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbaImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `4 * width * height` bytes: R, G, B, A per pixel.
    pub data: Vec<u8>,
}

impl RgbaImage {
    /// The RGBA value at `(column, row)`. Panics when out of range, like slice indexing.
    pub fn pixel(&self, column: u32, row: u32) -> [u8; 4] {
        let i = 4 * (row as usize * self.width as usize + column as usize);
        [
            self.data[i],
            self.data[i + 1],
            self.data[i + 2],
            self.data[i + 3],
        ]
    }

    /// The image as PNG bytes (8-bit RGBA); deterministic for equal pixels.
    pub fn to_png(&self) -> Result<Vec<u8>, RenderError> {
        encode_png(
            &self.data,
            self.width,
            self.height,
            png::ColorType::Rgba,
            png::BitDepth::Eight,
        )
    }
}

/// Encodes raw samples as a PNG with fixed settings.
fn encode_png(
    samples: &[u8],
    width: u32,
    height: u32,
    colour: png::ColorType,
    depth: png::BitDepth,
) -> Result<Vec<u8>, RenderError> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(colour);
        encoder.set_depth(depth);
        encoder.set_compression(png::Compression::Default);
        encoder.set_filter(png::FilterType::Paeth);
        encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(samples)?;
        writer.finish()?;
    }
    Ok(out)
}
