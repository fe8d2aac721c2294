//! The file: header, JSON metadata, rows, trailer.
//!
//! | offset | bytes | what |
//! |---|---|---|
//! | 0 | 8 | magic `89 46 4A 52 0D 0A 1A 0A` (`\x89FJR\r\n\x1a\n`: binary, and shows a text-mode copy) |
//! | 8 | 4 | format version, u32 LE ([`VERSION`]) |
//! | 12 | 4 | row size, u32 LE ([`ROW_SIZE`]) |
//! | 16 | 4 | metadata length M, u32 LE |
//! | 20 | 4 | reserved, 0 |
//! | 24 | M | [`Meta`] as JSON, UTF-8, then zeros up to a multiple of 8 |
//! | H | N × 208 | the rows, seq `first_seq`, `first_seq + 1`, … with no gap ([`Row`]) |
//! | H + N × 208 | 40 | trailer: magic `FJR-END\n`, then u64 LE rows N, first seq, rows answered, rows lost ([`Trailer`]) |
//!
//! A file without its trailer, or whose trailer does not match its length,
//! is refused as truncated; one that does not start with the magic as
//! foreign; one of a newer version as newer. The seq range and the counts
//! are in the trailer, since a streaming writer knows them only at its end.

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use flexjoint_runtime::spool::{Le, LeRead};

use crate::row::{Row, ROW_SIZE};

pub const MAGIC: [u8; 8] = *b"\x89FJR\r\n\x1a\n";
pub const END_MAGIC: [u8; 8] = *b"FJR-END\n";
/// The format this build writes, and the newest it reads.
pub const VERSION: u32 = 1;
const FIXED_HEADER: usize = 24;
pub const TRAILER_SIZE: usize = 40;

/// Why a recording cannot be read or written; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{}: not a flexjoint recording (it starts with {found}, a recording with \\x89FJR\\r\\n\\x1a\\n)", path.display())]
    Foreign { path: PathBuf, found: String },
    #[error("{}: recording format version {found}, newer than this build reads (up to {VERSION}): use a newer bench", path.display())]
    Newer { path: PathBuf, found: u32 },
    #[error("{}: truncated recording: {detail} (its writer did not finish: killed, or out of disk)", path.display())]
    Truncated { path: PathBuf, detail: String },
    #[error("{}: corrupt recording: {detail}", path.display())]
    Corrupt { path: PathBuf, detail: String },
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: row seq {got} after {after}: rows follow on by one", path.display())]
    OutOfOrder { path: PathBuf, got: u64, after: u64 },
}

/// Who recorded what, when, with which build: the header's JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// `bench pair` or `logger-proc`.
    pub source: String,
    /// The writer's version (the workspace's).
    pub version: String,
    /// The commit it was built from, if the build could tell (`-dirty`: with changes).
    pub git_commit: Option<String>,
    /// The loop's service prefix.
    pub prefix: String,
    /// When recording started (wall clock), Unix ns and as UTC.
    pub started_unix_ns: u64,
    pub started_utc: String,
    /// CLOCK_MONOTONIC at `started_unix_ns`, read together with it: what
    /// puts the rows' monotonic stamps on the wall clock (exports' log
    /// times). None in recordings from before it was kept.
    #[serde(default)]
    pub started_monotonic_ns: Option<u64>,
    /// The loop's rate (Hz).
    pub rate_hz: f64,
    /// The scenario the controller ran (`bench config` TOML): what replay
    /// rebuilds it from; none if the recorder was not told.
    pub scenario_toml: Option<String>,
    /// The whole loop (`spec.toml`), when the recorder had it.
    pub spec_toml: Option<String>,
    /// What the recorder knew at the start that a reader should know.
    #[serde(default)]
    pub notes: Vec<String>,
}

impl Meta {
    /// This build, now.
    pub fn new(source: &str, prefix: &str, rate_hz: f64) -> Self {
        let (now, mono) = wall_and_monotonic();
        Self {
            source: source.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: option_env!("FLEXJOINT_GIT_COMMIT").map(String::from),
            prefix: prefix.to_string(),
            started_unix_ns: now.as_nanos() as u64,
            started_utc: utc(now.as_secs()),
            started_monotonic_ns: Some(mono),
            rate_hz,
            scenario_toml: None,
            spec_toml: None,
            notes: Vec::new(),
        }
    }
}

/// The wall clock and CLOCK_MONOTONIC at one instant: the monotonic
/// reading is the middle of two taken around the wall clock's, so the
/// pair is off by at most half their gap (tens of ns).
fn wall_and_monotonic() -> (std::time::Duration, u64) {
    let before = flexjoint_rt::time::now_ns();
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let after = flexjoint_rt::time::now_ns();
    (wall, before + (after - before) / 2)
}

