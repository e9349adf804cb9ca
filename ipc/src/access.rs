//! Who may open a run's shared memory, files and sockets. By default
//! iceoryx2 makes all of them owner-only, so every process of a run must
//! be the same user. `--ipc-group G` opens them to group G as well (never
//! to others), for a stage that runs under an account of its own, such as
//! a camera driver.
//!
//! iceoryx2 0.10 has no such setting, so the workspace builds iceoryx2's
//! POSIX layer with one addition (`vendor/iceoryx2-bb-posix`): while a
//! group is shared, every mode it passes to the OS gives the group the
//! owner's bits, and every file or segment it creates is handed to the
//! group. The sockets and node files live under a root folder of the
//! group's own, and the segments in a folder of the group's own in
//! `/dev/shm`; both are set-group-ID, so that what is created there belongs
//! to the group too.

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::PathBuf;
use std::sync::OnceLock;

use iceoryx2::prelude::{Config, Path as IoxPath, SemanticString};
use nix::unistd::{Gid, Group, chown, getegid, geteuid, getgroups};

/// The group and iceoryx2 configuration of this process, once chosen.
static SHARED: OnceLock<(u32, Config)> = OnceLock::new();

/// This account's own folder and iceoryx2 configuration, once checked.
static PRIVATE: OnceLock<Result<(PathBuf, Config), UntrustedPath>> = OnceLock::new();

/// A path this process refuses to use: someone else's, a link, or open to
/// others where only this account may write (exit code 2, naming it).
#[derive(Debug, Clone, thiserror::Error)]
#[error("{0}")]
pub struct UntrustedPath(pub String);

/// This account's folder for everything a run makes outside shared
/// memory: `$TMPDIR/vservo-<uid>/` (`/tmp` unless `TMPDIR` says otherwise),
/// mode 0700. It holds the instance locks, the run folders, iceoryx2's
/// node and service files and event sockets, and the Unix-socket
/// transport's sockets. `/tmp` is anyone's, so a folder of that name that
/// is not this account's own, a link, or one that others may write is
/// refused, never used.
pub fn private_dir() -> Result<&'static std::path::Path, UntrustedPath> {
    match private() {
        Ok((d, _)) => Ok(d.as_path()),
        Err(e) => Err(e.clone()),
    }
}

/// The iceoryx2 prefix of this account's segments in `/dev/shm`: the
/// account is in the name, so another account's default segments (or
/// its runs) never meet this one's.
pub fn shm_prefix() -> String {
    format!("iox2u{}_", geteuid().as_raw())
}

fn private() -> &'static Result<(PathBuf, Config), UntrustedPath> {
    PRIVATE.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("vservo-{}", geteuid().as_raw()));
        make_own_dir(&dir)?;
        let root = dir.join("iceoryx2");
        make_own_dir(&root)?;
        let mut config = Config::default();
        let mut text = root.to_string_lossy().into_owned();
        text.push('/');
        let path = IoxPath::new(text.as_bytes())
            .map_err(|e| UntrustedPath(format!("iceoryx2 root folder {text}: {e:?}")))?;
        config.global.set_root_path(&path);
        let prefix = shm_prefix();
        config.global.prefix = iceoryx2::prelude::FileName::new(prefix.as_bytes())
            .map_err(|e| UntrustedPath(format!("iceoryx2 prefix {prefix}: {e:?}")))?;
        Ok((dir, config))
    })
}

/// Makes `dir` (mode 0700) if it is missing, then checks what is there
/// without following a link: a folder of this account's, which no one
/// else may write.
pub fn make_own_dir(dir: &std::path::Path) -> Result<(), UntrustedPath> {
    use std::os::unix::fs::DirBuilderExt;
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => {
            return Err(UntrustedPath(format!("creating {}: {e}", dir.display())));
        }
    }
    check_own_dir(dir)
}

/// Checks, without following a link, that `dir` is a folder of this
/// account's that no one else may write.
pub fn check_own_dir(dir: &std::path::Path) -> Result<(), UntrustedPath> {
    let md = std::fs::symlink_metadata(dir)
        .map_err(|e| UntrustedPath(format!("reading {}: {e}", dir.display())))?;
    let me = geteuid().as_raw();
    let what = if md.file_type().is_symlink() {
        "a link"
    } else if !md.is_dir() {
        "not a folder"
    } else if md.uid() != me {
        "another account's"
    } else if md.mode() & 0o022 != 0 {
        "writable by others"
    } else {
        return Ok(());
    };
    Err(UntrustedPath(format!(
        "{} is {what} (owner uid {}, mode {:o}): refused, expected a folder of uid {me} that only it may write; remove it if it is not yours",
        dir.display(),
        md.uid(),
        md.mode() & 0o7777
    )))
}

