//! `scripts/vservo-launch`: timestamped recordings, restart policy, exit code.

use crate::support::Bounded;
use std::path::PathBuf;
use std::process::Command;

use crate::support::{instance, scratch, vservo_bin};

fn script() -> Command {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scripts/vservo-launch");
    let mut c = Command::new(p);
    c.env("VSERVO_BIN", vservo_bin());
    c
}

fn files(dir: &std::path::Path, ext: &str) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == ext)
        })
        .count()
}

#[test]
fn one_timestamped_recording_per_run_and_exit_code_passed_through() {
    let dir = scratch("launch-ok");
    let out = script()
        .args([
            "--scenario",
            "paper",
            "--mode",
            "lockstep",
            "--instance",
            &instance("lok"),
            "--record-dir",
        ])
        .arg(&dir)
        .args(["--", "--maneuver-time", "1"])
        .bounded_output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(files(&dir, "mcap"), 1);
    assert_eq!(files(&dir, "json"), 1);
}

#[test]
fn on_failure_restarts_up_to_the_limit() {
    let dir = scratch("launch-fail");
    let out = script()
        .args([
            "--mode",
            "lockstep",
            "--restart",
            "on-failure",
            "--max-restarts",
            "1",
            "--instance",
            &instance("lfail"),
        ])
        .arg("--record-dir")
        .arg(&dir)
        .args([
            "--",
            "--maneuver-time",
            "1",
            "--stage-args",
            "vision=--fail-at-start",
        ])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("run 1 exited with code 1"), "{err}");
    assert!(err.contains("giving up after 1 restarts"), "{err}");
    assert_eq!(files(&dir, "mcap"), 2, "one recording per attempt");
}

#[test]
fn bad_input_is_not_restarted() {
    let dir = scratch("launch-bad");
    let out = script()
        .args([
            "--scenario",
            "no-such",
            "--restart",
            "always",
            "--record-dir",
        ])
        .arg(&dir)
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("run 1"));
}
