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

/// The lock of `instance`. A run shared with a group (`--ipc-group`) has
/// services of its own, under the group's iceoryx2 folder, so its
/// instances are locked there, where every member of the group can.
fn lock_path(instance: &str) -> PathBuf {
    let dir = match vservo_ipc::access::shared_group() {
        Some(g) => vservo_ipc::access::group_root(g),
        None => std::env::temp_dir(),
    };
    dir.join("vservo-instances")
        .join(format!("{instance}.lock"))
}

/// In a shared run, what this process creates for the lock is the group's
/// to open as well.
fn share(path: &std::path::Path, mode: u32) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    if vservo_ipc::access::shared_group().is_some()
        && std::fs::metadata(path).is_ok_and(|m| m.uid() == nix::unistd::geteuid().as_raw())
    {
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode));
    }
}

/// Claims `instance` for this process, or says who holds it.
pub fn claim(instance: &str) -> Result<InstanceLock> {
    let path = lock_path(instance);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        share(dir, 0o2770);
    }
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    share(&path, 0o660);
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
