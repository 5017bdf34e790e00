//! `sensor_msgs/Image` and `sensor_msgs/CompressedImage`, and their conversion to RGB frames.

use super::{header_of, read, string_of, u32_of, Header, RosMessage};
use crate::decode::{Value, ViewError};

/// A decoded frame: 8-bit RGB, row-major, no row padding.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RgbFrame {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// `width * height * 3` bytes, R, G, B.
    pub data: Vec<u8>,
}

impl RgbFrame {
    /// The pixels as RGBA, opaque (a canvas's `ImageData`).
    pub fn to_rgba(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.data.len() / 3 * 4);
        for p in self.data.chunks_exact(3) {
            out.extend_from_slice(&[p[0], p[1], p[2], 255]);
        }
        out
    }
}

/// An image that cannot be turned into a frame.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ImageError {
    /// An encoding rovmap does not convert.
    #[error("image encoding `{0}` is not supported (supported: rgb8, bgr8, rgba8, bgra8, mono8, yuv422, yuv422_yuy2)")]
    UnsupportedEncoding(String),
    /// Width or height is zero.
    #[error("image has zero size ({width}x{height})")]
    ZeroSize {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// The buffer does not hold the rows the header describes.
    #[error("image {width}x{height} `{encoding}` with step {step} needs {needed} bytes, data has {found}")]
    ShortData {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Encoding.
        encoding: String,
        /// Row stride.
        step: u32,
        /// Bytes needed.
        needed: u64,
        /// Bytes present.
        found: usize,
    },
    /// The compressed data could not be decoded.
    #[error("compressed image (format `{format}`): {reason}")]
    Decode {
        /// The message's `format` field.
        format: String,
        /// What the decoder said.
        reason: String,
    },
}

/// `sensor_msgs/Image`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Image {
    /// Header; `frame_id` is the optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`sensor_msgs/image_encodings`).
    pub encoding: String,
    /// 1 if multi-byte pixels are big-endian.
    pub is_bigendian: u8,
    /// Row stride in bytes.
    pub step: u32,
    /// Pixel data.
    pub data: Vec<u8>,
}

impl RosMessage for Image {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/Image";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(Image {
            header: header_of(v)?,
            height: u32_of(v, "height")?,
            width: u32_of(v, "width")?,
            encoding: string_of(v, "encoding")?,
            is_bigendian: u32_of(v, "is_bigendian")? as u8,
            step: u32_of(v, "step")?,
            data: read(v, "data", |d| d.to_bytes().map(|b| b.into_owned()))?,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("height", Value::UInt(self.height.into())),
            ("width", Value::UInt(self.width.into())),
            ("encoding", self.encoding.as_str().into()),
            ("is_bigendian", Value::UInt(self.is_bigendian.into())),
            ("step", Value::UInt(self.step.into())),
            ("data", Value::Bytes(self.data.clone())),
        ])
    }
}

/// BT.601 limited-range YUV to RGB, the convention of OpenCV's `COLOR_YUV2RGB_UYVY`.
fn rgb_from_yuv(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 1.164 * (y as f32 - 16.0);
    let (d, e) = (u as f32 - 128.0, v as f32 - 128.0);
    let clamp = |x: f32| x.round().clamp(0.0, 255.0) as u8;
    [clamp(c + 1.596 * e), clamp(c - 0.391 * d - 0.813 * e), clamp(c + 2.018 * d)]
}

impl Image {
    /// Converts the pixels to an RGB frame.
    pub fn to_rgb(&self) -> Result<RgbFrame, ImageError> {
        let bytes_per_pixel: u64 = match self.encoding.as_str() {
            "rgb8" | "bgr8" => 3,
            "rgba8" | "bgra8" => 4,
            "mono8" | "8UC1" => 1,
            "yuv422" | "yuv422_yuy2" | "uyvy" | "yuyv" => 2,
            other => return Err(ImageError::UnsupportedEncoding(other.to_string())),
        };
        let (w, h) = (self.width as usize, self.height as usize);
        if w == 0 || h == 0 {
            return Err(ImageError::ZeroSize { width: self.width, height: self.height });
        }
        let row_bytes = self.width as u64 * bytes_per_pixel;
        let needed = (self.step as u64) * (self.height as u64 - 1) + row_bytes;
        if (self.step as u64) < row_bytes || (self.data.len() as u64) < needed {
            return Err(ImageError::ShortData {
                width: self.width,
                height: self.height,
                encoding: self.encoding.clone(),
                step: self.step,
                needed: needed.max(row_bytes * self.height as u64),
                found: self.data.len(),
            });
        }
        let mut out = Vec::with_capacity(w * h * 3);
        for row in 0..h {
            let start = row * self.step as usize;
            let src = &self.data[start..start + row_bytes as usize];
            match self.encoding.as_str() {
                "rgb8" => out.extend_from_slice(src),
                "bgr8" => src.chunks_exact(3).for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
                "rgba8" => src.chunks_exact(4).for_each(|p| out.extend_from_slice(&p[..3])),
                "bgra8" => src.chunks_exact(4).for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]])),
                "mono8" | "8UC1" => src.iter().for_each(|&g| out.extend_from_slice(&[g, g, g])),
                encoding => {
                    // Two pixels share one U and one V: UYVY (`yuv422`) or YUYV (`yuv422_yuy2`).
                    let uyvy = matches!(encoding, "yuv422" | "uyvy");
                    for (i, pair) in src.chunks(4).enumerate() {
                        let [a, b, c, d] = match *pair {
                            [a, b, c, d] => [a, b, c, d],
                            [a, b] => [a, b, a, b],
                            _ => [0; 4],
                        };
                        let (y0, y1, u, v) = if uyvy { (b, d, a, c) } else { (a, c, b, d) };
                        out.extend_from_slice(&rgb_from_yuv(y0, u, v));
                        if 2 * i + 1 < w {
                            out.extend_from_slice(&rgb_from_yuv(y1, u, v));
                        }
                    }
                }
            }
        }
        Ok(RgbFrame { width: self.width, height: self.height, data: out })
    }
}

