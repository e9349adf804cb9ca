//! The Zenoh transport (cargo feature `zenoh`): the four-process loop over
//! Zenoh equals `sim`; realtime completes; a vision stage in a network
//! namespace of its own, joined to the host over a veth pair, runs the loop
//! with the others, and cutting its link ends the run in a safe hold.
//! Traffic stays on loopback and on the veth pair this test creates.

use std::process::{Command, Stdio};

use crate::support::{
    Bounded, event, instance, run_vservo, scratch, sim_digest, start_run, vservo, wait_bounded,
};

#[test]
fn lockstep_over_zenoh_equals_sim() {
    let dir = scratch("zenoh-lockstep");
    for sc in ["paper", "certified"] {
        let name = format!("zenoh-{sc}");
        let args = ["--scenario", sc, "--maneuver-time", "1"];
        let want = sim_digest(&dir, &name, &args);
        let mut run_args = args.to_vec();
        // Tests run side by side on two CPUs: no stall verdicts.
        run_args.extend(["--transport", "zenoh", "--stall-ms", "5000"]);
        let (code, v, err) = run_vservo(&dir, &name, &run_args);
        assert_eq!(code, 0, "{err}");
        assert_eq!(v["trajectory_digest"], want, "{sc} over Zenoh");
        assert_eq!(v["transport"], "zenoh", "{}", v["transport"]);
    }
}

