//! A stage started by someone else (issue 14): `run --external vision`
//! waits for a vision process started by hand on the instance's services,
//! supervises it like its own, and computes the same run bit for bit; a
//! killed external stage ends the run in a safe hold.

use std::process::Stdio;

use crate::support::{
    Bounded, event, instance, report, run_vservo, scratch, sim_digest, start_run, vservo,
    wait_bounded,
};

/// `vservo vision` started by hand on `inst` with the run's scenario and
/// maneuver time (it may start before the supervisor: the services are
/// opened or created with the same settings).
fn hand_started_vision(inst: &str, scenario: &str, maneuver: &str) -> std::process::Child {
    let args = [
        "--scenario",
        scenario,
        "--maneuver-time",
        maneuver,
        "--spin-us",
        "200",
    ];
    hand_started("vision", inst, &args)
}

#[test]
fn an_external_vision_stage_runs_the_loop_as_its_own_would() {
    let dir = scratch("external");
    for sc in ["paper", "certified"] {
        let name = format!("external-{sc}");
        let inst = instance(&name);
        let mut vision = hand_started_vision(&inst, sc, "1");
        let args = ["--scenario", sc, "--maneuver-time", "1"];
        let want = sim_digest(&dir, &name, &args);
        let mut run_args = args.to_vec();
        run_args.extend(["--external", "vision"]);
        let (code, v, err) = run_vservo(&dir, &name, &run_args);
        let status = wait_bounded(&mut vision);
        assert_eq!(code, 0, "{err}");
        assert!(status.success(), "the external vision left cleanly");
        assert_eq!(v["trajectory_digest"], want, "{sc}");
        let p = process(&v, "vision");
        assert_eq!(p["external"], true);
        assert_eq!(p["pid"], vision.id());
        assert_eq!(p["exit_code"], 0);
        for p in v["processes"].as_array().unwrap() {
            if p["role"] != "vision" {
                assert_eq!(p["external"], false);
            }
        }
    }
    let bad = vservo()
        .args(["run", "--external", "camera"])
        .bounded_output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--external"));
}

#[test]
fn a_killed_external_stage_ends_the_run_in_a_safe_hold() {
    let dir = scratch("external-kill");
    let inst = instance("external-kill");
    // start_run runs a 30 s maneuver.
    let mut vision = hand_started_vision(&inst, "certified", "30");
    let rep = dir.join("r.json");
    let extra: Vec<&std::ffi::OsStr> = [
        "--scenario".as_ref(),
        "certified".as_ref(),
        "--external".as_ref(),
        "vision".as_ref(),
        "--report".as_ref(),
        rep.as_os_str(),
    ]
    .to_vec();
    let mut run = start_run("lockstep", &inst, &extra);
    vision.kill().unwrap();
    let _ = vision.wait();
    let status = wait_bounded(&mut run.child);
    assert_eq!(status.code(), Some(3), "a dead stage ends in a safe hold");
    let v = report(&rep);
    let died = event(&v, "stage_died");
    assert_eq!(died["stage"], "vision");
    assert!(died["detection_ms"].as_f64().unwrap() >= 0.0);
    let hold = &v["monitor"]["hold"];
    assert!(
        hold["reason"].as_str().unwrap().contains("a stage died"),
        "{hold}"
    );
}

