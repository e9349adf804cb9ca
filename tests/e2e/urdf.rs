//! Arms from their URDF files: the shipped UR5, Panda and SO-101 servoing
//! in four processes as in one, and malformed files refused before anything
//! runs, naming the file and the element.

use crate::support::{Bounded, assert_stages_gone, run_vservo, scratch, sim_report, vservo};

/// Each shipped robot's scenario in four processes in lockstep: exit 0,
/// the trajectory of `sim` bit for bit, every frame's dots found; the two
/// certified ones (f = n on the UR5, f < n on the Panda) enter R1 from
/// between R1 and R2 and never leave R2, and the SO-101 (f > n, no
/// certificate) is watched on its raw feature error.
#[test]
fn the_urdf_robots_servo_in_four_processes_as_in_one() {
    let dir = scratch("urdf-run");
    for (scenario, law, certified) in [
        ("ur5-3pt", "simplified", true),
        ("panda-3pt", "simplified", true),
        ("so101-3pt", "ibvs", false),
    ] {
        let args = ["--scenario", scenario, "--law", law];
        let (code, sim, err) = sim_report(&dir, scenario, &args);
        assert_eq!(code, Some(0), "{err}");
        let (code, run, err) = run_vservo(&dir, &format!("{scenario}-run"), &args);
        assert_eq!(code, 0, "{scenario}: {err}");
        assert_stages_gone(&run);
        assert_eq!(run["mode"], "lockstep");
        assert_eq!(
            run["trajectory_digest"], sim["trajectory_digest"],
            "{scenario}"
        );
        assert_eq!(run["invalid_features"], 0, "{scenario}: {run}");
        let psi = &run["psi"];
        if certified {
            let (r1, r2) = (psi["r1"].as_f64().unwrap(), psi["r2"].as_f64().unwrap());
            let initial = psi["initial"].as_f64().unwrap();
            assert!(r1 < initial && initial < r2, "{scenario}: {psi}");
            assert!(psi["entered_r1_s"].as_f64().is_some(), "{scenario}: {psi}");
            assert_eq!(psi["left_r2"], false, "{scenario}: {psi}");
            assert_eq!(run["monitor"]["watches"], "lyapunov-ball", "{scenario}");
        } else {
            assert!(psi["r1"].is_null(), "{scenario}: {psi}");
            assert_eq!(run["monitor"]["watches"], "feature-error", "{scenario}");
        }
        assert_eq!(run["monitor"]["final_state"], "ok", "{}", run["monitor"]);
        // Within half a millimetre of the desired view once the start's
        // offset is gone (0.12–0.56 mm measured).
        assert!(
            run["tip_error_mm"]["steady_max"].as_f64().unwrap() < 1.0,
            "{scenario}: {}",
            run["tip_error_mm"]
        );
        eprintln!(
            "{scenario} {law}: digest {} psi {psi} tip {}",
            run["trajectory_digest"], run["tip_error_mm"]
        );
    }
}

