//! Huffman-coded entropy data: the bit reader (byte stuffing, restart
//! markers) and the block decoders of sequential and progressive scans
//! (ITU T.81 F.2 and G.1.2).

use super::JpegError;

/// Natural (row-major) position of the k-th coefficient in zig-zag order.
pub const ZIGZAG: [usize; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20, 13, 6, 7, 14, 21,
    28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59, 52, 45, 38, 31, 39, 46, 53, 60, 61, 54,
    47, 55, 62, 63,
];

/// A Huffman table in canonical form (T.81 C and F.2.2.3).
#[derive(Clone, Debug, Default)]
pub struct HuffmanTable {
    /// Largest code of each length 1..=16 (-1: none), and where its values start.
    max_code: [i32; 17],
    value_offset: [i32; 17],
    values: Vec<u8>,
    /// Fast path: the value and length of every code of up to 9 bits, by the
    /// next 9 bits of input (length 0: longer code).
    lookup: Vec<(u8, u8)>,
}

const LOOKUP_BITS: u32 = 9;

impl HuffmanTable {
    /// From DHT's 16 counts and the values.
    pub fn new(counts: &[u8; 16], values: &[u8]) -> Result<Self, String> {
        let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
        if total != values.len() || total > 256 {
            return Err(format!("Huffman table counts {total} codes but has {} values", values.len()));
        }
        let mut t = HuffmanTable {
            max_code: [-1; 17],
            value_offset: [0; 17],
            values: values.to_vec(),
            lookup: vec![(0, 0); 1 << LOOKUP_BITS],
        };
        let mut code: i32 = 0;
        let mut k: i32 = 0;
        for len in 1..=16 {
            let n = i32::from(counts[len - 1]);
            if n > 0 {
                t.value_offset[len] = k - code;
                for i in 0..n {
                    let c = code + i;
                    if len as u32 <= LOOKUP_BITS {
                        let shift = LOOKUP_BITS - len as u32;
                        for fill in 0..(1 << shift) {
                            t.lookup[((c << shift) | fill) as usize] = (values[(k + i) as usize], len as u8);
                        }
                    }
                }
                code += n;
                k += n;
                t.max_code[len] = code - 1;
            }
            if code > (1 << len) {
                return Err("Huffman table has more codes than fit their lengths".into());
            }
            code <<= 1;
        }
        Ok(t)
    }
}

/// Reads bits from entropy-coded data, removing stuffed zero bytes and
/// stopping at markers (after which it reads zeros, as libjpeg does).
pub struct BitReader<'a> {
    data: &'a [u8],
    pub position: usize,
    buffer: u64,
    bits: u32,
    /// The marker that ended the data, once reached.
    pub marker: Option<u8>,
    /// Zero bits supplied past the end of the data.
    padding: u32,
}

impl<'a> BitReader<'a> {
    pub fn new(data: &'a [u8], position: usize) -> Self {
        BitReader { data, position, buffer: 0, bits: 0, marker: None, padding: 0 }
    }

    fn fill(&mut self) {
        while self.bits <= 56 {
            let byte = if self.marker.is_some() {
                self.padding += 8;
                0
            } else if self.position >= self.data.len() {
                self.marker = Some(0);
                self.padding += 8;
                0
            } else {
                let b = self.data[self.position];
                if b == 0xff {
                    // A stuffed zero is data; anything else is a marker.
                    let mut next = self.position + 1;
                    while self.data.get(next) == Some(&0xff) {
                        next += 1;
                    }
                    match self.data.get(next) {
                        Some(0) => {
                            self.position = next + 1;
                            0xff
                        }
                        Some(&m) => {
                            self.marker = Some(m);
                            self.position = next - 1;
                            self.padding += 8;
                            0
                        }
                        None => {
                            self.marker = Some(0);
                            self.position = self.data.len();
                            self.padding += 8;
                            0
                        }
                    }
                } else {
                    self.position += 1;
                    b
                }
            };
            self.buffer |= u64::from(byte) << (56 - self.bits);
            self.bits += 8;
        }
    }

