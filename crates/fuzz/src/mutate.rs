//! The pseudo-random generator and the byte-level mutations.

/// xorshift64*: small, fast, and the same sequence on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed` (0 is replaced by a fixed non-zero constant).
    pub fn new(seed: u64) -> Rng {
        Rng(if seed == 0 { 0x9e37_79b9_7f4a_7c15 } else { seed })
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }

    /// True with probability `1 / n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }

    /// A length, biased towards small ones: `1..=max`.
    pub fn small_len(&mut self, max: usize) -> usize {
        let max = max.max(1);
        let cap = match self.below(4) {
            0 => 4,
            1 => 32,
            2 => 512,
            _ => max,
        };
        1 + self.below(cap.min(max))
    }
}

/// Interesting little-endian values: MCAP record lengths are u64 LE, CDR
/// lengths and counts u32 LE, so maxima, off-by-ones and small numbers.
const INTERESTING_U32: [u32; 12] = [0, 1, 2, 3, 4, 7, 8, 16, 0x7fff_ffff, 0x8000_0000, 0xffff_fffe, 0xffff_ffff];
const INTERESTING_U64: [u64; 8] =
    [0, 1, 9, 0x7fff_ffff_ffff_ffff, 0x8000_0000_0000_0000, 0xffff_ffff_ffff_fffe, u64::MAX, 1 << 32];
const INTERESTING_U8: [u8; 6] = [0, 0xff, 0x7f, 0x80, 1, 0xfe];

/// Largest input the mutator produces.
pub const MAX_INPUT_LEN: usize = 4 << 20;

/// Names of the mutations, in the order of [`mutate_once`]'s choice.
pub const MUTATIONS: [&str; 11] = [
    "bit flip",
    "random byte",
    "interesting byte",
    "interesting u32",
    "interesting u64",
    "add to u32",
    "truncate",
    "delete range",
    "duplicate range",
    "splice",
    "insert random bytes",
];

fn put(data: &mut [u8], at: usize, bytes: &[u8]) {
    let end = (at + bytes.len()).min(data.len());
    data[at..end].copy_from_slice(&bytes[..end - at]);
}

/// Applies one random mutation to `data`; `other` is a second input to splice from.
pub fn mutate_once(rng: &mut Rng, data: &mut Vec<u8>, other: &[u8]) {
    if data.is_empty() {
        data.extend((0..rng.small_len(16)).map(|_| rng.next_u64() as u8));
        return;
    }
    let len = data.len();
    let at = rng.below(len);
    match rng.below(MUTATIONS.len()) {
        0 => data[at] ^= 1 << rng.below(8),
        1 => data[at] = rng.next_u64() as u8,
        2 => data[at] = INTERESTING_U8[rng.below(INTERESTING_U8.len())],
        3 => {
            let v = INTERESTING_U32[rng.below(INTERESTING_U32.len())];
            let v = if rng.one_in(4) { v.wrapping_add(rng.below(64) as u32) } else { v };
            put(data, at, &v.to_le_bytes());
        }
        4 => {
            let v = INTERESTING_U64[rng.below(INTERESTING_U64.len())];
            let v = if rng.one_in(4) { v.wrapping_sub(rng.below(64) as u64) } else { v };
            put(data, at, &v.to_le_bytes());
        }
        5 => {
            if at + 4 <= len {
                let old = u32::from_le_bytes(data[at..at + 4].try_into().expect("4 bytes"));
                let delta = rng.below(33) as i64 - 16;
                put(data, at, &(old as i64 + delta).to_le_bytes()[..4]);
            }
        }
        6 => data.truncate(at),
        7 => {
            let n = rng.small_len(len - at);
            data.drain(at..at + n);
        }
        8 => {
            let n = rng.small_len(len - at);
            if len + n <= MAX_INPUT_LEN {
                let copy = data[at..at + n].to_vec();
                let to = rng.below(len + 1);
                data.splice(to..to, copy);
            }
        }
        9 => {
            if !other.is_empty() {
                // Keep a prefix of this input, continue with a suffix of the other.
                let from = rng.below(other.len());
                let n = rng.small_len(other.len() - from).min(MAX_INPUT_LEN.saturating_sub(at));
                data.truncate(at);
                data.extend_from_slice(&other[from..from + n]);
            }
        }
        _ => {
            let n = rng.small_len(64);
            if len + n <= MAX_INPUT_LEN {
                let bytes: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
                data.splice(at..at, bytes);
            }
        }
    }
}

