//! MCAP's records read from a file nobody vouches for (a bag whose writer
//! was killed, or any `.mcap` a user hands `bench reindex`): every length
//! it claims is checked against the bytes there before anything is
//! allocated for it. The mcap crate's parser reserves a string's claimed
//! length before reading it, so a 4-byte length of 0xFFFF_FFFF would ask
//! for 4 GiB; its chunk reader takes a bound on a record's length.

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// An MCAP file's first and last 8 bytes.
pub(crate) const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Longest record `Records` takes from a file of `len` bytes: a chunk
/// expands to at most some hundred times its compressed size (LZ4's bound
/// is 255), so a length beyond this is corrupt, and an error rather than
/// an allocation of what it claims.
fn record_limit(len: usize) -> usize {
    len.saturating_mul(256).clamp(64 << 20, 4 << 30)
}

/// Every record of an MCAP file, chunks unpacked, as mcap's
/// `ChunkFlattener` reads them, but with `record_limit` on each record's
/// (and each chunk's decompressed) length and `fields_fit` before a record
/// is parsed. It ends after the footer or after the first error.
pub(crate) struct Records<'a> {
    buf: &'a [u8],
    reader: LinearReader,
    done: bool,
}

impl<'a> Records<'a> {
    pub(crate) fn new(buf: &'a [u8]) -> Self {
        let options = LinearReaderOptions::default()
            .with_skip_end_magic(true)
            .with_record_length_limit(record_limit(buf.len()));
        Self {
            buf,
            reader: LinearReader::new_with_options(options),
            done: false,
        }
    }
}

impl Iterator for Records<'_> {
    type Item = Result<Record<'static>, String>;

    fn next(&mut self) -> Option<Self::Item> {
        let item = self.read()?;
        self.done = !matches!(item, Ok(ref r) if !matches!(r, Record::Footer(_)));
        Some(item)
    }
}

impl Records<'_> {
    fn read(&mut self) -> Option<Result<Record<'static>, String>> {
        if self.done {
            return None;
        }
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.buf.len());
                    self.reader.insert(n).copy_from_slice(&self.buf[..n]);
                    self.reader.notify_read(n);
                    self.buf = &self.buf[n..];
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    if !fields_fit(opcode, data) {
                        return Some(Err(format!(
                            "record 0x{opcode:02x} claims more bytes than it holds"
                        )));
                    }
                    return Some(
                        mcap::parse_record(opcode, data)
                            .map(Record::into_owned)
                            .map_err(|e| e.to_string()),
                    );
                }
                Err(e) => return Some(Err(e.to_string())),
            }
        }
        None
    }
}

/// A record body walked field by field (the MCAP spec's layouts).
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn skip(&mut self, n: usize) -> Option<()> {
        self.0 = self.0.get(n..)?;
        Some(())
    }
    fn len32(&mut self) -> Option<usize> {
        let n = u32::from_le_bytes(self.0.get(..4)?.try_into().ok()?);
        self.skip(4)?;
        usize::try_from(n).ok()
    }
    fn len64(&mut self) -> Option<usize> {
        let n = u64::from_le_bytes(self.0.get(..8)?.try_into().ok()?);
        self.skip(8)?;
        usize::try_from(n).ok()
    }
    /// A string or byte array with a u32 length.
    fn bytes32(&mut self) -> Option<()> {
        let n = self.len32()?;
        self.skip(n)
    }
    fn bytes64(&mut self) -> Option<()> {
        let n = self.len64()?;
        self.skip(n)
    }
    /// A map of strings: a u32 byte length, then key and value strings.
    fn string_map(&mut self) -> Option<()> {
        let n = self.len32()?;
        let mut map = Fields(self.0.get(..n)?);
        while !map.0.is_empty() {
            map.bytes32()?;
            map.bytes32()?;
        }
        self.skip(n)
    }
}

