//! An instance is owned: the run that launches it holds an exclusive lock
//! on `$TMPDIR/vservo-instances/<instance>.lock` for as long as it runs, so a
//! second run on a live instance is refused before it opens a single
//! service (opening them would disturb the first run). The kernel drops the
//! lock when its owner dies, so a dead owner's instance is reclaimed by the
//! next run.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::PathBuf;

use anyhow::{Context, Result};
use nix::fcntl::{Flock, FlockArg};

/// A live instance refused (exit code 2: the input names an instance that
/// is taken).
#[derive(Debug, thiserror::Error)]
#[error("instance {instance} is in use by pid {pid}; pick another --instance")]
pub struct InstanceInUse {
    /// The instance.
    pub instance: String,
    /// Its owner, as it wrote itself into the lock file (0: unknown).
    pub pid: u32,
}

/// The held claim on an instance; dropping it releases the instance.
pub struct InstanceLock {
    _lock: Flock<File>,
}

fn lock_path(instance: &str) -> PathBuf {
    std::env::temp_dir()
        .join("vservo-instances")
        .join(format!("{instance}.lock"))
}

/// Claims `instance` for this process, or says who holds it.
pub fn claim(instance: &str) -> Result<InstanceLock> {
    let path = lock_path(instance);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
        Ok(mut lock) => {
            lock.set_len(0)?;
            lock.rewind()?;
            write!(lock, "{}", std::process::id())?;
            lock.flush()?;
            Ok(InstanceLock { _lock: lock })
        }
        Err((mut file, nix::errno::Errno::EWOULDBLOCK)) => {
            let mut s = String::new();
            let _ = file.read_to_string(&mut s);
            let pid = s.trim().parse().unwrap_or(0);
            tracing::error!(
                target: "vservo::supervisor",
                event = "instance_refused",
                instance,
                owner_pid = pid,
                "supervisor event"
            );
            Err(InstanceInUse {
                instance: instance.to_string(),
                pid,
            }
            .into())
        }
        Err((_, e)) => Err(anyhow::anyhow!("locking {}: {e}", path.display())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_instance_is_refused_naming_its_owner_and_reclaimed_once_released() {
        let name = format!("unit{}claim", std::process::id());
        let first = claim(&name).unwrap();
        let e = claim(&name).err().expect("second claim refused");
        let busy = e.downcast_ref::<InstanceInUse>().expect("typed");
        assert_eq!(busy.pid, std::process::id());
        assert!(
            e.to_string()
                .contains(&format!("instance {name} is in use by pid"))
        );
        drop(first);
        let _again = claim(&name).expect("released instance is reclaimed");
    }
}