/// Five broken copies of the Panda's file, each refused with exit 2 and a
/// message naming the file, the element and what was expected.
#[test]
fn a_malformed_urdf_file_is_refused_naming_the_file_and_the_element() {
    let dir = scratch("urdf-bad");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let panda = std::fs::read_to_string(root.join("scenarios/robots/panda.urdf")).unwrap();
    let scenario = std::fs::read_to_string(root.join("scenarios/panda-3pt.toml")).unwrap();
    let without_joint4 = {
        let a = panda.find("<joint name=\"panda_joint4\"").unwrap();
        let b = a + panda[a..].find("</joint>").unwrap() + "</joint>".len();
        format!("{}{}", &panda[..a], &panda[b..])
    };
    let cases = [
        (
            "missing-joint",
            without_joint4,
            "panda_hand",
            vec!["missing-joint.toml", "arm.tip_link", "missing-joint.urdf", "\"panda_link4\"", "no joint has"],
        ),
        (
            "loop",
            panda.replace(
                "</robot>",
                "<joint name=\"back\" type=\"fixed\"><parent link=\"panda_link5\"/><child link=\"panda_link2\"/></joint></robot>",
            ),
            "panda_hand",
            vec!["loop.urdf", "joint \"back\" <child link>", "already the child of joint \"panda_joint2\"", "loop"],
        ),
        (
            "floating",
            panda.replace(
                "<joint name=\"panda_joint3\" type=\"revolute\">",
                "<joint name=\"panda_joint3\" type=\"floating\">",
            ),
            "panda_hand",
            vec!["floating.urdf", "joint \"panda_joint3\" type", "floating joint on the chain", "expected revolute, continuous, prismatic or fixed"],
        ),
        (
            "no-tip",
            panda.clone(),
            "panda_palm",
            vec!["no-tip.toml", "arm.tip_link", "no link named \"panda_palm\"", "panda_hand"],
        ),
        (
            "not-a-number",
            panda.replace("xyz=\"0 -0.316 0\"", "xyz=\"0 -0.3l6 0\""),
            "panda_hand",
            vec!["not-a-number.urdf:94", "joint \"panda_joint3\" <origin>", "expected numbers", "\"0 -0.3l6 0\""],
        ),
    ];
    for (name, urdf, tip, says) in cases {
        std::fs::write(dir.join(format!("{name}.urdf")), urdf).unwrap();
        let sc = scenario
            .replace("robots/panda.urdf", &format!("{name}.urdf"))
            .replace(
                "tip_link = \"panda_hand\"",
                &format!("tip_link = \"{tip}\""),
            );
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, sc).unwrap();
        let out = vservo()
            .args(["model", "--scenario"])
            .arg(&file)
            .bounded_output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        for s in says {
            assert!(err.contains(s), "{name}: expected {s:?} in {err}");
        }
        assert!(out.stdout.is_empty(), "{name}: nothing computed");
    }
}