/// The Python vision stage of `examples/python/` (iceoryx2 and numpy from
/// PyPI, in a venv made once under the build's scratch folder) in the
/// vision role of a lockstep run.
#[test]
fn the_python_vision_stage_computes_the_run_rust_vision_does() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let req = root.join("examples/python/requirements.txt");
    let py = crate::support::python_venv("py-vision", &["-r", req.to_str().unwrap()]);
    let dir = scratch("python-vision");
    // vision.py on an instance, its stderr kept for what it says.
    let spawn_vision = |args: &[&str]| {
        std::process::Command::new(&py)
            .arg(root.join("examples/python/vision.py"))
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting examples/python/vision.py")
    };
    for sc in ["paper", "certified"] {
        let name = format!("py-{sc}");
        let inst = instance(&name);
        let mut vision = spawn_vision(&["--instance", &inst]);
        let args = ["--scenario", sc, "--maneuver-time", "1"];
        let (_, sim, _) = crate::support::sim_report(&dir, &name, &args);
        let mut run_args = args.to_vec();
        run_args.extend(["--external", "vision", "--stall-ms", "5000"]);
        let (code, v, err) = run_vservo(&dir, &name, &run_args);
        let status = wait_bounded(&mut vision);
        assert_eq!(code, 0, "{err}");
        assert!(status.success(), "vision.py left cleanly");
        let p = process(&v, "vision");
        assert_eq!(
            (&p["external"], &p["pid"]),
            (&true.into(), &vision.id().into())
        );
        // Noise-free frames weigh each pixel by a whole grey level, so the
        // centroid sums are exact in any order: numpy's features are Rust's
        // to the bit, and so is the whole run.
        assert_eq!(v["trajectory_digest"], sim["trajectory_digest"], "{sc}");
        for k in ["max", "rms"] {
            let (a, b) = (
                v["tip_error_mm"][k].as_f64().unwrap(),
                sim["tip_error_mm"][k].as_f64().unwrap(),
            );
            assert!(
                (a - b).abs() <= 0.01 * b,
                "{sc} tip error {k}: {a} against {b}"
            );
        }
    }
    // A stage that declares two fields of Features the other way round is
    // refused by name before the run starts, not read crossed.
    let inst = instance("py-swapped");
    let mut vision = spawn_vision(&["--instance", &inst, "--swap-fields"]);
    let run_args = [
        "--scenario",
        "paper",
        "--maneuver-time",
        "1",
        "--external",
        "vision",
    ];
    let says = [
        "lays out Features (expected step at 0 (8 bytes)",
        "valid at 168 (4 bytes), blobs at 172 (4 bytes)",
    ];
    refused(&mut vision, &inst, &run_args, &says);
    // On a serial arm's scenario, which it cannot serve, it says so and
    // leaves with exit 2 at the start, before the first frame; the run
    // holds for the dead stage.
    let name = "py-puma";
    let vision = spawn_vision(&["--instance", &instance(name)]);
    let said = refuses_the_puma(&dir, name, "vision", vision);
    assert!(
        said.contains("serial arm of 6 joints watching 3 points")
            && said.contains("two-link arm only"),
        "{said}"
    );
}

/// A Python stage of `role` on `puma560-3pt`, which it cannot serve: it
/// leaves with exit 2 at the start and the run holds for the dead stage
/// (exit 3). What the stage said.
fn refuses_the_puma(
    dir: &std::path::Path,
    name: &str,
    role: &str,
    mut stage: std::process::Child,
) -> String {
    let run_args = [
        "--scenario",
        "puma560-3pt",
        "--maneuver-time",
        "1",
        "--external",
        role,
    ];
    let (code, _, err) = run_vservo(dir, name, &run_args);
    let status = wait_bounded(&mut stage);
    let mut said = String::new();
    std::io::Read::read_to_string(&mut stage.stderr.take().unwrap(), &mut said).unwrap();
    assert_eq!(status.code(), Some(2), "{said}");
    assert_eq!(code, 3, "{err}");
    said
}

/// The Python controller of `examples/python/` (Kelly's visual PD, written
/// from docs/wire.md) in the controller role of a lockstep run on
/// `certified`: its hello declares its law `external`, so the report names
/// that law and the monitor watches the raw feature error under no
/// guarantee instead of Theorem 2; its run is vservo's own `kelly-pd` to
/// rounding (the same sums in another order). On a serial arm's scenario it
/// says why and exits 2 at the start, and the run holds for the dead stage.
#[test]
fn the_python_controller_runs_under_its_own_law() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let req = root.join("examples/python/requirements.txt");
    let py = crate::support::python_venv("py-vision", &["-r", req.to_str().unwrap()]);
    let dir = scratch("python-controller");
    let spawn = |inst: &str| {
        std::process::Command::new(&py)
            .arg(root.join("examples/python/controller.py"))
            .args(["--instance", inst])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting examples/python/controller.py")
    };
    let name = "py-kelly";
    let mut ctl = spawn(&instance(name));
    let args = ["--scenario", "certified", "--maneuver-time", "5"];
    let mut run_args = args.to_vec();
    run_args.extend(["--external", "controller", "--stall-ms", "5000"]);
    let (code, v, err) = run_vservo(&dir, name, &run_args);
    let status = wait_bounded(&mut ctl);
    assert_eq!(code, 0, "{err}");
    assert!(status.success(), "controller.py left cleanly");
    assert_eq!(process(&v, "controller")["external"], true);
    assert_eq!(v["law"], "external");
    let m = &v["monitor"];
    assert_eq!(
        (&m["law"], &m["guarantee"], &m["watches"]),
        (&"external".into(), &"none".into(), &"feature-error".into()),
        "{m}"
    );
    assert!(v["psi"]["r1"].is_null(), "{}", v["psi"]);
    let mut sim_args = args.to_vec();
    sim_args.extend(["--law", "kelly-pd"]);
    let (_, sim, _) = crate::support::sim_report(&dir, "kelly", &sim_args);
    assert_eq!(sim["monitor"]["guarantee"], "none");
    for (block, k) in [
        ("tip_error_mm", "max"),
        ("tip_error_mm", "final"),
        ("feature_error_px", "rms"),
    ] {
        let (a, b) = (
            v[block][k].as_f64().unwrap(),
            sim[block][k].as_f64().unwrap(),
        );
        assert!(
            (a - b).abs() <= 1e-9 * b.abs(),
            "{block}.{k}: Python {a}, vservo's kelly-pd {b}"
        );
    }
    let name = "py-kelly-puma";
    let said = refuses_the_puma(&dir, name, "controller", spawn(&instance(name)));
    assert!(said.contains("is a serial arm"), "{said}");
}

