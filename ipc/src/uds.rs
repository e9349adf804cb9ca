//! The Unix-domain-socket transport, the way such a loop is written by hand:
//! every subscriber listens on a stream socket in the service's folder, every
//! publisher connects to the sockets it finds there and writes each sample
//! whole (a 307 KB frame is 307 KB written and read, per reader). Samples are
//! fixed-size records, so the stream needs no framing. It sits behind the
//! same [`crate::Outbox`] / [`crate::Inbox`] interface as iceoryx2 (through
//! [`crate::copied`]), so the stage code is the same for every transport.

use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, ppoll};
use nix::sys::time::TimeSpec;
use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};

use crate::copied::{CopyIn, CopyOut};

static SEQ: AtomicU64 = AtomicU64::new(0);

/// The folder of a service's subscriber sockets, in this account's own
/// folder (`/tmp` is anyone's).
fn service_dir(name: &str) -> Result<PathBuf> {
    Ok(uds_root()?.join(name.replace('/', "_")))
}

fn uds_root() -> Result<PathBuf> {
    let root = crate::access::private_dir()?.join("uds");
    crate::access::make_own_dir(&root)?;
    Ok(root)
}

/// Removes the socket folders of services whose names start with `prefix`.
pub fn remove_folders(prefix: &str) {
    let Ok(root) = uds_root() else {
        return;
    };
    let p = prefix.replace('/', "_");
    if let Ok(rd) = std::fs::read_dir(&root) {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().starts_with(&p) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

/// The publishing side.
pub struct UdsOut {
    dir: PathBuf,
    conns: Vec<(PathBuf, UnixStream)>,
    last_scan: Option<Instant>,
}

impl UdsOut {
    /// Opens the service folder.
    pub fn open(name: &str) -> Result<Self> {
        let dir = service_dir(name)?;
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        Ok(Self {
            dir,
            conns: Vec::new(),
            last_scan: None,
        })
    }

    /// Connects to subscribers that appeared since the last look (at most
    /// every 50 ms: a directory scan is a handful of system calls).
    fn scan(&mut self, force: bool) {
        if !force
            && self
                .last_scan
                .is_some_and(|t| t.elapsed() < Duration::from_millis(50))
        {
            return;
        }
        self.last_scan = Some(Instant::now());
        let Ok(rd) = std::fs::read_dir(&self.dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if self.conns.iter().any(|(q, _)| *q == p) {
                continue;
            }
            if let Ok(s) = UnixStream::connect(&p) {
                self.conns.push((p, s));
            }
        }
    }
}

impl CopyOut for UdsOut {
    /// Writes one sample made of `parts` (a frame's header, then its
    /// pixels) whole to every subscriber; a subscriber that went away is
    /// dropped.
    fn send_parts(&mut self, parts: &[&[u8]]) -> Result<()> {
        self.scan(self.conns.is_empty());
        self.conns
            .retain_mut(|(_, s)| parts.iter().all(|p| s.write_all(p).is_ok()));
        Ok(())
    }
}

/// The subscribing side.
pub struct UdsIn {
    path: PathBuf,
    listener: UnixListener,
    conns: Vec<Conn>,
    size: usize,
    /// The last sample taken, 8-byte aligned, for borrowing large samples.
    current: Vec<u64>,
}

struct Conn {
    s: UnixStream,
    buf: Vec<u8>,
    fill: usize,
}

impl UdsIn {
    /// Creates this subscriber's socket in the service folder.
    pub fn open(name: &str, size: usize) -> Result<Self> {
        let dir = service_dir(name)?;
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(format!(
            "sub-{}-{}.sock",
            std::process::id(),
            SEQ.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_file(&path);
        let listener =
            UnixListener::bind(&path).with_context(|| format!("binding {}", path.display()))?;
        listener.set_nonblocking(true)?;
        Ok(Self {
            path,
            listener,
            conns: Vec::new(),
            size,
            current: vec![0; size.div_ceil(8)],
        })
    }

    fn accept(&mut self) {
        while let Ok((s, _)) = self.listener.accept() {
            let _ = s.set_nonblocking(true);
            self.conns.push(Conn {
                s,
                buf: vec![0; self.size * 4],
                fill: 0,
            });
        }
    }

    /// Reads what is available without blocking.
    fn pump(&mut self) {
        self.accept();
        for c in &mut self.conns {
            while c.fill < c.buf.len() {
                match c.s.read(&mut c.buf[c.fill..]) {
                    Ok(0) => break,
                    Ok(n) => c.fill += n,
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(_) => break,
                }
            }
        }
    }
}

impl CopyIn for UdsIn {
    /// True when a whole sample is buffered.
    fn has_sample(&mut self) -> bool {
        if self.conns.iter().any(|c| c.fill >= self.size) {
            return true;
        }
        self.pump();
        self.conns.iter().any(|c| c.fill >= self.size)
    }

    /// Moves the oldest whole sample of any connection into `current`.
    fn take_into_current(&mut self) -> bool {
        if !self.has_sample() {
            return false;
        }
        let size = self.size;
        let Some(c) = self.conns.iter_mut().find(|c| c.fill >= size) else {
            return false;
        };
        bytemuck::cast_slice_mut::<u64, u8>(&mut self.current)[..size]
            .copy_from_slice(&c.buf[..size]);
        c.buf.copy_within(size..c.fill, 0);
        c.fill -= size;
        true
    }

    /// The bytes of the sample last moved by
    /// [`CopyIn::take_into_current`], 8-byte aligned.
    fn current_bytes(&self) -> &[u8] {
        &bytemuck::cast_slice::<u64, u8>(&self.current)[..self.size]
    }

    /// Blocks until a connection or the listener is readable, or `timeout`.
    fn wait(&mut self, timeout: Duration) -> Result<bool> {
        if self.has_sample() {
            return Ok(true);
        }
        use std::os::fd::AsFd;
        // A fixed array, no allocation per wait: slot 0 the listener, then
        // up to 15 connections.
        let n = 1 + self.conns.len().min(15);
        let mut fds: [PollFd<'_>; 16] = std::array::from_fn(|i| match i {
            0 => PollFd::new(self.listener.as_fd(), PollFlags::POLLIN),
            i if i < n => PollFd::new(self.conns[i - 1].s.as_fd(), PollFlags::POLLIN),
            _ => PollFd::new(self.listener.as_fd(), PollFlags::empty()),
        });
        match ppoll(&mut fds[..n], Some(TimeSpec::from_duration(timeout)), None) {
            Ok(_) => {}
            Err(Errno::EINTR) => return Ok(false),
            Err(e) => return Err(anyhow!("polling {}: {e}", self.path.display())),
        }
        Ok(self.has_sample())
    }
}

impl Drop for UdsIn {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