#[test]
fn realtime_over_zenoh_completes_with_its_latency() {
    let dir = scratch("zenoh-realtime");
    // On two CPUs shared by four processes and Zenoh's threads a realtime
    // step over TCP misses often (p50 ≈ 0.9 ms here), and stale features can
    // cross the fault threshold: the test asks that the loop runs to its end
    // and times its hops, so the supervisor only raises the alarm.
    let src = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper.toml"),
    )
    .unwrap();
    let alarm = src.replacen(
        "policy = \"hold\"            #",
        "policy = \"alarm-only\"      #",
        1,
    );
    assert_ne!(alarm, src, "the paper scenario names its supervisor policy");
    let scenario = dir.join("paper-alarm.toml");
    std::fs::write(&scenario, alarm).unwrap();
    let scenario = scenario.to_str().unwrap();
    let (code, v, err) = run_vservo(
        &dir,
        "zenoh-rt",
        &[
            "--scenario",
            scenario,
            "--mode",
            "realtime",
            "--maneuver-time",
            "1",
            "--transport",
            "zenoh",
            // Two CPUs for four processes and Zenoh's own threads: the test
            // asks for completion, not for a tail.
            "--stall-ms",
            "2000",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(v["steps"], 3000, "{v}");
    let lat = &v["latency_us"];
    // How many torques come back within their period depends on the load.
    assert!(lat["count"].as_u64().unwrap() > 0, "{lat}");
    assert!(lat["p99"].as_f64().unwrap() > 0.0, "{lat}");
    assert!(v["deadline_misses"].is_u64(), "{}", v["deadline_misses"]);
}

/// A network namespace with one end of a veth pair, the other end on the
/// host: `host` and `guest` are the two addresses. Removed on drop (its
/// veth pair goes with it).
struct NetNs {
    name: String,
    host_if: String,
    host: String,
    guest: String,
}

fn ip(args: &[&str]) {
    let out = Command::new("ip")
        .args(args)
        .bounded_output()
        .expect("running ip (iproute2)");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

impl NetNs {
    fn new(tag: u32) -> NetNs {
        let id = std::process::id() % 10_000;
        let name = format!("vservo-{id}-{tag}");
        let (host_if, guest_if) = (format!("vzh{id}x{tag}"), format!("vzg{id}x{tag}"));
        let net = format!("10.{}.{}", 100 + tag, id % 250);
        let (host, guest) = (format!("{net}.1"), format!("{net}.2"));
        let _ = Command::new("ip")
            .args(["netns", "del", &name])
            .bounded_output();
        ip(&["netns", "add", &name]);
        let ns = NetNs {
            name,
            host_if,
            host,
            guest,
        };
        ip(&[
            "link",
            "add",
            &ns.host_if,
            "type",
            "veth",
            "peer",
            "name",
            &guest_if,
        ]);
        ip(&["link", "set", &guest_if, "netns", &ns.name]);
        ip(&[
            "addr",
            "add",
            &format!("{}/30", ns.host),
            "dev",
            &ns.host_if,
        ]);
        ip(&["link", "set", &ns.host_if, "up"]);
        let inside = |a: &[&str]| {
            let mut v = vec!["netns", "exec", &ns.name, "ip"];
            v.extend_from_slice(a);
            ip(&v);
        };
        inside(&["addr", "add", &format!("{}/30", ns.guest), "dev", &guest_if]);
        inside(&["link", "set", &guest_if, "up"]);
        inside(&["link", "set", "lo", "up"]);
        ns
    }

    /// A free TCP port on the host's end.
    fn host_endpoint(&self) -> String {
        let l = std::net::TcpListener::bind((self.host.as_str(), 0)).expect("a port on the veth");
        format!("tcp/{}:{}", self.host, l.local_addr().unwrap().port())
    }

    /// `vservo vision ...` inside the namespace, connecting to `endpoint`.
    fn vision(&self, inst: &str, endpoint: &str, args: &[&str]) -> std::process::Child {
        Command::new("ip")
            .args(["netns", "exec", &self.name])
            .arg(crate::support::vservo_bin())
            .args(["vision", "--instance", inst, "--transport", "zenoh"])
            .args(["--zenoh-connect", endpoint])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starting vision in the namespace")
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = Command::new("ip")
            .args(["netns", "del", &self.name])
            .bounded_output();
    }
}

/// `run`'s flags for a vision stage started elsewhere that joins over
/// Zenoh at `endpoint`, where the supervisor listens.
fn remote_vision(endpoint: &str) -> [&str; 6] {
    [
        "--transport",
        "zenoh",
        "--zenoh-listen",
        endpoint,
        "--external",
        "vision",
    ]
}

#[test]
fn a_vision_stage_in_another_network_namespace_runs_the_loop_and_a_cut_link_holds_the_arm() {
    let dir = scratch("zenoh-netns");
    let ns = NetNs::new(1);
    assert_ne!(ns.guest, ns.host);

    // The whole run, with vision on the far side of the veth pair.
    let name = "zenoh-netns";
    let inst = instance(name);
    let ep = ns.host_endpoint();
    let args = ["--scenario", "paper", "--maneuver-time", "1"];
    let mut vision = ns.vision(&inst, &ep, &[&args[..], &["--spin-us", "200"]].concat());
    let want = sim_digest(&dir, name, &args);
    let mut run_args = args.to_vec();
    run_args.extend(["--stall-ms", "5000"]);
    run_args.extend(remote_vision(&ep));
    let (code, v, err) = run_vservo(&dir, name, &run_args);
    let status = wait_bounded(&mut vision);
    assert_eq!(code, 0, "{err}");
    assert!(status.success(), "the namespaced vision left cleanly");
    assert_eq!(v["trajectory_digest"], want, "over the veth pair");
    let p = v["processes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["role"] == "vision")
        .unwrap();
    assert_eq!((&p["external"], &p["remote"]), (&true.into(), &true.into()));

    // The link cut mid-run: the router's lease on it runs out, the stage's
    // liveliness token goes, and the run ends in a safe hold.
    let inst = instance("zenoh-netns-cut");
    let ep = ns.host_endpoint();
    let mut vision = ns.vision(
        &inst,
        &ep,
        &[
            "--scenario",
            "certified",
            "--maneuver-time",
            "30",
            "--spin-us",
            "200",
        ],
    );
    let rep = dir.join("cut.json");
    let remote = remote_vision(&ep);
    let extra: Vec<&std::ffi::OsStr> = ["--scenario", "certified"]
        .iter()
        .chain(&remote)
        .chain(&["--report"])
        .map(|s| s.as_ref())
        .chain([rep.as_os_str()])
        .collect();
    let mut run = start_run("lockstep", &inst, &extra);
    ip(&["link", "set", &ns.host_if, "down"]);
    let status = wait_bounded(&mut run.child);
    let _ = vision.kill();
    let _ = wait_bounded(&mut vision);
    assert_eq!(status.code(), Some(3), "a lost link ends in a safe hold");
    let v = crate::support::report(&rep);
    let lost = event(&v, "link_lost");
    assert_eq!(lost["stage"], "vision");
    assert!(lost["lease_ms"].as_u64().unwrap() > 0);
    let hold = &v["monitor"]["hold"];
    assert!(
        hold["reason"]
            .as_str()
            .unwrap()
            .contains("network link to a stage was lost"),
        "{hold}"
    );
    assert!(
        v["error"]
            .as_str()
            .unwrap()
            .contains("Zenoh link to stage vision"),
        "{}",
        v["error"]
    );
}

#[test]
fn zenoh_endpoints_are_checked_before_anything_starts() {
    for (args, says) in [
        (
            &["--transport", "zenoh", "--zenoh-listen", "tcp/nohost"][..],
            "--zenoh-listen: expected tcp/HOST:PORT",
        ),
        (
            &["--zenoh-connect", "tcp/127.0.0.1:7447"][..],
            "--zenoh-connect: only with --transport zenoh",
        ),
    ] {
        let out = vservo()
            .arg("run")
            .args(args)
            .args(["--instance", &instance("zenoh-bad")])
            .bounded_output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{err}");
    }
    let out = vservo()
        .args(["vision", "--instance", &instance("zenoh-bad-stage")])
        .args(["--transport", "zenoh"])
        .bounded_output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--zenoh-connect"));
}
