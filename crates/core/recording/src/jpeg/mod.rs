//! A JPEG decoder whose pixels are libjpeg-turbo's.
//!
//! ROS users decode camera frames with libjpeg-turbo (OpenCV's `imdecode`,
//! `cv_bridge`, PIL): rovmap must see the same pixels, or a detection or a
//! patch pixel near a threshold flips between rovmap and the user's own
//! pipeline. The entropy decoding is lossless, so the decoder follows the
//! standard (baseline and extended sequential, progressive, restart
//! intervals, 1 or 3 components at any sampling factors); the lossy stages
//! are libjpeg-turbo's defaults, integer for integer: the accurate integer
//! IDCT ([`idct`]), fancy upsampling and its YCbCr → RGB tables
//! ([`upsample`]).
//!
//! Not supported (each refused with a [`JpegError`] that says so):
//! arithmetic coding, 12-bit and lossless JPEG, CMYK/YCCK, DNL markers.

mod entropy;
pub mod idct;
pub mod upsample;

use entropy::{BitReader, HuffmanTable, ZIGZAG};

/// Why a JPEG could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum JpegError {
    /// The data ends before the image is complete.
    #[error("the JPEG data ends before the image is complete (truncated)")]
    Truncated,
    /// Not a JPEG, or a malformed marker segment.
    #[error("malformed JPEG: {0}")]
    Malformed(String),
    /// Entropy-coded data that cannot be decoded.
    #[error("corrupt JPEG data: {0}")]
    Corrupt(String),
    /// A valid JPEG of a kind this decoder does not handle.
    #[error("unsupported JPEG: {0}")]
    Unsupported(String),
}

/// A decoded image: RGB, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 3` bytes.
    pub data: Vec<u8>,
}

/// Images larger than this many pixels (8192x8192) are refused, JPEG and PNG
/// alike: a crafted header must not allocate gigabytes.
pub const MAX_PIXELS: u64 = 1 << 26;

struct Component {
    id: u8,
    h: usize,
    v: usize,
    quant: usize,
    /// Blocks across and down, padded to whole MCUs.
    blocks_w: usize,
    blocks_h: usize,
    /// Samples that belong to the image.
    width: usize,
    height: usize,
    coefficients: Vec<[i16; 64]>,
    dc_table: usize,
    ac_table: usize,
    predictor: i32,
}

struct Frame {
    width: usize,
    height: usize,
    progressive: bool,
    h_max: usize,
    v_max: usize,
    mcus_x: usize,
    mcus_y: usize,
    components: Vec<Component>,
}

/// The decoder's state across marker segments.
#[derive(Default)]
struct Decoder {
    quant: [Option<[u16; 64]>; 4],
    dc_tables: [Option<HuffmanTable>; 4],
    ac_tables: [Option<HuffmanTable>; 4],
    restart_interval: usize,
    frame: Option<Frame>,
    adobe_transform: Option<u8>,
    jfif: bool,
}