    /// Whether the decoder consumed bits past the end of the data (it was
    /// cut short): the zeros supplied after it are more than those still
    /// unread.
    pub fn overran(&self) -> bool {
        self.padding > self.bits
    }

    #[inline]
    fn peek(&mut self, n: u32) -> u32 {
        if self.bits < n {
            self.fill();
        }
        (self.buffer >> (64 - n)) as u32
    }

    #[inline]
    fn consume(&mut self, n: u32) {
        self.buffer <<= n;
        self.bits -= n;
    }

    /// `n` bits (n ≤ 16) as an unsigned number.
    #[inline]
    pub fn bits(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        let v = self.peek(n);
        self.consume(n);
        v
    }

    /// One bit.
    #[inline]
    pub fn bit(&mut self) -> bool {
        self.bits(1) == 1
    }

    /// `n` bits as the signed value of T.81 F.2.2.1 (EXTEND).
    #[inline]
    pub fn receive_extend(&mut self, n: u32) -> i32 {
        if n == 0 {
            return 0;
        }
        let v = self.bits(n) as i32;
        if v < 1 << (n - 1) {
            v - (1 << n) + 1
        } else {
            v
        }
    }

    /// The next Huffman-coded value.
    pub fn decode(&mut self, table: &HuffmanTable) -> Result<u8, JpegError> {
        let look = self.peek(LOOKUP_BITS) as usize;
        let (value, len) = table.lookup[look];
        if len > 0 {
            self.consume(u32::from(len));
            return Ok(value);
        }
        let code = self.peek(16) as i32;
        for len in 1..=16usize {
            let c = code >> (16 - len);
            if table.max_code[len] >= c && table.max_code[len] >= 0 {
                let index = (c + table.value_offset[len]) as usize;
                self.consume(len as u32);
                return table.values.get(index).copied().ok_or(JpegError::Corrupt("bad Huffman code".into()));
            }
        }
        Err(JpegError::Corrupt(format!("no Huffman code matches the data near byte {}", self.position)))
    }

    /// Skips to the byte boundary and past the restart marker `RSTn` that must come next.
    pub fn restart(&mut self, expected: u8) -> Result<(), JpegError> {
        self.buffer = 0;
        self.bits = 0;
        self.padding = 0;
        if self.marker.is_none() {
            // Find the marker: skip the rest of the current byte run.
            let is_marker = |d: &[u8], p: usize| d[p] == 0xff && !matches!(d[p + 1], 0 | 0xff);
            while self.position + 1 < self.data.len() && !is_marker(self.data, self.position) {
                self.position += 1;
            }
            self.marker = self.data.get(self.position + 1).copied();
        }
        match self.marker {
            Some(0) | None => Err(JpegError::Truncated),
            Some(m) if m == 0xd0 + expected => {
                self.position += 2;
                self.marker = None;
                Ok(())
            }
            Some(m) => Err(JpegError::Corrupt(format!(
                "expected restart marker RST{expected} at byte {}, found 0xFF{m:02X}",
                self.position
            ))),
        }
    }
}

/// The next DC difference (T.81 F.2.2.1).
fn dc_difference(r: &mut BitReader, dc: &HuffmanTable) -> Result<i32, JpegError> {
    let t = r.decode(dc)?;
    if t > 16 {
        return Err(JpegError::Corrupt(format!("DC magnitude category {t}")));
    }
    Ok(r.receive_extend(u32::from(t)))
}

/// Decodes one block of a sequential scan (DC then AC) into `block`
/// (zig-zag coefficients placed in natural order).
pub fn decode_sequential(
    r: &mut BitReader,
    dc: &HuffmanTable,
    ac: &HuffmanTable,
    predictor: &mut i32,
    block: &mut [i16; 64],
) -> Result<(), JpegError> {
    *predictor = predictor.wrapping_add(dc_difference(r, dc)?);
    block[0] = *predictor as i16;
    let mut k = 1;
    while k < 64 {
        let rs = r.decode(ac)?;
        let (run, size) = (usize::from(rs >> 4), u32::from(rs & 15));
        if size == 0 {
            if run != 15 {
                break;
            }
            k += 16;
            continue;
        }
        k += run;
        if k > 63 {
            return Err(JpegError::Corrupt("AC coefficient index past 63".into()));
        }
        block[ZIGZAG[k]] = r.receive_extend(size) as i16;
        k += 1;
    }
    Ok(())
}