/// Applies a stack of 1 to 16 mutations (1, 2, 4, 8 or 16; mostly few).
pub fn mutate(rng: &mut Rng, data: &mut Vec<u8>, other: &[u8]) {
    let count = 1usize << rng.below(5).min(rng.below(5));
    for _ in 0..count {
        mutate_once(rng, data, other);
    }
}

/// Tokens a text mutation inserts or substitutes: numbers at the edges of
/// what parsers accept, YAML/JSON/TOML/CSV structure, and long or deep runs.
const TOKENS: [&str; 40] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    ".inf",
    "1e309",
    "-1e309",
    "1e-320",
    "-0",
    "0",
    "0x10",
    "1_000",
    "+5",
    "99999999999999999999",
    "4294967296",
    "-1",
    "null",
    "~",
    "true",
    "\"\"",
    "[]",
    "{}",
    "[",
    "]",
    "{",
    "}",
    ":",
    ",",
    ", ,",
    "\n",
    "\r\n",
    "\t",
    "- ",
    "&a ",
    "*a",
    "!!binary ",
    "# ",
    "\"",
    "'",
    "=",
];

/// Applies one text mutation: a token inserted or substituted for a word, a
/// line duplicated or removed, a number replaced, or deep nesting.
pub fn mutate_text(rng: &mut Rng, data: &mut Vec<u8>, other: &[u8]) {
    if data.is_empty() || rng.one_in(8) {
        return mutate_once(rng, data, other);
    }
    let at = rng.below(data.len() + 1);
    match rng.below(6) {
        0 => {
            let token = TOKENS[rng.below(TOKENS.len())].as_bytes().to_vec();
            data.splice(at..at, token);
        }
        1 => {
            // Replace the word (or number) around `at`.
            let is_word = |b: u8| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'-' | b'+' | b'_');
            let mut start = at.min(data.len());
            while start > 0 && is_word(data[start - 1]) {
                start -= 1;
            }
            let mut end = at.min(data.len());
            while end < data.len() && is_word(data[end]) {
                end += 1;
            }
            let token = TOKENS[rng.below(TOKENS.len())].as_bytes().to_vec();
            data.splice(start..end, token);
        }
        2 | 3 => {
            let lines: Vec<(usize, usize)> = {
                let mut out = Vec::new();
                let mut start = 0;
                for (i, &b) in data.iter().enumerate() {
                    if b == b'\n' {
                        out.push((start, i + 1));
                        start = i + 1;
                    }
                }
                if start < data.len() {
                    out.push((start, data.len()));
                }
                out
            };
            let (s, e) = lines[rng.below(lines.len())];
            if rng.one_in(2) && data.len() + (e - s) <= MAX_INPUT_LEN {
                let line = data[s..e].to_vec();
                data.splice(e..e, line);
            } else {
                data.drain(s..e);
            }
        }
        4 => {
            let n = [1, 7, 100, 5000][rng.below(4)];
            let (open, close) = [("[", "]"), ("{a: ", "}"), ("- ", ""), ("  ", "")][rng.below(4)];
            if data.len() + n * (open.len() + close.len()) <= MAX_INPUT_LEN {
                let nested = format!("{}{}", open.repeat(n), close.repeat(n)).into_bytes();
                data.splice(at..at, nested);
            }
        }
        _ => mutate_once(rng, data, other),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_generator_is_deterministic_and_mutations_stay_in_bounds() {
        let (mut a, mut b) = (Rng::new(7), Rng::new(7));
        assert!((0..100).all(|_| a.next_u64() == b.next_u64()));
        let mut rng = Rng::new(1);
        let other = vec![0xaa; 100];
        for _ in 0..10_000 {
            let mut data = vec![0u8; rng.below(40)];
            mutate(&mut rng, &mut data, &other);
            assert!(data.len() <= MAX_INPUT_LEN);
            mutate_text(&mut rng, &mut data, &other);
            assert!(data.len() <= MAX_INPUT_LEN);
        }
    }
}