/// Decodes a JPEG file to RGB (grayscale is replicated to the three channels),
/// with libjpeg-turbo's default pixels.
pub fn decode_rgb(data: &[u8]) -> Result<RgbImage, JpegError> {
    if data.len() < 2 || data[0] != 0xff || data[1] != 0xd8 {
        return Err(JpegError::Malformed("no SOI marker: not a JPEG".into()));
    }
    let mut d = Decoder::default();
    let mut pos = 2;
    let mut scans = 0;
    loop {
        // Find the next marker (fill bytes 0xFF may precede it).
        while pos < data.len() && data[pos] != 0xff {
            pos += 1;
        }
        while pos < data.len() && data[pos] == 0xff {
            pos += 1;
        }
        let Some(&marker) = data.get(pos) else {
            if scans > 0 {
                break; // No EOI, but every scan was read: libjpeg accepts this too.
            }
            return Err(JpegError::Truncated);
        };
        pos += 1;
        match marker {
            0xd9 => break,                  // EOI
            0xd0..=0xd7 | 0x01 => continue, // stray RSTn / TEM: no segment
            _ => {}
        }
        let length = match data.get(pos..pos + 2) {
            Some(b) => usize::from(u16::from_be_bytes([b[0], b[1]])),
            None => return Err(JpegError::Truncated),
        };
        if length < 2 {
            return Err(JpegError::Malformed(format!("marker 0xFF{marker:02X} at byte {pos} has length {length}")));
        }
        let segment = data.get(pos + 2..pos + length).ok_or(JpegError::Truncated)?;
        let segment_start = pos + 2;
        pos += length;
        match marker {
            0xc0..=0xc2 => d.start_of_frame(segment, marker == 0xc2)?,
            0xc3 | 0xc5..=0xc7 | 0xcb | 0xcd..=0xcf => {
                return Err(JpegError::Unsupported(format!("lossless or hierarchical JPEG (SOF{})", marker - 0xc0)))
            }
            0xc9 | 0xca => return Err(JpegError::Unsupported("arithmetic coding".into())),
            0xc4 => d.huffman_tables(segment)?,
            0xdb => d.quantization_tables(segment)?,
            0xdd => {
                let b = segment.get(..2).ok_or_else(|| JpegError::Malformed("short DRI".into()))?;
                d.restart_interval = usize::from(u16::from_be_bytes([b[0], b[1]]));
            }
            0xdc => return Err(JpegError::Unsupported("DNL marker (height defined after the scan)".into())),
            0xe0 => d.jfif |= segment.starts_with(b"JFIF\0"),
            0xee if segment.starts_with(b"Adobe") && segment.len() >= 12 => d.adobe_transform = Some(segment[11]),
            0xda => {
                pos = d.scan(data, segment, segment_start + segment.len())?;
                scans += 1;
            }
            _ => {} // APPn, COM and the like carry nothing needed here.
        }
    }
    d.output()
}

impl Decoder {
    fn start_of_frame(&mut self, s: &[u8], progressive: bool) -> Result<(), JpegError> {
        if self.frame.is_some() {
            return Err(JpegError::Unsupported("more than one frame".into()));
        }
        let bad = || JpegError::Malformed("short SOF segment".into());
        let precision = *s.first().ok_or_else(bad)?;
        if precision != 8 {
            return Err(JpegError::Unsupported(format!("{precision}-bit samples (8-bit only)")));
        }
        let height = usize::from(u16::from_be_bytes([*s.get(1).ok_or_else(bad)?, *s.get(2).ok_or_else(bad)?]));
        let width = usize::from(u16::from_be_bytes([*s.get(3).ok_or_else(bad)?, *s.get(4).ok_or_else(bad)?]));
        let count = usize::from(*s.get(5).ok_or_else(bad)?);
        if width == 0 || height == 0 {
            return Err(JpegError::Unsupported(format!("image size {width}x{height}")));
        }
        if (width as u64) * (height as u64) > MAX_PIXELS {
            return Err(JpegError::Unsupported(format!("image size {width}x{height} is too large")));
        }
        if count != 1 && count != 3 {
            return Err(JpegError::Unsupported(format!("{count} components (grayscale or 3-component colour only)")));
        }
        let mut components = Vec::with_capacity(count);
        for i in 0..count {
            let c = s.get(6 + 3 * i..9 + 3 * i).ok_or_else(bad)?;
            let (h, v) = (usize::from(c[1] >> 4), usize::from(c[1] & 15));
            if !(1..=4).contains(&h) || !(1..=4).contains(&v) || c[2] > 3 {
                return Err(JpegError::Malformed(format!("component {} has sampling {h}x{v}, table {}", c[0], c[2])));
            }
            components.push(Component {
                id: c[0],
                h,
                v,
                quant: usize::from(c[2]),
                blocks_w: 0,
                blocks_h: 0,
                width: 0,
                height: 0,
                coefficients: Vec::new(),
                dc_table: 0,
                ac_table: 0,
                predictor: 0,
            });
        }
        let h_max = components.iter().map(|c| c.h).max().unwrap_or(1);
        let v_max = components.iter().map(|c| c.v).max().unwrap_or(1);
        let mcus_x = width.div_ceil(8 * h_max);
        let mcus_y = height.div_ceil(8 * v_max);
        for c in &mut components {
            c.blocks_w = mcus_x * c.h;
            c.blocks_h = mcus_y * c.v;
            c.width = (width * c.h).div_ceil(h_max);
            c.height = (height * c.v).div_ceil(v_max);
            c.coefficients = vec![[0; 64]; c.blocks_w * c.blocks_h];
        }
        self.frame = Some(Frame { width, height, progressive, h_max, v_max, mcus_x, mcus_y, components });
        Ok(())
    }

