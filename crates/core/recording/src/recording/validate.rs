//! Checks a record's length-prefixed fields against the record's own length
//! before the `mcap` crate parses it: its parser allocates what a length field
//! says before reading, so a corrupt string length could ask for gigabytes
//! (found by rovmap-fuzz).

use mcap::records::op;

/// A cursor over a record body that checks every length against what remains.
struct Fields<'a> {
    rest: &'a [u8],
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8], String> {
        if n > self.rest.len() as u64 {
            return Err(format!("{what} claims {n} bytes, {} remain in the record", self.rest.len()));
        }
        let (head, tail) = self.rest.split_at(n as usize);
        self.rest = tail;
        Ok(head)
    }

    fn fixed(&mut self, n: u64, what: &str) -> Result<(), String> {
        self.take(n, what).map(|_| ())
    }

    fn u32_len(&mut self, what: &str) -> Result<u64, String> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as u64)
    }

    fn u64_len(&mut self, what: &str) -> Result<u64, String> {
        let b = self.take(8, what)?;
        Ok(u64::from_le_bytes(b.try_into().unwrap_or([0xff; 8])))
    }

    /// A u32-length-prefixed string or byte array.
    fn prefixed(&mut self, what: &str) -> Result<(), String> {
        let n = self.u32_len(what)?;
        self.fixed(n, what)
    }

    /// A map of string to string: u32 byte length, then (string, string) pairs.
    fn string_map(&mut self, what: &str) -> Result<(), String> {
        let n = self.u32_len(what)?;
        let mut inner = Fields { rest: self.take(n, what)? };
        while !inner.rest.is_empty() {
            inner.prefixed(what)?;
            inner.prefixed(what)?;
        }
        Ok(())
    }
}

/// `Ok` if every length-prefixed field of the record fits inside it.
pub(crate) fn check_record(opcode: u8, body: &[u8]) -> Result<(), String> {
    let mut f = Fields { rest: body };
    match opcode {
        op::HEADER => {
            f.prefixed("header profile")?;
            f.prefixed("header library")?;
        }
        op::SCHEMA => {
            f.fixed(2, "schema id")?;
            f.prefixed("schema name")?;
            f.prefixed("schema encoding")?;
            f.prefixed("schema data")?;
        }
        op::CHANNEL => {
            f.fixed(4, "channel ids")?;
            f.prefixed("channel topic")?;
            f.prefixed("channel message encoding")?;
            f.string_map("channel metadata")?;
        }
        op::CHUNK => {
            f.fixed(28, "chunk header")?;
            f.prefixed("chunk compression")?;
            let n = f.u64_len("chunk records length")?;
            f.fixed(n, "chunk records")?;
        }
        op::CHUNK_INDEX => {
            f.fixed(32, "chunk index times and offsets")?;
            f.prefixed("chunk index message index offsets")?;
            f.fixed(8, "chunk index message index length")?;
            f.prefixed("chunk index compression")?;
            f.fixed(16, "chunk index sizes")?;
        }
        op::MESSAGE_INDEX => {
            f.fixed(2, "message index channel id")?;
            f.prefixed("message index records")?;
        }
        op::ATTACHMENT => {
            f.fixed(16, "attachment times")?;
            f.prefixed("attachment name")?;
            f.prefixed("attachment media type")?;
            let n = f.u64_len("attachment data length")?;
            f.fixed(n, "attachment data")?;
            // The crate slices the CRC off the end before checking the data's
            // length: a record without room for it would panic there.
            f.fixed(4, "attachment crc")?;
        }
        op::ATTACHMENT_INDEX => {
            f.fixed(40, "attachment index fields")?;
            f.prefixed("attachment index name")?;
            f.prefixed("attachment index media type")?;
        }
        op::STATISTICS => {
            f.fixed(8 + 2 + 4 * 4 + 16, "statistics counts")?;
            f.prefixed("statistics channel message counts")?;
        }
        op::METADATA => {
            f.prefixed("metadata name")?;
            f.string_map("metadata entries")?;
        }
        op::METADATA_INDEX => {
            f.fixed(16, "metadata index offset and length")?;
            f.prefixed("metadata index name")?;
        }
        _ => {}
    }
    Ok(())
}

/// Parses a record with the `mcap` crate after [`check_record`].
pub(crate) fn parse_checked(opcode: u8, body: &[u8]) -> Result<mcap::records::Record<'_>, String> {
    check_record(opcode, body)?;
    mcap::parse_record(opcode, body).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_string_longer_than_its_record_is_refused_before_parsing() {
        // A channel whose topic claims 2.5 GB.
        let mut body = vec![1, 0, 1, 0];
        body.extend_from_slice(&2_529_755_139u32.to_le_bytes());
        body.extend_from_slice(b"/imu");
        let e = parse_checked(op::CHANNEL, &body).unwrap_err();
        assert!(e.contains("channel topic claims 2529755139 bytes"), "{e}");
        // A well-formed one passes.
        let mut good = vec![1, 0, 1, 0];
        for s in ["/imu", "cdr"] {
            good.extend_from_slice(&(s.len() as u32).to_le_bytes());
            good.extend_from_slice(s.as_bytes());
        }
        good.extend_from_slice(&0u32.to_le_bytes());
        assert!(parse_checked(op::CHANNEL, &good).is_ok());
    }

    #[test]
    fn an_attachment_without_room_for_its_crc_is_refused_before_parsing() {
        // Times, empty name and media type, data length 0, and no CRC: the
        // crate's parser would slice past the body (found by rovmap-fuzz).
        let mut body = vec![0u8; 16];
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&0u32.to_le_bytes());
        body.extend_from_slice(&0u64.to_le_bytes());
        let e = parse_checked(op::ATTACHMENT, &body).unwrap_err();
        assert!(e.contains("attachment crc claims 4 bytes, 0 remain"), "{e}");
        body.extend_from_slice(&0u32.to_le_bytes());
        assert!(parse_checked(op::ATTACHMENT, &body).is_ok());
    }
}