/// The Panda's self-motion, the joint direction three points do not see:
/// law (5) with the null-space term keeps it at least ten times smaller
/// than without (66 times measured), and the features track alike.
#[test]
fn the_null_space_term_holds_the_panda_s_self_motion() {
    let dir = scratch("urdf-null");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let plain = std::fs::read_to_string(root.join("scenarios/panda-3pt.toml"))
        .unwrap()
        .replace(
            "robots/panda.urdf",
            root.join("scenarios/robots/panda.urdf").to_str().unwrap(),
        )
        .replace("[controller]\n", "[controller]\nnull_space_damping = 0.0\n");
    let file = dir.join("no-term.toml");
    std::fs::write(&file, plain).unwrap();
    let (code, with, err) = sim_report(&dir, "with", &["--scenario", "panda-3pt"]);
    assert_eq!(code, Some(0), "{err}");
    let (code, without, err) = sim_report(&dir, "without", &["--scenario", file.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{err}");
    let rate = |r: &serde_json::Value| r["self_motion"]["largest_rate_rad_s"].as_f64().unwrap();
    let drift = |r: &serde_json::Value| r["self_motion"]["largest_drift_rad"].as_f64().unwrap();
    assert!(
        rate(&with) * 10.0 < rate(&without),
        "{} vs {}",
        with["self_motion"],
        without["self_motion"]
    );
    assert!(
        drift(&with) * 10.0 < drift(&without),
        "{} vs {}",
        with["self_motion"],
        without["self_motion"]
    );
    for r in [&with, &without] {
        assert!(
            r["tip_error_mm"]["steady_max"].as_f64().unwrap() < 0.2,
            "{}",
            r["tip_error_mm"]
        );
    }
    // A six-joint arm has no self-motion to report.
    let (_, ur5, _) = sim_report(
        &dir,
        "ur5",
        &["--scenario", "ur5-3pt", "--maneuver-time", "1"],
    );
    assert!(ur5.get("self_motion").is_none(), "{ur5}");
}

/// A recording of a URDF arm carries the file (an attachment and one
/// `/robot_description` message) and /tf frames named after its links,
/// each from its parent link; composed from the world they put `tip_link`
/// where the arm's own last frame is, and the held fingers on the hand.
#[test]
fn a_urdf_arm_s_recording_carries_its_file_and_its_links() {
    use prost::Message;
    let dir = scratch("urdf-rec");
    let rec = dir.join("panda.mcap");
    crate::support::vservo_succeeds(&[
        "sim",
        "--scenario",
        "panda-3pt",
        "--maneuver-time",
        "1",
        "--record",
        rec.to_str().unwrap(),
    ]);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let file = std::fs::read_to_string(root.join("scenarios/robots/panda.urdf")).unwrap();
    let bytes = std::fs::read(&rec).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let index = summary
        .attachment_indexes
        .iter()
        .find(|a| a.name == "robot_description.urdf")
        .expect("the URDF attached");
    let attached = mcap::read::attachment(&bytes, index).unwrap();
    assert_eq!(attached.media_type, "application/xml");
    assert_eq!(attached.data.as_ref(), file.as_bytes());
    let msgs = crate::support::messages(&rec);
    let described: Vec<_> = msgs
        .iter()
        .filter(|m| m.0 == "/robot_description")
        .collect();
    assert_eq!(described.len(), 1);
    let v: serde_json::Value = serde_json::from_slice(&described[0].2).unwrap();
    assert_eq!(v["data"].as_str(), Some(file.as_str()));
    let mut checked = 0;
    for m in msgs.iter().filter(|m| m.0 == "/tf") {
        let tf = foxglove::messages::FrameTransforms::decode(m.2.as_slice()).unwrap();
        let parent_of = |child: &str| {
            tf.transforms
                .iter()
                .find(|f| f.child_frame_id == child)
                .unwrap_or_else(|| panic!("no transform to {child}"))
        };
        let pose = |f: &foxglove::messages::FrameTransform| {
            let t = f.translation.as_ref().unwrap();
            let r = f.rotation.as_ref().unwrap();
            nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(t.x, t.y, t.z),
                nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
                    r.w, r.x, r.y, r.z,
                )),
            )
        };
        // Up the tree from a link to the world.
        let world = |link: &str| {
            let mut at = nalgebra::Isometry3::identity();
            let mut name = link.to_string();
            while name != "world" {
                let f = parent_of(&name);
                at = pose(f) * at;
                name = f.parent_frame_id.clone();
            }
            at
        };
        let (hand, last) = (world("panda_hand"), pose(parent_of("slave_link7")));
        assert_eq!(parent_of("slave_link7").parent_frame_id, "world");
        assert!(
            (hand.translation.vector - last.translation.vector).norm() < 1e-12
                && (hand.rotation.inverse() * last.rotation).angle() < 1e-12,
            "panda_hand {hand} against the arm's frame {last}"
        );
        // The held fingers and the tool point hang on the hand.
        for link in ["panda_leftfinger", "panda_rightfinger", "panda_hand_tcp"] {
            let d = (world(link).translation.vector - hand.translation.vector).norm();
            assert!(d < 0.2, "{link} {d} m from the hand");
        }
        assert_eq!(parent_of("panda_link0").parent_frame_id, "world");
        assert_eq!(parent_of("panda_leftfinger").parent_frame_id, "panda_hand");
        checked += 1;
    }
    assert!(checked > 10, "{checked} /tf messages");
}