    fn huffman_tables(&mut self, mut s: &[u8]) -> Result<(), JpegError> {
        while !s.is_empty() {
            let bad = || JpegError::Malformed("short DHT segment".into());
            let class_id = s[0];
            let counts: [u8; 16] = s.get(1..17).ok_or_else(bad)?.try_into().expect("16");
            let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
            let values = s.get(17..17 + total).ok_or_else(bad)?;
            let table = HuffmanTable::new(&counts, values).map_err(JpegError::Malformed)?;
            let id = usize::from(class_id & 15);
            if id > 3 {
                return Err(JpegError::Malformed(format!("Huffman table id {id}")));
            }
            match class_id >> 4 {
                0 => self.dc_tables[id] = Some(table),
                1 => self.ac_tables[id] = Some(table),
                c => return Err(JpegError::Malformed(format!("Huffman table class {c}"))),
            }
            s = &s[17 + total..];
        }
        Ok(())
    }

    fn quantization_tables(&mut self, mut s: &[u8]) -> Result<(), JpegError> {
        while !s.is_empty() {
            let (precision, id) = (s[0] >> 4, usize::from(s[0] & 15));
            if id > 3 {
                return Err(JpegError::Malformed(format!("quantization table id {id}")));
            }
            let size = if precision == 0 { 64 } else { 128 };
            let values = s.get(1..1 + size).ok_or_else(|| JpegError::Malformed("short DQT segment".into()))?;
            let mut table = [0u16; 64];
            for k in 0..64 {
                table[ZIGZAG[k]] = if precision == 0 {
                    u16::from(values[k])
                } else {
                    u16::from_be_bytes([values[2 * k], values[2 * k + 1]])
                };
            }
            self.quant[id] = Some(table);
            s = &s[1 + size..];
        }
        Ok(())
    }

