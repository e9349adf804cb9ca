//! An instance is owned: the run that launches it holds an exclusive lock
//! on `instances/<instance>.lock` in this account's own folder
//! ([`vservo_ipc::access::private_dir`]) for as long as it runs, so a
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
    path: PathBuf,
}

impl Drop for InstanceLock {
    fn drop(&mut self) {
        // Removed while still held: a run claiming the instance now opens
        // a new file (see [`claim`]), so nothing is left behind.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The folder of the instance locks. A run shared with a group
/// (`--ipc-group`) has services of its own, under the group's iceoryx2
/// folder, so its instances are locked there, where every member of the
/// group can; any other run's in this account's own folder.
fn lock_dir() -> Result<PathBuf> {
    Ok(match vservo_ipc::access::shared_group() {
        Some(g) => vservo_ipc::access::group_root(g).join("vservo-instances"),
        None => vservo_ipc::access::private_dir()?.join("instances"),
    })
}

/// In a shared run, what this process creates for the lock is the group's
/// to open as well.
fn share(path: &std::path::Path, mode: u32) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    if vservo_ipc::access::shared_group().is_some()
        && std::fs::symlink_metadata(path).is_ok_and(|m| m.uid() == nix::unistd::geteuid().as_raw())
    {
        let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode));
    }
}

/// Opens (or makes) the lock file without following a link: a link there
/// could point the pid this run writes at any file.
fn open_lock(path: &std::path::Path) -> Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(|e| {
            if e.raw_os_error() == Some(libc::ELOOP) {
                vservo_ipc::access::UntrustedPath(format!(
                    "{} is a link: refused, expected the instance's lock file",
                    path.display()
                ))
                .into()
            } else {
                anyhow::Error::new(e).context(format!("opening {}", path.display()))
            }
        })
}

/// Claims `instance` for this process, or says who holds it.
pub fn claim(instance: &str) -> Result<InstanceLock> {
    let dir = lock_dir()?;
    if vservo_ipc::access::shared_group().is_some() {
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        share(&dir, 0o2770);
        if std::fs::symlink_metadata(&dir).is_ok_and(|m| !m.is_dir()) {
            return Err(vservo_ipc::access::UntrustedPath(format!(
                "{} is not a folder: refused",
                dir.display()
            ))
            .into());
        }
    } else {
        vservo_ipc::access::make_own_dir(&dir)?;
    }
    let path = dir.join(format!("{instance}.lock"));
    // `nodes --clean` removes a lock nobody holds; one removed between
    // this open and this lock is locked in vain, so it is opened again.
    let mut tries = 0;
    let locked = loop {
        let file = open_lock(&path)?;
        share(&path, 0o660);
        let locked = Flock::lock(file, FlockArg::LockExclusiveNonblock);
        let current = |f: &File| {
            use std::os::unix::fs::MetadataExt;
            let held = f.metadata().map(|m| m.ino()).ok();
            held.is_some() && std::fs::symlink_metadata(&path).map(|m| m.ino()).ok() == held
        };
        tries += 1;
        match &locked {
            Ok(l) if !current(l) && tries < 3 => continue,
            _ => break locked,
        }
    };
    match locked {
        Ok(mut lock) => {
            lock.set_len(0)?;
            lock.rewind()?;
            write!(lock, "{}", std::process::id())?;
            lock.flush()?;
            Ok(InstanceLock { _lock: lock, path })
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

/// Removes the lock files in this account's folder that no run holds
/// (what killed runs leave); returns how many.
pub fn remove_stale_locks() -> usize {
    let Ok(dir) = vservo_ipc::access::private_dir().map(|d| d.join("instances")) else {
        return 0;
    };
    let Ok(rd) = std::fs::read_dir(&dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in rd.flatten() {
        let path = e.path();
        if path.extension().is_none_or(|x| x != "lock") {
            continue;
        }
        let Ok(file) = open_lock(&path) else {
            continue;
        };
        // Removed while held, so no run can be claiming it right now.
        if let Ok(held) = Flock::lock(file, FlockArg::LockExclusiveNonblock)
            && std::fs::remove_file(&path).is_ok()
        {
            removed += 1;
            drop(held);
        }
    }
    removed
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