/// The report's entry for the process of `role`.
fn process<'a>(report: &'a serde_json::Value, role: &str) -> &'a serde_json::Value {
    report["processes"]
        .as_array()
        .expect("processes in the report")
        .iter()
        .find(|p| p["role"] == role)
        .unwrap_or_else(|| panic!("no {role} in {}", report["processes"]))
}

/// `vservo ROLE --instance INST ARGS` started by hand, quietly.
fn hand_started(role: &str, inst: &str, args: &[&str]) -> std::process::Child {
    vservo()
        .args([role, "--instance", inst])
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting a stage by hand")
}

/// Runs `vservo run RUN_ARGS --instance INST` beside the already started
/// `stage` and checks that it is refused (exit 1) with a message holding
/// every one of `says`.
fn refused(stage: &mut std::process::Child, inst: &str, run_args: &[&str], says: &[&str]) {
    let out = vservo()
        .arg("run")
        .args(run_args)
        .args(["--instance", inst])
        .bounded_output()
        .unwrap();
    let st = wait_bounded(stage);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(says.iter().all(|s| err.contains(s)), "{err}");
    // The stage is told, and says so (issue 24, item 14).
    assert_eq!(st.code(), Some(1), "the refused stage leaves with exit 1");
}

/// A second stage of a role the run has, started by hand on the live run,
/// is refused and says so (exit 1), and the run goes on with the first:
/// it used to exit 0 in silence (vision, the controller) or never (the
/// plant).
#[test]
fn a_second_stage_on_a_live_run_is_refused_and_leaves_saying_so() {
    use std::io::Read;
    let dir = scratch("second-stage");
    let inst = instance("second-stage");
    // Lockstep: a loaded machine cannot starve a stage into a hang here,
    // and the run lasts until it is interrupted.
    let args = ["--scenario", "paper", "--maneuver-time", "3600"];
    let mut first = hand_started("vision", &inst, &args);
    let rep = dir.join("r.json");
    let mut run = vservo()
        .arg("run")
        .args(args)
        .args([
            "--external",
            "vision",
            "--instance",
            &inst,
            "--progress-every",
            "0.5",
        ])
        .arg("--report")
        .arg(&rep)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    let err = run.stderr.take().unwrap();
    let said = std::thread::spawn(move || {
        use std::io::BufRead;
        let mut lines = Vec::new();
        for l in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            if l.contains("step 500 of") {
                let _ = tx.send(());
            }
            lines.push(l);
        }
        lines
    });
    if let Err(e) = rx.recv_timeout(crate::support::CHILD_LIMIT) {
        for c in [&mut run, &mut first] {
            let _ = c.kill();
            let _ = c.wait();
        }
        let lines = said.join().unwrap_or_default();
        panic!("the run got going ({e}); it said:\n{}", lines.join("\n"));
    }
    for role in ["vision", "controller", "plant"] {
        let mut second = vservo()
            .args([role, "--instance", &inst])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let st = wait_bounded(&mut second);
        let mut e = String::new();
        let _ = second.stderr.take().unwrap().read_to_string(&mut e);
        assert_eq!(st.code(), Some(1), "a second {role}: {e}");
        assert!(
            e.contains("refused by the supervisor"),
            "a second {role}: {e}"
        );
    }
    // SAFETY: a signal to our own child.
    unsafe { libc::kill(run.id() as i32, libc::SIGINT) };
    let _ = wait_bounded(&mut run);
    let _ = wait_bounded(&mut first);
}