/// `sensor_msgs/CompressedImage`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CompressedImage {
    /// Header.
    pub header: Header,
    /// `jpeg`, `png`, or image_transport's `bgr8; jpeg compressed bgr8` form.
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

impl RosMessage for CompressedImage {
    const TYPE_NAME: &'static str = "sensor_msgs/msg/CompressedImage";

    fn from_value(v: &Value) -> Result<Self, ViewError> {
        Ok(CompressedImage {
            header: header_of(v)?,
            format: string_of(v, "format")?,
            data: read(v, "data", |d| d.to_bytes().map(|b| b.into_owned()))?,
        })
    }

    fn to_value(&self) -> Value {
        Value::record([
            ("header", self.header.to_value()),
            ("format", self.format.as_str().into()),
            ("data", Value::Bytes(self.data.clone())),
        ])
    }
}

impl CompressedImage {
    /// Decodes a JPEG (with libjpeg-turbo's pixels, [`crate::jpeg`]) or PNG
    /// payload, recognised by its magic bytes, to RGB.
    pub fn to_rgb(&self) -> Result<RgbFrame, ImageError> {
        decode_image(&self.data).map_err(|e| match e {
            ImageError::Decode { reason, .. } => ImageError::Decode { format: self.format.clone(), reason },
            other => other,
        })
    }
}

/// Decodes JPEG (libjpeg-turbo's pixels, as the user's ROS tools see them)
/// or PNG bytes, recognised by their magic bytes, to RGB: the one decoder of
/// the replay, the page and `rovmap detect`.
pub fn decode_image(data: &[u8]) -> Result<RgbFrame, ImageError> {
    let fail = |format: &str, reason: String| ImageError::Decode { format: format.into(), reason };
    match image::guess_format(data) {
        Ok(image::ImageFormat::Jpeg) => {
            let rgb = crate::jpeg::decode_rgb(data).map_err(|e| fail("jpeg", e.to_string()))?;
            Ok(RgbFrame { width: rgb.width, height: rgb.height, data: rgb.data })
        }
        Ok(image::ImageFormat::Png) => {
            // The size is in the IHDR chunk, right after the signature (bytes
            // 16..24, big-endian): checked before the decoder allocates.
            let size = |at: usize| data.get(at..at + 4).map(|b| u32::from_be_bytes([b[0], b[1], b[2], b[3]]));
            if let (Some(width), Some(height)) = (size(16), size(20)) {
                if u64::from(width) * u64::from(height) > crate::jpeg::MAX_PIXELS {
                    let limit = crate::jpeg::MAX_PIXELS;
                    return Err(fail(
                        "png",
                        format!("image size {width}x{height} is over the limit of {limit} pixels"),
                    ));
                }
            }
            let mut limits = image::Limits::default();
            // 16-bit RGBA at the pixel limit, as a backstop for what IHDR does not say.
            limits.max_alloc = Some(crate::jpeg::MAX_PIXELS * 8);
            let mut reader = image::ImageReader::with_format(std::io::Cursor::new(data), image::ImageFormat::Png);
            reader.limits(limits);
            let decoded = reader.decode().map_err(|e| fail("png", e.to_string()))?;
            let rgb = decoded.to_rgb8();
            let (width, height) = rgb.dimensions();
            if width == 0 || height == 0 {
                return Err(ImageError::ZeroSize { width, height });
            }
            Ok(RgbFrame { width, height, data: rgb.into_raw() })
        }
        Ok(other) => Err(fail("unknown", format!("{other:?} data is not supported (expected jpeg or png)"))),
        Err(_) => Err(fail("unknown", "data is neither JPEG nor PNG".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A valid 2x2 PNG whose IHDR is then rewritten (CRC included) to claim
    /// `width` x `height`: a few dozen bytes that ask for gigabytes.
    fn png_claiming(width: u32, height: u32) -> Vec<u8> {
        let mut png = Vec::new();
        image::RgbImage::new(2, 2)
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .expect("encode");
        png[16..20].copy_from_slice(&width.to_be_bytes());
        png[20..24].copy_from_slice(&height.to_be_bytes());
        let crc = crc32fast::hash(&png[12..29]);
        png[29..33].copy_from_slice(&crc.to_be_bytes());
        png
    }

    #[test]
    fn an_image_over_the_pixel_limit_is_refused_before_decoding() {
        assert_eq!(decode_image(&png_claiming(2, 2)).expect("the untouched size decodes").width, 2);
        let err = decode_image(&png_claiming(12000, 12000)).unwrap_err().to_string();
        assert!(err.contains("12000x12000 is over the limit of 67108864 pixels"), "{err}");
        // Under the limit but inconsistent with its data: a decode error, not a panic.
        assert!(decode_image(&png_claiming(4000, 4000)).is_err());
    }
}