/// The iceoryx2 root folder of a run shared with group `gid`.
pub fn group_root(gid: u32) -> PathBuf {
    PathBuf::from(format!("/tmp/iceoryx2.gid{gid}"))
}

/// The folder of the shared-memory segments of a run shared with group
/// `gid`: `/dev/shm` is sticky, so only a segment's owner could remove it
/// there, and the last process to leave a segment, which removes it, is
/// often another user.
pub fn group_shm_dir(gid: u32) -> PathBuf {
    use std::os::unix::ffi::OsStringExt;
    let c = iceoryx2_bb_posix::permission::group_shm_dir(gid);
    PathBuf::from(std::ffi::OsString::from_vec(c.into_bytes()))
}

/// Resolves `spec` (a group name or a numeric gid) and checks that this
/// process may hand files to it; the message names the flag otherwise.
pub fn resolve_group(spec: &str) -> Result<u32, String> {
    let gid = match spec.parse::<u32>() {
        Ok(g) => g,
        Err(_) => match Group::from_name(spec) {
            Ok(Some(g)) => g.gid.as_raw(),
            Ok(None) => {
                return Err(format!(
                    "--ipc-group: no group named `{spec}` (expected a group name or a numeric gid)"
                ));
            }
            Err(e) => return Err(format!("--ipc-group {spec}: looking the group up: {e}")),
        },
    };
    if gid == u32::MAX {
        return Err(format!(
            "--ipc-group {spec}: gid {gid} is (gid_t) -1, which the OS reads as \"leave the group as it is\" (expected a real group)"
        ));
    }
    let member = geteuid().is_root()
        || getegid().as_raw() == gid
        || getgroups().is_ok_and(|gs| gs.contains(&Gid::from_raw(gid)));
    if !member {
        return Err(format!(
            "--ipc-group {spec}: this process (uid {}) is not a member of group {gid}",
            geteuid()
        ));
    }
    Ok(gid)
}

/// Opens everything this process creates over iceoryx2 from now on to
/// group `spec` (see the module's text). Call it before the first node;
/// the message names the flag or the folder that is in the way.
pub fn share_with_group(spec: &str) -> Result<u32, String> {
    let gid = resolve_group(spec)?;
    let root = group_root(gid);
    let mut config = Config::default();
    let mut text = root.to_string_lossy().into_owned();
    text.push('/');
    let path = IoxPath::new(text.as_bytes())
        .map_err(|e| format!("--ipc-group: root folder {text}: {e:?}"))?;
    config.global.set_root_path(&path);
    // iceoryx2's own folders in the root are made with it, so that nobody
    // meets them before they are the group's.
    let inner = [
        &config.global.node.directory,
        &config.global.service.directory,
    ]
    .map(|d| String::from_utf8_lossy(d.as_bytes()).into_owned());
    prepare_dir(&root, gid, &inner)?;
    prepare_dir(&group_shm_dir(gid), gid, &[])?;
    iceoryx2_bb_posix::permission::share_with_group(gid);
    let _ = SHARED.set((gid, config));
    Ok(gid)
}

/// The group set by [`share_with_group`], if any.
pub fn shared_group() -> Option<u32> {
    SHARED.get().map(|(g, _)| *g)
}

/// The iceoryx2 configuration every node of this process uses: the
/// group's ([`share_with_group`]), or else this account's own, rooted in
/// [`private_dir`] with the prefix [`shm_prefix`].
pub fn config() -> Result<&'static Config, UntrustedPath> {
    match SHARED.get() {
        Some((_, c)) => Ok(c),
        None => match private() {
            Ok((_, c)) => Ok(c),
            Err(e) => Err(e.clone()),
        },
    }
}