/// Whether every length-prefixed field of a record of `opcode` fits in
/// `body` (fixed fields and maps of integers the parser reads as it goes,
/// so only strings and byte arrays are checked).
fn fields_fit(opcode: u8, body: &[u8]) -> bool {
    let mut f = Fields(body);
    let fit = match opcode {
        // Header: profile, library.
        0x01 => f.bytes32().and_then(|()| f.bytes32()),
        // Schema: id, name, encoding, data.
        0x03 => f
            .skip(2)
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes32()),
        // Channel: id, schema id, topic, message encoding, metadata.
        0x04 => f
            .skip(4)
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes32())
            .and_then(|()| f.string_map()),
        // Chunk: times, size, crc, compression, records.
        0x06 => f
            .skip(28)
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes64()),
        // Chunk index: times, offsets, message index offsets (integers),
        // index length, compression, sizes.
        0x08 => f
            .skip(32)
            .and_then(|()| f.bytes32())
            .and_then(|()| f.skip(8))
            .and_then(|()| f.bytes32())
            .and_then(|()| f.skip(16)),
        // Attachment: times, name, media type, data, crc.
        0x09 => f
            .skip(16)
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes64())
            .and_then(|()| f.skip(4)),
        // Attachment index: offset, length, times, size, name, media type.
        0x0A => f
            .skip(40)
            .and_then(|()| f.bytes32())
            .and_then(|()| f.bytes32()),
        // Metadata: name, map.
        0x0C => f.bytes32().and_then(|()| f.string_map()),
        // Metadata index: offset, length, name.
        0x0D => f.skip(16).and_then(|()| f.bytes32()),
        _ => Some(()),
    };
    fit.is_some()
}

/// The length of `bytes` up to its last whole record (the spec's framing:
/// an opcode byte, a u64 length, the body), after the 8-byte magic.
pub(crate) fn whole_prefix(bytes: &[u8]) -> u64 {
    let mut at = 8usize;
    while let Some(head) = bytes.get(at..at + 9) {
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        match usize::try_from(len)
            .ok()
            .and_then(|l| (at + 9).checked_add(l))
        {
            Some(end) if end <= bytes.len() => at = end,
            _ => break,
        }
    }
    at.min(bytes.len()) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_string_longer_than_its_record_is_refused_before_it_is_parsed() {
        // Metadata: name "ab", then a map whose one key claims 4 GiB.
        let mut body = Vec::new();
        body.extend_from_slice(&2u32.to_le_bytes());
        body.extend_from_slice(b"ab");
        body.extend_from_slice(&8u32.to_le_bytes());
        body.extend_from_slice(&u32::MAX.to_le_bytes());
        body.extend_from_slice(&0u32.to_le_bytes());
        assert!(!fields_fit(0x0C, &body));
        // The same map with a one-byte key and an empty value fits.
        let mut ok = Vec::new();
        ok.extend_from_slice(&2u32.to_le_bytes());
        ok.extend_from_slice(b"ab");
        ok.extend_from_slice(&9u32.to_le_bytes());
        ok.extend_from_slice(&1u32.to_le_bytes());
        ok.push(b'k');
        ok.extend_from_slice(&0u32.to_le_bytes());
        assert!(fields_fit(0x0C, &ok));
        assert!(matches!(
            mcap::parse_record(0x0C, &ok),
            Ok(Record::Metadata(m)) if m.name == "ab" && m.metadata["k"].is_empty()
        ));
    }

    #[test]
    fn a_cut_file_reads_to_its_last_whole_record_and_ends_in_an_error_or_none() {
        let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
        w.write_metadata(&mcap::records::Metadata {
            name: "m".into(),
            metadata: [("k".to_string(), "v".to_string())].into(),
        })
        .unwrap();
        w.finish().unwrap();
        let file = w.into_inner().into_inner();
        let whole: Vec<_> = Records::new(&file).collect();
        assert!(whole.iter().all(Result::is_ok));
        assert!(whole
            .iter()
            .any(|r| matches!(r, Ok(Record::Metadata(m)) if m.name == "m")));
        assert!(file.ends_with(MAGIC));
        assert_eq!(whole_prefix(&file), file.len() as u64 - 8);
        let cut = &file[..file.len() / 2];
        let read: Vec<_> = Records::new(cut).collect();
        assert!(read.len() < whole.len());
        assert!(whole_prefix(cut) <= cut.len() as u64);
    }
}