/// A UR5 whose file lets its base joint turn at 0.04 rad/s only: the
/// supervisor warns above 90 % of the limit and holds the arm when the
/// servo first drives past it, in one process and in four alike.
#[test]
fn a_joint_faster_than_its_velocity_limit_is_held() {
    let dir = scratch("urdf-velocity");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let urdf = std::fs::read_to_string(root.join("scenarios/robots/ur5_robot.urdf")).unwrap();
    let at = urdf.find("velocity=\"3.15\"").unwrap();
    let slow = format!("{}velocity=\"0.04\"{}", &urdf[..at], &urdf[at + 15..]);
    std::fs::create_dir_all(dir.join("robots")).unwrap();
    std::fs::write(dir.join("robots/ur5_robot.urdf"), slow).unwrap();
    let file = dir.join("ur5-slow.toml");
    std::fs::copy(root.join("scenarios/ur5-3pt.toml"), &file).unwrap();
    let args = ["--scenario", file.to_str().unwrap(), "--maneuver-time", "4"];
    let (code, sim, err) = sim_report(&dir, "slow", &args);
    assert_eq!(code, Some(3), "{err}");
    let (code, run, err) = run_vservo(&dir, "ur5-slow", &args);
    assert_eq!(code, 3, "{err}");
    assert_stages_gone(&run);
    for r in [&sim, &run] {
        let m = &r["monitor"];
        assert_eq!(
            m["fault"]["reason"], "a joint exceeded its velocity limit",
            "{m}"
        );
        let (warn, over) = (
            &m["joint_limits"]["first_fast"],
            &m["joint_limits"]["too_fast"],
        );
        assert_eq!(over["joint"], 1, "{m}");
        assert_eq!(over["limit"], 0.04, "{m}");
        assert!(over["rate"].as_f64().unwrap() > 0.04, "{m}");
        assert!(
            warn["t_s"].as_f64().unwrap() < over["t_s"].as_f64().unwrap(),
            "{m}"
        );
        assert_eq!(m["fault"]["t_s"], over["t_s"], "{m}");
    }
    assert_eq!(
        sim["monitor"]["joint_limits"],
        run["monitor"]["joint_limits"]
    );
}

/// A copy of a shipped robot's file with `edit` applied, beside a copy of
/// its scenario with `scenario_edit` applied, in `dir`: the scenario's path.
fn edited_robot(
    dir: &std::path::Path,
    robot: &str,
    scenario: &str,
    edit: impl Fn(&str) -> String,
    scenario_edit: impl Fn(&str) -> String,
    name: &str,
) -> String {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let urdf = std::fs::read_to_string(root.join("scenarios/robots").join(robot)).unwrap();
    std::fs::create_dir_all(dir.join("robots")).unwrap();
    std::fs::write(dir.join("robots").join(robot), edit(&urdf)).unwrap();
    let src = std::fs::read_to_string(root.join(format!("scenarios/{scenario}.toml"))).unwrap();
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, scenario_edit(&src)).unwrap();
    file.display().to_string()
}

/// `src` with `line` added under its `[controller]` table.
fn with_controller_key(src: &str, line: &str) -> String {
    assert!(src.contains("\n[controller]\n"));
    src.replacen("\n[controller]\n", &format!("\n[controller]\n{line}\n"), 1)
}

