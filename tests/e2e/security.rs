//! Another local account against a run (issue 24): it acts as an attacker
//! would, under a second uid (`setpriv`, numeric ids with no account
//! behind them), in a mount namespace with fresh `/tmp` and `/dev/shm`
//! (`unshare -m`), so that the host's shared folders are never touched.

use crate::support::{Bounded, vservo, vservo_bin};

/// The lines `CASE <name> rc=<code>` and `VICTIM <name> <content>` of the
/// attacker's script, with the output before each.
fn cases(out: &str) -> Vec<(String, String, String)> {
    let mut v = Vec::new();
    let mut before = String::new();
    for line in out.lines() {
        if let Some(rest) = line.strip_prefix("CASE ") {
            let (name, rc) = rest.split_once(' ').unwrap_or((rest, ""));
            v.push((
                name.to_string(),
                rc.to_string(),
                std::mem::take(&mut before),
            ));
        } else {
            before.push_str(line);
            before.push('\n');
        }
    }
    v
}

/// A root run is never turned against root's own files through another
/// account's folders or links in `/tmp`, nor made to hang or fail by a
/// segment another account made or filled in `/dev/shm`; an account that
/// is not root is told which segment is in its way, at once.
#[test]
fn another_account_cannot_turn_a_root_run_against_its_files_or_stop_it() {
    if !nix::unistd::geteuid().is_root() {
        eprintln!("skipped: a second account and a mount namespace need root");
        return;
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/e2e/sh/attacker.sh");
    let out = std::process::Command::new("unshare")
        .args(["-m", "--propagation", "private", "bash", script])
        .arg(vservo_bin())
        .bounded_output()
        .expect("running the attacker's script");
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}");
    let got = cases(&text);
    let names: Vec<&str> = got.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "old-lock-link",
            "old-run-dirs",
            "foreign-own-dir",
            "linked-own-dir",
            "open-own-dir",
            "first",
            "foreign-truncated",
            "foreign-filled",
            "default-truncated",
            "victim-foreign-segment"
        ],
        "{text}"
    );
    for (name, rc, before) in &got {
        let want = match name.as_str() {
            // The folder is refused before anything is made in it.
            "foreign-own-dir" | "linked-own-dir" | "open-own-dir" => "rc=2",
            "victim-foreign-segment" => "rc=1",
            _ => "rc=0",
        };
        assert!(rc.starts_with(want), "{name}: {rc}\n{before}");
        match name.as_str() {
            "foreign-own-dir" | "linked-own-dir" | "open-own-dir" => {
                assert!(before.contains("/tmp/vservo-0 is "), "{name}: {before}")
            }
            "foreign-truncated" | "foreign-filled" => assert!(
                before.contains("another account's segment under this account's prefix"),
                "{name}: {before}"
            ),
            "victim-foreign-segment" => {
                assert!(before.contains("belongs to uid 4712"), "{name}: {before}")
            }
            _ => {}
        }
    }
    // Nothing was written through a link.
    let victims: Vec<&str> = text.lines().filter(|l| l.starts_with("VICTIM ")).collect();
    assert_eq!(victims.len(), 9, "{text}");
    for v in victims {
        assert!(v.ends_with(" untouched"), "{v}");
    }
    // The node counter is this account's alone, and the other account
    // cannot empty it.
    let seg = text
        .lines()
        .find_map(|l| l.strip_prefix("SEGMENT "))
        .expect("the segment line");
    assert!(seg.ends_with(" 600"), "{seg}");
    assert!(
        text.contains("TRUNCATE-OURS rc=1") || text.contains("TRUNCATE-OURS rc=2"),
        "{text}"
    );
}

/// Files the program reads are read only when they are regular files and
/// at most as long as documented: a device has no size to check and no
/// end, and used to be read until memory ran out.
#[test]
fn a_device_given_as_an_input_file_is_refused_at_once() {
    for (args, says) in [
        (
            &["sim", "--scenario", "/dev/zero"][..],
            "not a regular file (a character device)",
        ),
        (
            &["sim", "--scenario", "/dev/urandom"][..],
            "not a regular file",
        ),
        (
            &["replay", "/dev/zero", "--verify"][..],
            "not a regular file",
        ),
        (&["inspect", "/dev/zero"][..], "not a regular file"),
        (&["sweep", "--merge", "/dev/zero"][..], "not a regular file"),
    ] {
        let out = vservo().args(args).bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
