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

/// Starts `vservo run ARGS --progress-every 0.1`, and returns the child
/// once its progress line for `step` is out (its stderr keeps being read
/// by a thread, so the pipe never fills).
fn run_until_step(
    args: &[&str],
    inst: &str,
    report: &std::path::Path,
    step: u64,
) -> std::process::Child {
    use std::io::BufRead;
    let mut child = vservo()
        .arg("run")
        .args(args)
        .args(["--instance", inst, "--progress-every", "0.1"])
        .arg("--report")
        .arg(report)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("starting the run");
    let (tx, rx) = std::sync::mpsc::channel();
    let err = child.stderr.take().unwrap();
    let want = format!("step {step} of");
    std::thread::spawn(move || {
        let mut told = false;
        for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            if !told && line.contains(&want) {
                let _ = tx.send(());
                told = true;
            }
        }
    });
    rx.recv_timeout(crate::support::CHILD_LIMIT)
        .expect("the run reached the step");
    child
}

/// A stopped supervisor stops the arm (issue 24, item 5). In realtime the
/// plant holds the arm itself once no status has come for 150 ms, and the
/// supervisor, let run again, reports it and ends in the safe hold.
#[test]
fn a_stopped_supervisor_in_realtime_leaves_the_arm_held_by_the_plant() {
    use nix::sys::signal::{Signal, kill};
    let dir = crate::support::scratch("sup-stop-rt");
    let rep = dir.join("r.json");
    let inst = crate::support::instance("supstoprt");
    let mut child = run_until_step(
        &["--mode", "realtime", "--maneuver-time", "4"],
        &inst,
        &rep,
        1000,
    );
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    kill(pid, Signal::SIGSTOP).unwrap();
    // The plant's own line in its stderr file, in the run folder.
    let log = std::env::temp_dir()
        .join(format!("vservo-{}", nix::unistd::geteuid()))
        .join(format!("run-{inst}-{}", child.id()))
        .join("plant.stderr");
    let t0 = std::time::Instant::now();
    let line = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(l) = text.lines().find(|l| l.contains("holding the arm")) {
            break l.to_string();
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(30),
            "the plant never held the arm: {text}"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    };
    kill(pid, Signal::SIGCONT).unwrap();
    let status = crate::support::wait_bounded(&mut child);
    eprintln!("{line}");
    assert_eq!(status.code(), Some(3), "the run ends in the safe hold");
    let v = crate::support::report(&rep);
    let events = v["events"].as_array().unwrap();
    assert!(
        events.iter().any(|e| e["kind"] == "supervisor_silent"),
        "{events:?}"
    );
    assert!(line.contains("(limit 150 ms)"), "{line}");
}

/// In lockstep the plant runs at most 256 steps ahead of the supervisor's
/// newest verdict: a supervisor stopped for a second (here long enough for
/// the plant to finish the run unwatched) finds the loop waiting for it,
/// and the run is the one `sim` computes.
#[test]
fn a_stopped_supervisor_in_lockstep_stops_the_loop_and_the_run_is_unchanged() {
    use nix::sys::signal::{Signal, kill};
    let dir = crate::support::scratch("sup-stop-ls");
    let args = ["--scenario", "paper", "--maneuver-time", "20"];
    let want = crate::support::sim_digest(&dir, "sup-stop-ls", &args);
    let rep = dir.join("r.json");
    let inst = crate::support::instance("supstopls");
    let mut child = run_until_step(&args, &inst, &rep, 2000);
    let pid = nix::unistd::Pid::from_raw(child.id() as i32);
    kill(pid, Signal::SIGSTOP).unwrap();
    // Not a synchronisation: the time the plant would need to run the
    // remaining 20,000 steps unwatched (under 1 s here).
    std::thread::sleep(std::time::Duration::from_secs(1));
    kill(pid, Signal::SIGCONT).unwrap();
    let status = crate::support::wait_bounded(&mut child);
    assert_eq!(status.code(), Some(0));
    let v = crate::support::report(&rep);
    assert_eq!(v["trajectory_digest"], want);
}

/// A stray publisher of the run's own account (issue 24, item 4), in
/// Python on iceoryx2 from PyPI: it answers every PlantState at once with
/// τ = (50, −50), racing the controller, or tries to send CMD_STOP on
/// every state. The plant applies only the admitted controller's torques,
/// so the run completes, equals `sim` bit for bit, and the report counts
/// what was ignored; the supervisor's command service takes one publisher,
/// the supervisor's own, so the stray gets none.
#[test]
fn a_foreign_publisher_of_the_same_account_moves_nothing_and_is_counted() {
    use std::io::Read;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let req = root.join("examples/python/requirements.txt");
    let py = crate::support::python_venv("py-vision", &["-r", req.to_str().unwrap()]);
    let dir = crate::support::scratch("foreign");
    let args = [
        "--scenario",
        "paper",
        "--maneuver-time",
        "30",
        "--stall-ms",
        "5000",
    ];
    let want = crate::support::sim_digest(&dir, "foreign", &args[..4]);
    for (flag, service) in [
        ("--torque", "controller/torque"),
        ("--stop", "supervisor/command"),
    ] {
        let name = format!("foreign{flag}");
        let inst = crate::support::instance(&name);
        let mut stray = std::process::Command::new(&py)
            .arg(root.join("tests/e2e/py/foreign_publisher.py"))
            .args(["--instance", &inst, flag, "--seconds", "120"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("starting the foreign publisher");
        let (code, v, err) = crate::support::run_vservo(&dir, &name, &args);
        let st = crate::support::wait_bounded(&mut stray);
        let mut out = String::new();
        let _ = stray.stdout.take().unwrap().read_to_string(&mut out);
        let mut perr = String::new();
        let _ = stray.stderr.take().unwrap().read_to_string(&mut perr);
        assert!(st.success(), "{flag}: {perr}");
        assert_eq!(code, 0, "{flag}: {err}");
        assert_eq!(v["trajectory_digest"], want, "{flag}: the run is sim's");
        let n = v["foreign_samples"][service].as_u64().unwrap_or(0);
        eprintln!("{flag}: {out} foreign_samples {}", v["foreign_samples"]);
        if service == "supervisor/command" {
            // The supervisor's services take one publisher, its own: the
            // stray gets none, so there is nothing to ignore.
            assert!(
                out.contains("no publisher on supervisor/command")
                    && out.contains("ExceedsMaxSupportedPublishers"),
                "{flag}: {out}"
            );
            assert_eq!(n, 0, "{}", v["foreign_samples"]);
        } else {
            assert!(
                n > 0,
                "{flag}: the stray's samples were counted: {}",
                v["foreign_samples"]
            );
        }
    }
}