/// A Panda whose last joint may turn only to 67° (of 166°), on a target
/// that rolls 30° about the line of sight, which turns that joint toward
/// its limit. Without the controller's push (`limit_stiffness = 0`) the
/// joint comes within 2.6° of it and the supervisor warns; with it (the
/// default) the null space turns the other joints instead, the joint
/// stays more than the warning's 5° off, the tip as accurate, and four
/// processes give the trajectory of one.
#[test]
fn a_redundant_arm_keeps_a_joint_off_its_limit_through_its_null_space() {
    let dir = scratch("urdf-push");
    let narrow = |u: &str| {
        let at = u.find("name=\"panda_joint7\"").unwrap();
        let lim = at + u[at..].find("upper=\"2.8973\"").unwrap();
        format!("{}upper=\"1.1694\"{}", &u[..lim], &u[lim + 14..])
    };
    let roll = |s: &str| {
        s.replace(
            "pose_final = [0.85445, 0.2, 0.72, 0.0, 0.0, 15.0]",
            "pose_final = [0.85445, 0.0, 0.81841, 30.0, 0.0, 0.0]",
        )
    };
    let on = edited_robot(&dir, "panda.urdf", "panda-3pt", narrow, roll, "on");
    let off = edited_robot(
        &dir,
        "panda.urdf",
        "panda-3pt",
        narrow,
        |s| with_controller_key(&roll(s), "limit_stiffness = 0.0"),
        "off",
    );
    let warn = 5f64.to_radians();
    let (code, without, err) = sim_report(&dir, "off", &["--scenario", &off]);
    assert_eq!(code, Some(0), "{err}");
    let w = &without["monitor"]["joint_limits"]["first_warn"];
    assert_eq!(w["joint"], 7, "{without}");
    let m7 = |r: &serde_json::Value| r["joint_limit_margin"][6].as_f64().unwrap();
    assert!(m7(&without) < warn, "{}", without["joint_limit_margin"]);
    let (code, with, err) = sim_report(&dir, "on", &["--scenario", &on]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        with["monitor"]["joint_limits"]["first_warn"].is_null(),
        "{}",
        with["monitor"]
    );
    assert!(m7(&with) > warn, "{}", with["joint_limit_margin"]);
    assert_eq!(with["monitor"]["final_state"], "ok");
    // The push moves the arm along its self-motion, not the camera.
    let drift = |r: &serde_json::Value| r["self_motion"]["largest_drift_rad"].as_f64().unwrap();
    assert!(drift(&with) > 10.0 * drift(&without), "{with}");
    for r in [&with, &without] {
        assert!(
            r["tip_error_mm"]["steady_max"].as_f64().unwrap() < 1.0,
            "{}",
            r["tip_error_mm"]
        );
    }
    let (code, run, err) = run_vservo(&dir, "urdf-push", &["--scenario", &on]);
    assert_eq!(code, 0, "{err}");
    assert_stages_gone(&run);
    assert_eq!(run["trajectory_digest"], with["trajectory_digest"]);
    eprintln!(
        "joint 7's smallest margin: {:.3}° without the push, {:.3}° with; drift {:.4} / {:.4} rad",
        m7(&without).to_degrees(),
        m7(&with).to_degrees(),
        drift(&without),
        drift(&with)
    );
}

/// A UR5 whose base may turn at 0.06 rad/s, a little above what the servo
/// asks of it: without the controller's brake (`velocity_brake = 0`) the
/// joint passes 90 % of its limit and the supervisor warns; with it (the
/// default) the joint is slowed from 80 % on, no warning comes, and the
/// run completes, the tip some tenths of a millimetre further off while
/// it brakes.
#[test]
fn a_joint_near_its_velocity_limit_is_slowed_by_the_controller() {
    let dir = scratch("urdf-brake");
    let slow = |u: &str| {
        let at = u.find("velocity=\"3.15\"").unwrap();
        format!("{}velocity=\"0.06\"{}", &u[..at], &u[at + 15..])
    };
    let on = edited_robot(
        &dir,
        "ur5_robot.urdf",
        "ur5-3pt",
        slow,
        str::to_string,
        "on",
    );
    let off = edited_robot(
        &dir,
        "ur5_robot.urdf",
        "ur5-3pt",
        slow,
        |s| with_controller_key(s, "velocity_brake = 0.0"),
        "off",
    );
    let (code, without, err) = sim_report(&dir, "off", &["--scenario", &off]);
    assert_eq!(code, Some(0), "{err}");
    let fast = &without["monitor"]["joint_limits"]["first_fast"];
    assert_eq!(fast["joint"], 1, "{without}");
    assert!(fast["rate"].as_f64().unwrap() > 0.9 * 0.06, "{fast}");
    let (code, with, err) = sim_report(&dir, "on", &["--scenario", &on]);
    assert_eq!(code, Some(0), "{err}");
    let m = &with["monitor"];
    assert!(m["joint_limits"]["first_fast"].is_null(), "{m}");
    assert_eq!(m["final_state"], "ok", "{m}");
    let tip = |r: &serde_json::Value| r["tip_error_mm"]["steady_max"].as_f64().unwrap();
    assert!(tip(&with) > tip(&without), "braking costs tracking");
    eprintln!(
        "base at 0.06 rad/s: without the brake warned at {} s ({} rad/s); with it no warning, steady tip error {:.3} mm against {:.3}",
        fast["t_s"],
        fast["rate"],
        tip(&with),
        tip(&without)
    );
}