/// Creates one of the group's folders (rwx for owner and group,
/// set-group-ID so that what is made in it is the group's), or checks the
/// one there. A new folder is made ready under a name of its own and then
/// moved into place, so that a process starting at the same time never
/// sees it half made.
fn prepare_dir(dir: &std::path::Path, gid: u32, inner: &[String]) -> Result<(), String> {
    use nix::fcntl::{AT_FDCWD, RenameFlags, renameat2};
    let err = |what: &str, e: &dyn std::fmt::Display| {
        format!("--ipc-group: {what} {}: {e}", dir.display())
    };
    if !dir.exists() {
        let mut tmp = dir.as_os_str().to_owned();
        tmp.push(format!(".new{}", std::process::id()));
        let tmp = PathBuf::from(tmp);
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir(&tmp).map_err(|e| err("creating", &e))?;
        let share = |p: &std::path::Path| {
            chown(p, None, Some(Gid::from_raw(gid)))
                .map_err(|e| err("handing to the group", &e))
                .and_then(|()| {
                    std::fs::set_permissions(p, std::fs::Permissions::from_mode(MODE))
                        .map_err(|e| err("setting the mode of", &e))
                })
        };
        let made = inner
            .iter()
            .try_for_each(|d| {
                let p = tmp.join(d);
                std::fs::create_dir(&p).map_err(|e| err("creating", &e))?;
                share(&p)
            })
            .and_then(|()| share(&tmp))
            .and_then(|()| {
                match renameat2(AT_FDCWD, &tmp, AT_FDCWD, dir, RenameFlags::RENAME_NOREPLACE) {
                    Ok(()) | Err(nix::errno::Errno::EEXIST) => Ok(()),
                    Err(e) => Err(err("moving into place", &e)),
                }
            });
        // Left only when it was not moved into place.
        let _ = std::fs::remove_dir_all(&tmp);
        made?;
    }
    // Not followed: in a world-writable /tmp, a link could point the run's
    // files anywhere.
    let md = std::fs::symlink_metadata(dir).map_err(|e| err("reading", &e))?;
    if !md.is_dir() {
        return Err(format!(
            "--ipc-group: {} is not a folder (expected a folder of group {gid} with mode {MODE:o})",
            dir.display()
        ));
    }
    if md.uid() == geteuid().as_raw() && (md.gid() != gid || md.mode() & 0o7777 != MODE) {
        chown(dir, None, Some(Gid::from_raw(gid))).map_err(|e| err("handing to the group", &e))?;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(MODE))
            .map_err(|e| err("setting the mode of", &e))?;
    } else if md.gid() != gid || md.mode() & 0o7777 != MODE {
        return Err(format!(
            "--ipc-group: {} belongs to uid {} and group {} with mode {:o}; expected group {gid} and mode {MODE:o}",
            dir.display(),
            md.uid(),
            md.gid(),
            md.mode() & 0o7777
        ));
    }
    Ok(())
}

/// The mode of the group's folders.
const MODE: u32 = 0o2770;

/// Checks the segments in `/dev/shm` that carry this account's prefix
/// ([`shm_prefix`]) before the first node is made: `/dev/shm` is anyone's,
/// so another account may have made a segment of that name, truncated or
/// filled to make iceoryx2 fail or wait. Root removes such a segment (and
/// says so in the returned list); any other account cannot, so it is an
/// error naming the segment. A segment of this account's that others may
/// read or write (made by an older build or a foreign binding) is made
/// owner-only.
pub fn check_segments() -> anyhow::Result<Vec<String>> {
    static CHECKED: OnceLock<Result<Vec<String>, String>> = OnceLock::new();
    CHECKED
        .get_or_init(|| {
            let prefix = shm_prefix();
            let me = geteuid();
            let mut removed = Vec::new();
            let Ok(rd) = std::fs::read_dir("/dev/shm") else {
                return Ok(removed);
            };
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if !name.starts_with(&prefix) {
                    continue;
                }
                let path = e.path();
                let Ok(md) = std::fs::symlink_metadata(&path) else {
                    continue;
                };
                let ours = md.uid() == me.as_raw() && md.file_type().is_file();
                if ours {
                    if md.mode() & 0o077 != 0 {
                        let _ = std::fs::set_permissions(
                            &path,
                            std::fs::Permissions::from_mode(md.mode() & 0o700),
                        );
                    }
                    continue;
                }
                if me.is_root() && std::fs::remove_file(&path).is_ok() {
                    removed.push(format!("{} (uid {})", path.display(), md.uid()));
                    continue;
                }
                return Err(format!(
                    "{} carries this account's iceoryx2 prefix but belongs to uid {} (mode {:o}): another account made it, and iceoryx2 would trust it; remove it (as root or as its owner) and start again",
                    path.display(),
                    md.uid(),
                    md.mode() & 0o7777
                ));
            }
            Ok(removed)
        })
        .clone()
        .map_err(|e| anyhow::anyhow!(e))
}