#[test]
fn an_external_plant_must_run_the_runs_scenario() {
    let dir = scratch("external-plant");
    let args = ["--scenario", "paper", "--maneuver-time", "1"];
    let want = sim_digest(&dir, "ext-plant", &args);
    // Started with the run's scenario and overrides: the run equals sim.
    let mut plant = hand_started("plant", &instance("ext-plant"), &args);
    let mut run_args = args.to_vec();
    run_args.extend(["--external", "plant"]);
    let (code, v, err) = run_vservo(&dir, "ext-plant", &run_args);
    assert!(wait_bounded(&mut plant).success());
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["trajectory_digest"], want);
    // Started without the run's --maneuver-time it would move the MASTER
    // along another trajectory: refused before the run starts.
    let inst = instance("ext-plant-wrong");
    let mut plant = hand_started("plant", &inst, &["--scenario", "paper"]);
    let says = ["stage plant", "runs another scenario than the run's"];
    refused(&mut plant, &inst, &run_args, &says);
    // A controller started without the run's --law would run another law.
    let inst = instance("ext-controller-law");
    let mut controller = hand_started("controller", &inst, &args);
    let mut run_args = args.to_vec();
    run_args.extend(["--law", "full", "--external", "controller"]);
    let says = ["stage controller", "another scenario"];
    refused(&mut controller, &inst, &run_args, &says);
}

/// `--ipc-group` (issue 14, part 5): the supervisor and its own stages
/// under one account, an external vision under another, both in one group
/// and neither root. They run the loop as one account would, the run's
/// segments and sockets are the group's and nobody else's, and the last
/// one out removes them all, whoever made them.
#[test]
fn a_stage_under_another_account_joins_through_the_shared_group() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    use std::os::unix::process::CommandExt;
    if !nix::unistd::geteuid().is_root() {
        eprintln!("skipped: switching accounts needs root, and this test runs as another user");
        return;
    }
    // Numeric ids: no account or group needs to exist for the kernel.
    const GID: u32 = 47300;
    const SUPERVISOR_UID: u32 = 47301;
    const STAGE_UID: u32 = 47302;
    const OUTSIDER_UID: u32 = 47303;
    let shm = std::path::PathBuf::from(format!("/dev/shm/iceoryx2.gid{GID}"));
    let root = std::path::PathBuf::from(format!("/tmp/iceoryx2.gid{GID}"));
    let _ = std::fs::remove_dir_all(&shm);
    let _ = std::fs::remove_dir_all(&root);
    let dir = scratch("ipc-group");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let gid = GID.to_string();
    let args = ["--scenario", "paper", "--maneuver-time", "1"];
    let want = sim_digest(&dir, "ipc-group", &args);

    let inst = instance("ipc-group");
    let rep = dir.join("r.json");
    let mut run = vservo();
    run.arg("run")
        .args(args)
        .args([
            "--external",
            "vision",
            "--ipc-group",
            &gid,
            "--instance",
            &inst,
        ])
        .arg("--report")
        .arg(&rep)
        .uid(SUPERVISOR_UID)
        .gid(GID)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut run = run.spawn().expect("starting the run");
    let mut vision = vservo()
        .args(["vision", "--instance", &inst, "--ipc-group", &gid])
        .args(args)
        .uid(STAGE_UID)
        .gid(GID)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting vision under another account");
    let status = wait_bounded(&mut run);
    let vision_status = wait_bounded(&mut vision);
    let mut err = String::new();
    use std::io::Read;
    let _ = run.stderr.take().unwrap().read_to_string(&mut err);
    assert_eq!(status.code(), Some(0), "{err}");
    assert!(
        vision_status.success(),
        "the other account's vision left cleanly"
    );
    let v = report(&rep);
    assert_eq!(v["trajectory_digest"], want, "the run equals sim");
    let p = process(&v, "vision");
    assert_eq!(
        (&p["external"], &p["pid"]),
        (&true.into(), &vision.id().into())
    );

    // The group's folders: its own, set-group-ID, nothing for others.
    for d in [&shm, &root] {
        let md = std::fs::metadata(d).unwrap();
        assert_eq!(
            (md.gid(), md.mode() & 0o7777),
            (GID, 0o2770),
            "{}",
            d.display()
        );
    }
    // Every segment is gone, also those the other account made and this
    // one left last (in the sticky /dev/shm only their owner could remove
    // them).
    let left: Vec<_> = std::fs::read_dir(&shm)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| !n.ends_with("global_mgmt"))
        .collect();
    assert!(left.is_empty(), "segments left behind: {left:?}");

    // Each refused with exit 2 before it touches anything, saying why.
    let refused = |cmd: &mut std::process::Command, says: &str| {
        let out = cmd.bounded_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{err}");
    };
    refused(
        vservo()
            .args(["vision", "--instance", &inst, "--ipc-group", &gid])
            .args(args)
            .uid(OUTSIDER_UID)
            .gid(OUTSIDER_UID),
        "is not a member of group 47300",
    );
    refused(
        vservo().args(["run", "--ipc-group", "no-such-group-here"]),
        "--ipc-group: no group named `no-such-group-here`",
    );
    refused(
        vservo().args(["run", "--ipc-group", &gid, "--transport", "uds"]),
        "--ipc-group: expected --transport iceoryx2 or zenoh",
    );
    // A link where a group's folder belongs is not followed.
    let linked = std::path::PathBuf::from("/tmp/iceoryx2.gid47304");
    let _ = std::fs::remove_file(&linked);
    std::os::unix::fs::symlink(&dir, &linked).unwrap();
    refused(
        vservo().args(["run", "--ipc-group", "47304"]).args(args),
        "/tmp/iceoryx2.gid47304 is not a folder",
    );
    let _ = std::fs::remove_file(&linked);
    let _ = std::fs::remove_dir_all(&shm);
    let _ = std::fs::remove_dir_all(&root);
}

