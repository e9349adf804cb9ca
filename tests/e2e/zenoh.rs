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

    /// `vservo vision ...` inside the namespace, connecting to `endpoint`
    /// over a plain link (`--zenoh-insecure`).
    fn vision(&self, inst: &str, endpoint: &str, args: &[&str]) -> std::process::Child {
        self.stage(
            "vision",
            inst,
            endpoint,
            &[args, &["--zenoh-insecure"]].concat(),
        )
    }

    /// `vservo ROLE ...` inside the namespace, connecting to `endpoint`.
    fn stage(&self, role: &str, inst: &str, endpoint: &str, args: &[&str]) -> std::process::Child {
        Command::new("ip")
            .args(["netns", "exec", &self.name])
            .arg(crate::support::vservo_bin())
            .args([role, "--instance", inst, "--transport", "zenoh"])
            .args(["--zenoh-connect", endpoint])
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starting a stage in the namespace")
    }

    /// A free UDP port on the host's end, as a QUIC endpoint.
    fn host_quic_endpoint(&self) -> String {
        let s = std::net::UdpSocket::bind((self.host.as_str(), 0)).expect("a port on the veth");
        format!("quic/{}:{}", self.host, s.local_addr().unwrap().port())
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
fn remote_vision(endpoint: &str) -> [&str; 7] {
    [
        "--transport",
        "zenoh",
        "--zenoh-listen",
        endpoint,
        "--zenoh-insecure",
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
    let dir = scratch("zenoh-bad");
    let certs = Certs::new(&dir);
    let (cert, key) = certs.issue("run", "cell-supervisor", "IP:127.0.0.1");
    let (ca, cert, key) = (
        certs.ca(),
        cert.display().to_string(),
        key.display().to_string(),
    );
    let tls = [
        "--zenoh-tls-ca",
        &ca,
        "--zenoh-tls-cert",
        &cert,
        "--zenoh-tls-key",
        &key,
    ];
    let with_tls = |a: &[&'static str]| -> Vec<String> {
        a.iter()
            .map(|s| s.to_string())
            .chain(tls.iter().map(|s| s.to_string()))
            .collect()
    };
    let owned = |a: &[&str]| -> Vec<String> { a.iter().map(|s| s.to_string()).collect() };
    for (args, says) in [
        // A plain link off the host only when asked for by name.
        (
            owned(&["--transport", "zenoh", "--zenoh-listen", "tcp/0.0.0.0:7448"]),
            "--zenoh-listen tcp/0.0.0.0:7448: a plain tcp link off this host",
        ),
        (
            owned(&["--transport", "zenoh", "--zenoh-listen", "tcp/0.0.0.0:7448"]),
            "or say --zenoh-insecure",
        ),
        (
            owned(&[
                "--transport",
                "zenoh",
                "--zenoh-connect",
                "udp/10.1.2.3:7448",
            ]),
            "--zenoh-connect udp/10.1.2.3:7448: a plain udp link",
        ),
        // Zenoh's tls/ link is not used; QUIC is the mutual-TLS link.
        (
            with_tls(&[
                "--transport",
                "zenoh",
                "--zenoh-listen",
                "tls/127.0.0.1:7448",
            ]),
            "use quic/HOST:PORT",
        ),
        (
            owned(&[
                "--transport",
                "zenoh",
                "--zenoh-listen",
                "quic/127.0.0.1:7448",
            ]),
            "needs --zenoh-tls-ca, --zenoh-tls-cert and --zenoh-tls-key",
        ),
        (
            with_tls(&[
                "--transport",
                "zenoh",
                "--zenoh-listen",
                "tcp/127.0.0.1:7448",
            ]),
            "every endpoint is quic/HOST:PORT",
        ),
        (
            owned(&["--transport", "zenoh", "--zenoh-tls-ca", &ca]),
            "--zenoh-tls-cert, --zenoh-tls-key: expected with the other TLS files",
        ),
        (
            owned(&[
                "--transport",
                "zenoh",
                "--zenoh-tls-ca",
                "/dev/null",
                "--zenoh-tls-cert",
                &cert,
                "--zenoh-tls-key",
                &key,
            ]),
            "--zenoh-tls-ca: expected a PEM file, got `/dev/null`",
        ),
        (
            owned(&["--zenoh-insecure"]),
            "--zenoh-insecure: only with --transport zenoh",
        ),
        (
            owned(&["--transport", "zenoh", "--zenoh-listen", "tcp/nohost"]),
            "--zenoh-listen: expected quic/HOST:PORT, tcp/HOST:PORT",
        ),
        (
            owned(&["--zenoh-connect", "tcp/127.0.0.1:7447"]),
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

/// A CA and certificates made by `scripts/zenoh-certs`, the openssl
/// commands docs/zenoh.md gives, in a folder of the test's own.
struct Certs {
    dir: std::path::PathBuf,
}

impl Certs {
    fn new(dir: &std::path::Path) -> Certs {
        let c = Certs {
            dir: dir.join(format!("certs-{}", std::process::id())),
        };
        c.script(&["ca"]);
        c
    }

    fn script(&self, args: &[&str]) {
        let out = Command::new(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/zenoh-certs"),
        )
        .arg(&self.dir)
        .args(args)
        .bounded_output()
        .expect("running scripts/zenoh-certs (openssl)");
        assert!(
            out.status.success(),
            "zenoh-certs {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    fn ca(&self) -> String {
        self.dir.join("ca.pem").display().to_string()
    }

    /// A certificate `name` for common name `cn` and addresses `sans`:
    /// (certificate, key).
    fn issue(&self, name: &str, cn: &str, sans: &str) -> (std::path::PathBuf, std::path::PathBuf) {
        self.script(&["cert", name, cn, sans]);
        (
            self.dir.join(format!("{name}.pem")),
            self.dir.join(format!("{name}.key")),
        )
    }

    /// The three `--zenoh-tls-*` flags for certificate `name`.
    fn flags(&self, name: &str) -> Vec<String> {
        let d = |f: String| self.dir.join(f).display().to_string();
        vec![
            "--zenoh-tls-ca".into(),
            self.ca(),
            "--zenoh-tls-cert".into(),
            d(format!("{name}.pem")),
            "--zenoh-tls-key".into(),
            d(format!("{name}.key")),
        ]
    }
}

/// The 16 bytes of τ1, τ2 of every torque in a recording: what a sample
/// of `controller/torque` carries in clear at its offset 32. A zero torque
/// (before the first features) is 16 zero bytes, found in any capture, so
/// it is left out.
fn torque_bytes(recording: &std::path::Path) -> Vec<[u8; 16]> {
    crate::support::messages(recording)
        .into_iter()
        .filter(|(t, _, _)| t == "/vservo/controller/torque")
        .filter_map(|(_, _, d)| {
            let v: serde_json::Value = serde_json::from_slice(&d).unwrap();
            let (a, b) = (v["tau"][0].as_f64()?, v["tau"][1].as_f64()?);
            if a == 0.0 && b == 0.0 {
                return None;
            }
            let mut n = [0u8; 16];
            n[..8].copy_from_slice(&a.to_le_bytes());
            n[8..].copy_from_slice(&b.to_le_bytes());
            Some(n)
        })
        .collect()
}

/// How many of `needles` occur in `hay`.
fn found(hay: &[u8], needles: &[[u8; 16]]) -> usize {
    needles
        .iter()
        .filter(|n| hay.windows(16).any(|w| w == &n[..]))
        .count()
}

/// A capture of every frame on `interface` while it lives (stdin closed:
/// it stops and says how many frames it took).
struct Capture {
    child: std::process::Child,
    out: std::path::PathBuf,
}

impl Capture {
    fn start(interface: &str, out: std::path::PathBuf) -> Capture {
        use std::io::BufRead;
        let mut child = Command::new("python3")
            .arg(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/e2e/py/capture.py"))
            .args(["--interface", interface, "--out"])
            .arg(&out)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("starting the capture");
        let mut ready = String::new();
        std::io::BufReader::new(child.stdout.as_mut().unwrap())
            .read_line(&mut ready)
            .unwrap();
        assert_eq!(ready.trim(), "ready", "the capture started");
        Capture { child, out }
    }

    /// Stops the capture; its bytes.
    fn stop(mut self) -> Vec<u8> {
        drop(self.child.stdin.take());
        assert!(wait_bounded(&mut self.child).success(), "the capture");
        std::fs::read(&self.out).unwrap()
    }
}

/// Mutual TLS over QUIC to a controller in another network namespace
/// (issue 29): the lockstep run equals `sim` bit for bit, the report says
/// the links were TLS, and a capture on the veth holds none of the run's
/// torques — while the same run over plain TCP (`--zenoh-insecure`) shows
/// them on the wire, so the capture would see them if they were there.
#[test]
fn a_controller_over_mutual_tls_in_another_namespace_runs_the_loop_and_hides_its_torques() {
    let dir = scratch("zenoh-tls-netns");
    let ns = NetNs::new(2);
    let certs = Certs::new(&dir);
    certs.issue(
        "run",
        "cell-supervisor",
        &format!("IP:127.0.0.1,IP:{}", ns.host),
    );
    certs.issue("controller", "controller", &format!("IP:{}", ns.guest));
    let args = ["--scenario", "paper", "--maneuver-time", "1"];
    let want = sim_digest(&dir, "tls-netns", &args);
    let mut seen = Vec::new();
    for (tag, ep, insecure) in [
        ("quic", ns.host_quic_endpoint(), false),
        ("tcp", ns.host_endpoint(), true),
    ] {
        let name = format!("tls-netns-{tag}");
        let inst = instance(&name);
        let (run_sec, stage_sec) = if insecure {
            (
                vec!["--zenoh-insecure".to_string()],
                vec!["--zenoh-insecure".to_string()],
            )
        } else {
            (certs.flags("run"), certs.flags("controller"))
        };
        let stage_args: Vec<&str> = args
            .iter()
            .copied()
            .chain(stage_sec.iter().map(String::as_str))
            .collect();
        let capture = Capture::start(&ns.host_if, dir.join(format!("{tag}.cap")));
        let mut controller = ns.stage("controller", &inst, &ep, &stage_args);
        let rec = dir.join(format!("{tag}.mcap"));
        let rec_s = rec.display().to_string();
        let mut run_args: Vec<&str> = args.to_vec();
        run_args.extend(["--transport", "zenoh", "--zenoh-listen", &ep]);
        run_args.extend([
            "--external",
            "controller",
            "--stall-ms",
            "5000",
            "--record",
            &rec_s,
        ]);
        run_args.extend(run_sec.iter().map(String::as_str));
        let (code, v, err) = run_vservo(&dir, &name, &run_args);
        let status = wait_bounded(&mut controller);
        let wire = capture.stop();
        assert_eq!(code, 0, "{tag}: {err}");
        assert!(
            status.success(),
            "{tag}: the namespaced controller left cleanly"
        );
        assert_eq!(v["trajectory_digest"], want, "{tag}: over the veth pair");
        assert_eq!(v["zenoh"]["tls"], !insecure, "{tag}: {}", v["zenoh"]);
        let torques = torque_bytes(&rec);
        assert!(
            torques.len() > 900,
            "{tag}: {} torques recorded",
            torques.len()
        );
        seen.push((tag, found(&wire, &torques), torques.len(), wire.len()));
    }
    eprintln!("torques seen on the wire (link, found, of, bytes captured): {seen:?}");
    assert_eq!(seen[0].1, 0, "no torque in clear over QUIC: {seen:?}");
    assert!(
        seen[1].1 > seen[1].2 / 2,
        "over plain TCP they are there: {seen:?}"
    );
}

/// Clients that are not the run's, over loopback (issue 29): one with no
/// certificate and one with a certificate of another CA are not let in;
/// one with a valid vision certificate connects but may neither put a
/// torque nor read the plant's state, and the router counts what it
/// refused. The run completes and equals `sim` bit for bit.
#[test]
fn clients_without_the_run_s_certificates_are_kept_out_and_a_stage_s_puts_only_its_own() {
    let dir = scratch("zenoh-intruders");
    let certs = Certs::new(&dir);
    certs.issue("run", "cell-supervisor", "IP:127.0.0.1");
    let (vcert, vkey) = certs.issue("vision", "vision", "IP:127.0.0.1");
    let other = Certs {
        dir: dir.join(format!("other-{}", std::process::id())),
    };
    other.script(&["ca"]);
    let (ocert, okey) = other.issue("vision", "vision", "IP:127.0.0.1");
    let py = crate::support::python_venv("py-zenoh", &["eclipse-zenoh==1.10.2"]);
    let intruder = |inst: &str, ep: &str, id: Option<(&std::path::Path, &std::path::Path)>| {
        let mut c = Command::new(&py);
        c.arg(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/e2e/py/zenoh_intruder.py"),
        )
        .args(["--endpoint", ep, "--instance", inst, "--ca", &certs.ca()])
        // Long enough to overlap the run's start on a loaded machine; it
        // ends when the run's router goes.
        .args(["--seconds", "10"]);
        if let Some((cert, key)) = id {
            c.arg("--cert").arg(cert).arg("--key").arg(key);
        }
        let out = c.bounded_output().expect("running the intruder");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let last = String::from_utf8_lossy(&out.stdout)
            .lines()
            .last()
            .unwrap_or_default()
            .to_string();
        serde_json::from_str::<serde_json::Value>(&last).expect("the intruder's JSON")
    };
    let inst = instance("zenoh-intruders");
    let ep = vservo_ipc::free_loopback_quic_endpoint().unwrap();
    let rep = dir.join("intruders.json");
    let flags = certs.flags("run");
    let head = ["--transport", "zenoh", "--zenoh-listen", &ep, "--report"];
    let extra: Vec<&std::ffi::OsStr> = head
        .iter()
        .map(|s| s.as_ref())
        .chain([rep.as_os_str()])
        .chain(flags.iter().map(|s| s.as_ref()))
        .collect();
    let mut run = crate::support::start_run_for("lockstep", "10", &inst, &extra);
    let (none, foreign, vision) = std::thread::scope(|s| {
        let none = s.spawn(|| intruder(&inst, &ep, None));
        let foreign = s.spawn(|| intruder(&inst, &ep, Some((&ocert, &okey))));
        let vision = s.spawn(|| intruder(&inst, &ep, Some((&vcert, &vkey))));
        (
            none.join().unwrap(),
            foreign.join().unwrap(),
            vision.join().unwrap(),
        )
    });
    let status = wait_bounded(&mut run.child);
    let v = crate::support::report(&rep);
    eprintln!(
        "no certificate: {none}\nanother CA: {foreign}\nvision's: {vision}\nrefused: {}",
        v["zenoh"]
    );
    assert_eq!(none["connected"], false, "{none}");
    assert_eq!(foreign["connected"], false, "{foreign}");
    assert_eq!(vision["connected"], true, "{vision}");
    assert!(vision["put"].as_u64().unwrap() > 0, "{vision}");
    assert_eq!(
        vision["read"], 0,
        "a vision certificate reads no plant state: {vision}"
    );
    assert_eq!(status.code(), Some(0), "{}", v["error"]);
    assert_eq!(v["zenoh"]["tls"], true);
    assert!(
        v["zenoh"]["refused"]["put"].as_u64().unwrap_or(0) > 0,
        "{}",
        v["zenoh"]
    );
    assert!(
        v["zenoh"]["refused"]["declare_subscriber"]
            .as_u64()
            .unwrap_or(0)
            > 0,
        "{}",
        v["zenoh"]
    );
    let want = sim_digest(&dir, "zenoh-intruders", &["--maneuver-time", "10"]);
    assert_eq!(v["trajectory_digest"], want);
}