    /// Decodes one scan whose header is `header` and whose entropy-coded data
    /// starts at `start`; returns where the data ended (the next marker).
    fn scan(&mut self, data: &[u8], header: &[u8], start: usize) -> Result<usize, JpegError> {
        let frame = self.frame.as_mut().ok_or_else(|| JpegError::Malformed("scan before the frame header".into()))?;
        let bad = || JpegError::Malformed("short SOS segment".into());
        let count = usize::from(*header.first().ok_or_else(bad)?);
        if count == 0 || count > frame.components.len() {
            return Err(JpegError::Malformed(format!("scan of {count} components")));
        }
        let mut members = Vec::with_capacity(count);
        for i in 0..count {
            let c = header.get(1 + 2 * i..3 + 2 * i).ok_or_else(bad)?;
            let index = frame
                .components
                .iter()
                .position(|comp| comp.id == c[0])
                .ok_or_else(|| JpegError::Malformed(format!("scan names component {} the frame lacks", c[0])))?;
            frame.components[index].dc_table = usize::from(c[1] >> 4);
            frame.components[index].ac_table = usize::from(c[1] & 15);
            members.push(index);
        }
        let tail = header.get(1 + 2 * count..4 + 2 * count).ok_or_else(bad)?;
        let (ss, se, ah, al) = (usize::from(tail[0]), usize::from(tail[1]), tail[2] >> 4, u32::from(tail[2] & 15));
        if frame.progressive {
            if ss > se || se > 63 || (ss == 0 && se != 0) || (ss > 0 && count != 1) || al > 13 {
                return Err(JpegError::Malformed(format!("progressive scan Ss {ss} Se {se} of {count} components")));
            }
        } else if ss != 0 || se != 63 {
            return Err(JpegError::Malformed(format!("sequential scan with Ss {ss} Se {se}")));
        }
        let table = |tables: &[Option<HuffmanTable>; 4], id: usize, kind: &str| {
            tables.get(id).and_then(Option::as_ref).cloned().ok_or_else(|| {
                JpegError::Malformed(format!("scan uses {kind} Huffman table {id}, which is not defined"))
            })
        };
        let need_dc = !frame.progressive || (ss == 0 && ah == 0);
        let need_ac = !frame.progressive || ss > 0;
        let mut dc_tables = Vec::new();
        let mut ac_tables = Vec::new();
        for &m in &members {
            let c = &frame.components[m];
            dc_tables.push(if need_dc { Some(table(&self.dc_tables, c.dc_table, "DC")?) } else { None });
            ac_tables.push(if need_ac { Some(table(&self.ac_tables, c.ac_table, "AC")?) } else { None });
        }
        for c in &mut frame.components {
            c.predictor = 0;
        }

        let mut reader = BitReader::new(data, start);
        let mut eob_run = 0u32;
        // Interleaved scans go MCU by MCU; a one-component scan block by block
        // over the component's own (unpadded) block grid.
        let (units_x, units_y) = if count == 1 {
            let c = &frame.components[members[0]];
            (c.width.div_ceil(8), c.height.div_ceil(8))
        } else {
            (frame.mcus_x, frame.mcus_y)
        };
        let mut restarts = 0u8;
        for unit in 0..units_x * units_y {
            if self.restart_interval > 0 && unit > 0 && unit % self.restart_interval == 0 {
                reader.restart(restarts)?;
                restarts = (restarts + 1) % 8;
                eob_run = 0;
                for c in &mut frame.components {
                    c.predictor = 0;
                }
            }
            let (ux, uy) = (unit % units_x, unit / units_x);
            for (i, &m) in members.iter().enumerate() {
                let c = &mut frame.components[m];
                // The unit's blocks of this component: one in a one-component
                // scan, h × v in an interleaved one.
                let (h, v) = if count == 1 { (1, 1) } else { (c.h, c.v) };
                for by in 0..v {
                    for bx in 0..h {
                        let b =
                            if count == 1 { uy * c.blocks_w + ux } else { (uy * v + by) * c.blocks_w + ux * h + bx };
                        let block = &mut c.coefficients[b];
                        if !frame.progressive {
                            let (dc, ac) = (dc_tables[i].as_ref().expect("dc"), ac_tables[i].as_ref().expect("ac"));
                            entropy::decode_sequential(&mut reader, dc, ac, &mut c.predictor, block)?;
                        } else if ss == 0 {
                            if ah == 0 {
                                let dc = dc_tables[i].as_ref().expect("dc");
                                entropy::decode_dc_first(&mut reader, dc, &mut c.predictor, al, block)?;
                            } else {
                                entropy::decode_dc_refine(&mut reader, al, block);
                            }
                        } else {
                            let ac = ac_tables[i].as_ref().expect("ac");
                            if ah == 0 {
                                entropy::decode_ac_first(&mut reader, ac, (ss, se, al), &mut eob_run, block)?;
                            } else {
                                entropy::decode_ac_refine(&mut reader, ac, (ss, se, al), &mut eob_run, block)?;
                            }
                        }
                    }
                }
            }
            if reader.overran() {
                return Err(JpegError::Truncated);
            }
        }
        Ok(reader.position)
    }

