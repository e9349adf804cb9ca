//! Reading a file the user names, whatever it turns out to be: only a
//! regular file is read (a device such as `/dev/zero` has no end and no
//! size, a FIFO would block the open), and never more than a stated
//! number of bytes, so no input can make the program allocate without a
//! bound or wait for ever.

use std::fs::File;
use std::io::Read;
use std::path::Path;

/// Why a file was not read.
#[derive(Debug, thiserror::Error)]
pub enum BoundedReadError {
    /// It could not be opened or read.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    /// A device, FIFO, socket or folder.
    #[error("not a regular file ({0}); expected a file")]
    NotRegular(&'static str),
    /// Longer than the limit.
    #[error("over {0} bytes: at most {0} are read")]
    TooLong(u64),
}

/// Opens `path` for reading if it is a regular file, without blocking on a
/// FIFO and without reading a byte of anything else.
pub fn open_regular(path: &Path) -> Result<File, BoundedReadError> {
    use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC | libc::O_NOCTTY)
        .open(path)?;
    let t = f.metadata()?.file_type();
    let kind = if t.is_file() {
        return Ok(f);
    } else if t.is_dir() {
        "a folder"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    };
    Err(BoundedReadError::NotRegular(kind))
}

/// Reads the regular file at `path`, at most `limit` bytes of it, in
/// bounded pieces (a file that grows while it is read is still cut off).
pub fn read_bounded(path: &Path, limit: u64) -> Result<Vec<u8>, BoundedReadError> {
    let f = open_regular(path)?;
    let hint = f.metadata().map(|m| m.len()).unwrap_or(0);
    if hint > limit {
        return Err(BoundedReadError::TooLong(limit));
    }
    let mut out = Vec::with_capacity(hint as usize);
    f.take(limit + 1).read_to_end(&mut out)?;
    if out.len() as u64 > limit {
        return Err(BoundedReadError::TooLong(limit));
    }
    Ok(out)
}

/// [`read_bounded`] as UTF-8 text.
pub fn read_text_bounded(path: &Path, limit: u64) -> Result<String, BoundedReadError> {
    let bytes = read_bounded(path, limit)?;
    String::from_utf8(bytes)
        .map_err(|e| BoundedReadError::Io(std::io::Error::new(std::io::ErrorKind::InvalidData, e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_is_refused_before_a_byte_is_read() {
        for dev in ["/dev/zero", "/dev/urandom", "/dev/null"] {
            let e = read_bounded(Path::new(dev), 1 << 20).unwrap_err();
            assert!(
                matches!(e, BoundedReadError::NotRegular("a character device")),
                "{dev}: {e}"
            );
        }
        assert!(matches!(
            read_bounded(Path::new("/"), 10),
            Err(BoundedReadError::NotRegular("a folder"))
        ));
    }

    #[test]
    fn a_file_over_the_limit_is_refused_and_one_at_it_is_read() {
        let p = std::env::temp_dir().join(format!("vservo-bounded-{}", std::process::id()));
        std::fs::write(&p, [7u8; 100]).unwrap();
        assert!(matches!(
            read_bounded(&p, 99),
            Err(BoundedReadError::TooLong(99))
        ));
        assert_eq!(read_bounded(&p, 100).unwrap().len(), 100);
        let _ = std::fs::remove_file(&p);
    }
}