/// A progressive scan's first DC pass (`Ah = 0`) for one block.
pub fn decode_dc_first(
    r: &mut BitReader,
    dc: &HuffmanTable,
    predictor: &mut i32,
    al: u32,
    block: &mut [i16; 64],
) -> Result<(), JpegError> {
    *predictor = predictor.wrapping_add(dc_difference(r, dc)?);
    block[0] = (*predictor << al) as i16;
    Ok(())
}

/// A progressive DC refinement bit.
pub fn decode_dc_refine(r: &mut BitReader, al: u32, block: &mut [i16; 64]) {
    if r.bit() {
        block[0] |= 1 << al;
    }
}

/// A progressive scan's first AC pass over `ss..=se` for one block.
pub fn decode_ac_first(
    r: &mut BitReader,
    ac: &HuffmanTable,
    (ss, se, al): (usize, usize, u32),
    eob_run: &mut u32,
    block: &mut [i16; 64],
) -> Result<(), JpegError> {
    if *eob_run > 0 {
        *eob_run -= 1;
        return Ok(());
    }
    let mut k = ss;
    while k <= se {
        let rs = r.decode(ac)?;
        let (run, size) = (u32::from(rs >> 4), u32::from(rs & 15));
        if size == 0 {
            if run < 15 {
                *eob_run = (1 << run) - 1 + r.bits(run);
                break;
            }
            k += 16;
            continue;
        }
        k += run as usize;
        if k > 63 {
            return Err(JpegError::Corrupt("AC coefficient index past 63".into()));
        }
        block[ZIGZAG[k]] = (r.receive_extend(size) * (1 << al)) as i16;
        k += 1;
    }
    Ok(())
}

/// A progressive AC refinement pass over `ss..=se` for one block (T.81
/// G.1.2.3, as libjpeg's `decode_mcu_AC_refine`).
pub fn decode_ac_refine(
    r: &mut BitReader,
    ac: &HuffmanTable,
    (ss, se, al): (usize, usize, u32),
    eob_run: &mut u32,
    block: &mut [i16; 64],
) -> Result<(), JpegError> {
    let p1: i16 = 1 << al;
    let m1: i16 = -1 << al;
    let mut k = ss;
    let refine = |r: &mut BitReader, coefficient: &mut i16| {
        if r.bit() && (*coefficient & p1) == 0 {
            *coefficient = coefficient.wrapping_add(if *coefficient >= 0 { p1 } else { m1 });
        }
    };
    if *eob_run == 0 {
        while k <= se {
            let rs = r.decode(ac)?;
            let mut run = i32::from(rs >> 4);
            let size = rs & 15;
            let mut value = 0;
            if size != 0 {
                if size != 1 {
                    return Err(JpegError::Corrupt(format!("AC refinement magnitude {size} (must be 1)")));
                }
                value = if r.bit() { p1 } else { m1 };
            } else if run != 15 {
                *eob_run = (1 << run) + r.bits(run as u32);
                break;
            }
            while k <= se {
                let coefficient = &mut block[ZIGZAG[k]];
                if *coefficient != 0 {
                    refine(r, coefficient);
                } else {
                    if run == 0 {
                        break;
                    }
                    run -= 1;
                }
                k += 1;
            }
            if value != 0 {
                if k > 63 {
                    return Err(JpegError::Corrupt("AC coefficient index past 63".into()));
                }
                block[ZIGZAG[k]] = value;
            }
            k += 1;
        }
    }
    if *eob_run > 0 {
        while k <= se {
            let coefficient = &mut block[ZIGZAG[k]];
            if *coefficient != 0 {
                refine(r, coefficient);
            }
            k += 1;
        }
        *eob_run -= 1;
    }
    Ok(())
}