    /// Dequantizes, inverse-transforms, upsamples and converts to RGB.
    fn output(self) -> Result<RgbImage, JpegError> {
        let frame = self.frame.ok_or_else(|| JpegError::Malformed("no frame header (SOF)".into()))?;
        let mut planes = Vec::with_capacity(frame.components.len());
        for c in &frame.components {
            let quant = self.quant[c.quant]
                .ok_or_else(|| JpegError::Malformed(format!("quantization table {} is not defined", c.quant)))?;
            let stride = c.blocks_w * 8;
            let mut samples = vec![0u8; stride * c.blocks_h * 8];
            for by in 0..c.blocks_h {
                for bx in 0..c.blocks_w {
                    let offset = by * 8 * stride + bx * 8;
                    idct::idct_islow(&c.coefficients[by * c.blocks_w + bx], &quant, &mut samples[offset..], stride);
                }
            }
            planes.push((samples, stride));
        }
        if frame.components.iter().any(|c| frame.h_max % c.h != 0 || frame.v_max % c.v != 0) {
            return Err(JpegError::Unsupported("sampling factors that do not divide the largest".into()));
        }
        let (width, height) = (frame.width, frame.height);
        let full: Vec<Vec<u8>> = frame
            .components
            .iter()
            .zip(&planes)
            .map(|(c, (samples, stride))| {
                let plane = upsample::Plane { samples, stride: *stride, width: c.width, height: c.height };
                upsample::upsample(&plane, frame.h_max / c.h, frame.v_max / c.v, width, height)
            })
            .collect();
        let mut data = vec![0u8; width * height * 3];
        if full.len() == 1 {
            for (rgb, &y) in data.chunks_exact_mut(3).zip(&full[0]) {
                rgb.fill(y);
            }
        } else {
            // libjpeg's colour space guess: JFIF or Adobe transform 1 is
            // YCbCr; Adobe transform 0 or components named R, G, B is RGB.
            let ids: Vec<u8> = frame.components.iter().map(|c| c.id).collect();
            let rgb_source = match self.adobe_transform {
                Some(t) => t == 0,
                None => !self.jfif && ids == [b'R', b'G', b'B'],
            };
            let table = upsample::YccToRgb::new();
            let pixels = data.chunks_exact_mut(3).zip(&full[0]).zip(&full[1]).zip(&full[2]);
            for (((rgb, &a), &b), &c) in pixels {
                let out = if rgb_source { [a, b, c] } else { table.rgb(a, b, c) };
                rgb.copy_from_slice(&out);
            }
        }
        Ok(RgbImage { width: width as u32, height: height as u32, data })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixture(name: &str) -> Vec<u8> {
        let dir = rovmap_test_support::fixture("jpeg");
        std::fs::read(dir.join(name)).expect("fixture")
    }

    /// Cut short or with bytes flipped, a file gives an error or an image,
    /// never a panic; a cut through the entropy data is said to be truncated.
    #[test]
    fn truncated_and_corrupt_files_are_errors_not_panics() {
        for name in ["overhead_420.jpg", "rov_progressive.jpg", "rov_restart.jpg", "overhead_gray.jpg"] {
            let data = fixture(name);
            for cut in (0..data.len() - 2).step_by(97) {
                let result = decode_rgb(&data[..cut]);
                assert!(result.is_err(), "{name} cut at {cut} decoded");
            }
            let mid = decode_rgb(&data[..data.len() * 2 / 3]).unwrap_err();
            assert_eq!(mid, JpegError::Truncated, "{name}");
            let mut state = 99u64;
            for _ in 0..300 {
                let mut bad = data.clone();
                for _ in 0..3 {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    let at = (state >> 33) as usize % bad.len();
                    bad[at] ^= (state >> 17) as u8 | 1;
                }
                let _ = decode_rgb(&bad);
            }
        }
        assert!(matches!(decode_rgb(b"not a jpeg"), Err(JpegError::Malformed(_))));
        assert_eq!(decode_rgb(&[0xff, 0xd8, 0xff]), Err(JpegError::Truncated));
    }

    /// The fixtures of tools/jpeg_reference.py: every kind of file, against
    /// libjpeg-turbo's pixels (OpenCV's imdecode), sample for sample.
    #[test]
    fn pixels_equal_libjpeg_turbo_on_every_kind_of_file() {
        let dir = rovmap_test_support::fixture("jpeg");
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .expect("fixtures/jpeg")
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
            .collect();
        names.sort();
        assert_eq!(names.len(), 12, "{names:?}");
        for path in names {
            let data = std::fs::read(&path).expect("read");
            let reference = image::open(path.with_extension("opencv.png")).expect("png").to_rgb8();
            let ours = decode_rgb(&data).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_eq!((ours.width, ours.height), reference.dimensions());
            let differing = ours.data.iter().zip(reference.as_raw()).filter(|(a, b)| a != b).count();
            assert_eq!(differing, 0, "{}: {differing} samples differ from libjpeg-turbo's", path.display());
        }
    }
}