/// `2026-12-14T09:30:00Z` from Unix seconds (days to civil date: H. Hinnant's algorithm).
pub fn utc(secs: u64) -> String {
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The counts at the end of a recording.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Trailer {
    pub rows: u64,
    pub first_seq: u64,
    /// Rows the controller answered live.
    pub answered: u64,
    /// Rows marked lost.
    pub lost: u64,
}

impl Trailer {
    /// The last seq, if there is a row.
    pub fn last_seq(&self) -> Option<u64> {
        (self.rows > 0).then(|| self.first_seq + self.rows - 1)
    }

    fn encode(&self) -> [u8; TRAILER_SIZE] {
        let mut b = [0u8; TRAILER_SIZE];
        let mut le = Le::new(&mut b);
        le.bytes(&END_MAGIC);
        le.u64s(&[self.rows, self.first_seq, self.answered, self.lost]);
        b
    }
}

/// Streams rows into a new recording.
pub struct Writer {
    out: BufWriter<File>,
    path: PathBuf,
    trailer: Trailer,
}

impl Writer {
    /// Creates `path` and writes the header.
    pub fn create(path: &Path, meta: &Meta) -> Result<Self, RecordingError> {
        let file = File::create(path).map_err(|source| RecordingError::Write {
            path: path.to_path_buf(),
            source,
        })?;
        Self::on_file(file, path, meta)
    }

    /// Writes the header into `file`, created earlier (to refuse a path
    /// that cannot be written before anything starts).
    pub fn on_file(file: File, path: &Path, meta: &Meta) -> Result<Self, RecordingError> {
        let json = serde_json::to_vec(meta).expect("Meta serialises");
        let mut fixed = [0u8; FIXED_HEADER];
        let mut le = Le::new(&mut fixed);
        le.bytes(&MAGIC);
        le.u32s(&[VERSION, ROW_SIZE as u32, json.len() as u32, 0]);
        let mut head = Vec::with_capacity(FIXED_HEADER + json.len() + 8);
        head.extend_from_slice(&fixed);
        head.extend_from_slice(&json);
        head.resize(head.len().next_multiple_of(8), 0);
        let mut w = Self {
            out: BufWriter::with_capacity(1 << 20, file),
            path: path.to_path_buf(),
            trailer: Trailer::default(),
        };
        w.write(&head)?;
        Ok(w)
    }

    fn write(&mut self, bytes: &[u8]) -> Result<(), RecordingError> {
        self.out
            .write_all(bytes)
            .map_err(|source| RecordingError::Write {
                path: self.path.clone(),
                source,
            })
    }

    /// Appends a row; its seq must follow the previous one's.
    pub fn push(&mut self, row: &Row) -> Result<(), RecordingError> {
        let t = &mut self.trailer;
        if t.rows == 0 {
            t.first_seq = row.seq;
        } else if row.seq != t.first_seq + t.rows {
            return Err(RecordingError::OutOfOrder {
                path: self.path.clone(),
                got: row.seq,
                after: t.first_seq + t.rows - 1,
            });
        }
        t.rows += 1;
        t.answered += u64::from(row.answered());
        t.lost += u64::from(row.lost());
        self.write(&row.encode())
    }

    /// Rows so far.
    pub fn trailer(&self) -> Trailer {
        self.trailer
    }

    /// Writes the trailer and flushes: only now is the file whole.
    pub fn finish(mut self) -> Result<Trailer, RecordingError> {
        let t = self.trailer;
        self.write(&t.encode())?;
        self.out.flush().map_err(|source| RecordingError::Write {
            path: self.path.clone(),
            source,
        })?;
        Ok(t)
    }
}

/// An opened recording, checked whole: header, metadata, length, trailer.
#[derive(Debug)]
pub struct Recording {
    pub path: PathBuf,
    pub meta: Meta,
    pub trailer: Trailer,
    /// Where the rows start.
    rows_at: u64,
    pub file_bytes: u64,
}

impl Recording {
    pub fn open(path: &Path) -> Result<Self, RecordingError> {
        let p = path.to_path_buf();
        let read = |source| RecordingError::Read {
            path: p.clone(),
            source,
        };
        let mut file = File::open(path).map_err(read)?;
        let len = file.metadata().map_err(read)?.len();
        let mut fixed = [0u8; FIXED_HEADER];
        let n = read_up_to(&mut file, &mut fixed).map_err(read)?;
        if n < 8 || fixed[..8] != MAGIC {
            return Err(RecordingError::Foreign {
                path: p,
                found: printable(&fixed[..n.min(8)]),
            });
        }
        let truncated = |detail: String| RecordingError::Truncated {
            path: p.clone(),
            detail,
        };
        let corrupt = |detail: String| RecordingError::Corrupt {
            path: p.clone(),
            detail,
        };
        if n < FIXED_HEADER {
            return Err(truncated(format!("{len} bytes, less than a header")));
        }
        let word = |i: usize| u32::from_le_bytes(fixed[8 + 4 * i..12 + 4 * i].try_into().unwrap());
        let (version, row_size, meta_len) = (word(0), word(1), word(2) as u64);
        if version > VERSION {
            return Err(RecordingError::Newer {
                path: p,
                found: version,
            });
        }
        if version == 0 || row_size as usize != ROW_SIZE {
            return Err(corrupt(format!(
                "version {version} with rows of {row_size} bytes (version 1 has {ROW_SIZE})"
            )));
        }
        let rows_at = (FIXED_HEADER as u64 + meta_len).next_multiple_of(8);
        if rows_at > len {
            return Err(truncated(format!(
                "the header announces {meta_len} bytes of metadata, the file has {len} bytes in all"
            )));
        }
        let mut json = vec![0u8; meta_len as usize];
        file.read_exact(&mut json).map_err(read)?;
        let meta: Meta = serde_json::from_slice(&json)
            .map_err(|e| corrupt(format!("metadata is no valid JSON: {e}")))?;
        let trailer = read_trailer(&mut file, len, rows_at).map_err(read)?;
        let trailer = trailer.ok_or_else(|| {
            truncated(format!(
                "no trailer after {} whole rows",
                (len - rows_at) / ROW_SIZE as u64
            ))
        })?;
        Ok(Self {
            path: p,
            meta,
            trailer,
            rows_at,
            file_bytes: len,
        })
    }

    /// The rows in seq order, streamed from the file.
    pub fn rows(&self) -> Result<Rows, RecordingError> {
        let read = |source| RecordingError::Read {
            path: self.path.clone(),
            source,
        };
        let mut file = File::open(&self.path).map_err(read)?;
        file.seek(SeekFrom::Start(self.rows_at)).map_err(read)?;
        Ok(Rows {
            file: BufReader::with_capacity(1 << 20, file),
            path: self.path.clone(),
            left: self.trailer.rows,
            next_seq: self.trailer.first_seq,
        })
    }
}

/// Reads until `buf` is full or the file ends; how many bytes came.
fn read_up_to(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// The first bytes as a person can read them: `"PK\x03\x04"`.
fn printable(bytes: &[u8]) -> String {
    if bytes.is_empty() {
        return "nothing (an empty file)".into();
    }
    format!("\"{}\"", bytes.escape_ascii())
}

fn read_trailer(file: &mut File, len: u64, rows_at: u64) -> std::io::Result<Option<Trailer>> {
    let body = len - rows_at;
    if body < TRAILER_SIZE as u64 || !(body - TRAILER_SIZE as u64).is_multiple_of(ROW_SIZE as u64) {
        return Ok(None);
    }
    let mut b = [0u8; TRAILER_SIZE];
    file.seek(SeekFrom::Start(len - TRAILER_SIZE as u64))?;
    file.read_exact(&mut b)?;
    let mut r = LeRead::new(&b[END_MAGIC.len()..]);
    let t = Trailer {
        rows: r.u64(),
        first_seq: r.u64(),
        answered: r.u64(),
        lost: r.u64(),
    };
    let whole = b[..8] == END_MAGIC && t.rows == (body - TRAILER_SIZE as u64) / ROW_SIZE as u64;
    Ok(whole.then_some(t))
}

/// The rows of a [`Recording`], checked to follow on by one.
pub struct Rows {
    file: BufReader<File>,
    path: PathBuf,
    left: u64,
    next_seq: u64,
}

impl Iterator for Rows {
    type Item = Result<Row, RecordingError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let mut b = [0u8; ROW_SIZE];
        if let Err(source) = self.file.read_exact(&mut b) {
            self.left = 0;
            return Some(Err(RecordingError::Read {
                path: self.path.clone(),
                source,
            }));
        }
        let row = Row::decode(&b);
        if row.seq != self.next_seq {
            self.left = 0;
            return Some(Err(RecordingError::Corrupt {
                path: self.path.clone(),
                detail: format!("row seq {} where {} belongs", row.seq, self.next_seq),
            }));
        }
        self.next_seq += 1;
        Some(Ok(row))
    }
}
