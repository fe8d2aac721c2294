//! One file written whole: created, buffered, flushed.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Creates `path` and writes `body` into it through a buffer. The error
/// says whether the file could not be created (nothing was touched) or a
/// write failed after it was (a partial file is left).
pub(crate) fn write_file(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), (bool, std::io::Error)> {
    let mut f = BufWriter::new(File::create(path).map_err(|e| (false, e))?);
    body(&mut f).and_then(|_| f.flush()).map_err(|e| (true, e))
}