/// Readers beside the loop (issue 14): as many as docs/wire.md leaves to
/// them on every service, there before the run starts, do not keep a
/// stage from starting, and the run is the one `sim` computes. Two more on
/// `plant/state` take the controller's slot: the run fails, naming the
/// full service.
#[test]
fn readers_within_the_slots_left_to_them_never_keep_a_stage_from_starting() {
    use std::any::Any;
    use vservo_ipc::{Depth, Inbox};
    use vservo_shm_types::{
        Command, Features, GroundTruth, Hello, PlantState, ServiceNames, SupervisorStatus, Torque,
    };
    let dir = scratch("readers");
    let args = ["--scenario", "paper", "--maneuver-time", "1"];
    let want = sim_digest(&dir, "readers", &args);
    let names = ServiceNames::new(&instance("readers"));
    let node = vservo_ipc::node("readers", vservo_ipc::Transport::Iceoryx2)
        .expect("a node for the readers");
    let mut held: Vec<Box<dyn Any>> = Vec::new();
    fn readers<T: std::fmt::Debug + vservo_ipc::ZeroCopySend + bytemuck::Pod + 'static>(
        held: &mut Vec<Box<dyn Any>>,
        node: &vservo_ipc::IpcNode,
        name: &str,
        n: usize,
    ) {
        for i in 0..n {
            let r = Inbox::<T>::open(node, name, Depth::Stage)
                .unwrap_or_else(|e| panic!("reader {i} on {name}: {e}"));
            held.push(Box::new(r));
        }
    }
    // The table of docs/wire.md, "Subscriber slots for readers".
    readers::<PlantState>(&mut held, &node, &names.plant_state, 9);
    readers::<GroundTruth>(&mut held, &node, &names.ground_truth, 9);
    readers::<Features>(&mut held, &node, &names.features, 9);
    readers::<Torque>(&mut held, &node, &names.torque, 9);
    readers::<Command>(&mut held, &node, &names.command, 5);
    readers::<SupervisorStatus>(&mut held, &node, &names.status, 10);
    readers::<Hello>(&mut held, &node, &names.hello, 11);
    for i in 0..4 {
        let r = vservo_ipc::FrameInbox::open_frames(
            &node,
            &names.camera_frame,
            Depth::Stage,
            640 * 480,
            true,
        )
        .unwrap_or_else(|e| panic!("frame reader {i}: {e}"));
        held.push(Box::new(r));
    }
    let (code, v, err) = run_vservo(&dir, "readers", &args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["trajectory_digest"], want, "the readers change nothing");

    // Past the slots left to readers (the supervisor's and the
    // controller's are the last two of twelve).
    readers::<PlantState>(&mut held, &node, &names.plant_state, 2);
    let (code, _, err) = run_vservo(&dir, "readers", &args);
    assert_ne!(code, 0, "a stage without its slot cannot run");
    assert!(
        err.contains("plant/state: every subscriber slot of the service is taken"),
        "{err}"
    );
    drop(held);
}
