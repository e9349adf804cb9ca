//! Who may say what on a run's Zenoh links: mutual TLS (every process shows
//! a certificate signed by the run's CA) and, on the supervisor's router,
//! access control keyed by the certificate's common name. A stage's
//! certificate names its role (`plant`, `vision` or `controller`): it may
//! put only that role's services and its hello, and receive only its
//! inputs and the supervisor's services. The certificate the supervisor
//! holds (any other common name) is the run's own: the stages it spawns on
//! its host show it, and may do everything under the run's prefix. Any
//! other certificate of the CA is refused everything.
//!
//! Zenoh drops a refused message inside its router and says so only at
//! its `trace` level; [`RefusalCounter`] is the `tracing` layer that counts
//! those verdicts for the report (it tells the allowed ones apart by their
//! call site after the first of each, and formats nothing for them). It
//! counts the messages Zenoh judges by its per-link cache, which is how it
//! judges those of declared publishers and subscribers, Zenoh's usual way
//! to send; a message it judges afresh (a `put` on a key expression the
//! client never declared) is refused the same, uncounted. A client's own
//! session seldom sends what the router refuses: Zenoh's write-side
//! filtering stops a declared publisher once the router has shown it no
//! subscriber, and the access control hides those it may not reach.

use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use anyhow::{Context, Result, anyhow};
use tracing::Subscriber;
use tracing_subscriber::layer::{Context as LayerContext, Layer};

use crate::links::TlsFiles;

/// The target of Zenoh's access-control verdicts.
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// The services (relative to `vservo/<instance>/`) a role puts, and those
/// it reads, and the index of its liveliness token.
struct RoleRights {
    role: &'static str,
    puts: &'static [&'static str],
    reads: &'static [&'static str],
    alive: usize,
}

const ROLES: [RoleRights; 3] = [
    RoleRights {
        role: "plant",
        puts: &[
            "plant/state",
            "plant/truth",
            "camera/frame",
            "camera/recorded",
            "hello",
        ],
        reads: &["controller/torque", "supervisor/*"],
        alive: 0,
    },
    RoleRights {
        role: "vision",
        puts: &["vision/features", "hello"],
        reads: &["camera/frame", "supervisor/*"],
        alive: 1,
    },
    RoleRights {
        role: "controller",
        puts: &["controller/torque", "hello"],
        reads: &[
            "vision/features",
            "plant/state",
            "plant/truth",
            "supervisor/*",
        ],
        alive: 2,
    },
];

/// The common name of the first certificate in the PEM file `path`.
pub fn common_name(path: &std::path::Path) -> Result<String> {
    let pem = read_pem(path)?;
    let (_, p) = x509_parser::pem::parse_x509_pem(&pem)
        .map_err(|e| anyhow!("{}: not a PEM certificate: {e}", path.display()))?;
    let cert = p
        .parse_x509()
        .map_err(|e| anyhow!("{}: not an X.509 certificate: {e}", path.display()))?;
    let cn = cert
        .subject()
        .iter_common_name()
        .next()
        .and_then(|c| c.as_str().ok())
        .ok_or_else(|| anyhow!("{}: the certificate has no common name", path.display()))?;
    Ok(cn.to_string())
}

/// A certificate is small: more than this is not one.
const MAX_PEM_BYTES: u64 = 1 << 20;

fn read_pem(path: &std::path::Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    if !f.metadata()?.is_file() {
        return Err(anyhow!("{}: expected a regular PEM file", path.display()));
    }
    let mut v = Vec::new();
    f.take(MAX_PEM_BYTES + 1).read_to_end(&mut v)?;
    if v.len() as u64 > MAX_PEM_BYTES {
        return Err(anyhow!(
            "{}: more than {MAX_PEM_BYTES} bytes, expected a PEM file",
            path.display()
        ));
    }
    Ok(v)
}

/// The TLS part of a Zenoh configuration: the CA every peer's certificate
/// must chain to (client certificates required), and this process's own
/// certificate and key for both ends of a link.
pub fn tls_json(t: &TlsFiles) -> Vec<(&'static str, String)> {
    let s = |p: &std::path::Path| format!("{:?}", p.display().to_string());
    vec![
        ("transport/link/tls/root_ca_certificate", s(&t.ca)),
        ("transport/link/tls/listen_certificate", s(&t.cert)),
        ("transport/link/tls/listen_private_key", s(&t.key)),
        ("transport/link/tls/connect_certificate", s(&t.cert)),
        ("transport/link/tls/connect_private_key", s(&t.key)),
        ("transport/link/tls/enable_mtls", "true".into()),
        ("transport/link/tls/verify_name_on_connect", "true".into()),
    ]
}

/// The router's access control for the run `instance`, whose own
/// certificate's common name is `run_cn`: deny by default, each role what
/// [`ROLES`] gives it, the run's certificate everything under the prefix.
/// Every link also matches a subject without rights, so that a message of
/// a certificate no subject names is judged (and so counted) rather than
/// denied unseen.
pub fn acl_json(instance: &str, run_cn: &str) -> String {
    let p = format!("vservo/{instance}");
    let keys = |l: &[&str]| -> String {
        let v: Vec<String> = l
            .iter()
            .map(|k| format!("{:?}", format!("{p}/{k}")))
            .collect();
        format!("[{}]", v.join(","))
    };
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let rule = |id: &str, keys: String, messages: &str, flows: &str| {
        format!(
            r#"{{"id":"{id}","permission":"allow","flows":{flows},"messages":{messages},"key_exprs":{keys}}}"#
        )
    };
    for r in &ROLES {
        let id = r.role;
        let alive = format!("alive/{}", r.alive);
        rules.push(rule(
            &format!("{id}-puts"),
            keys(r.puts),
            r#"["put"]"#,
            r#"["ingress"]"#,
        ));
        rules.push(rule(
            &format!("{id}-reads"),
            keys(r.reads),
            r#"["put"]"#,
            r#"["egress"]"#,
        ));
        // Declarations carry no data: a role may declare and learn the
        // subscribers of what it puts and what it reads.
        let mut declared: Vec<&str> = r.puts.to_vec();
        declared.extend_from_slice(r.reads);
        rules.push(rule(
            &format!("{id}-declares"),
            keys(&declared),
            r#"["declare_subscriber"]"#,
            r#"["ingress","egress"]"#,
        ));
        rules.push(rule(
            &format!("{id}-alive"),
            keys(&[alive.as_str()]),
            r#"["liveliness_token"]"#,
            r#"["ingress"]"#,
        ));
        subjects.push(format!(r#"{{"id":"{id}","cert_common_names":["{id}"]}}"#));
        policies.push(format!(
            r#"{{"subjects":["{id}"],"rules":["{id}-puts","{id}-reads","{id}-declares","{id}-alive"]}}"#
        ));
    }
    let all = r#"["put","delete","declare_subscriber","query","declare_queryable","reply","liveliness_token","declare_liveliness_subscriber","liveliness_query"]"#;
    rules.push(rule(
        "run-all",
        format!("[{:?},{:?}]", p, format!("{p}/**")),
        all,
        r#"["ingress","egress"]"#,
    ));
    subjects.push(format!(
        r#"{{"id":"run","cert_common_names":[{run_cn:?}]}}"#
    ));
    policies.push(r#"{"subjects":["run"],"rules":["run-all"]}"#.to_string());
    subjects.push(r#"{"id":"any-link","link_protocols":["quic","tls","tcp","udp"]}"#.to_string());
    format!(
        r#"{{"enabled":true,"default_permission":"deny","rules":[{}],"subjects":[{}],"policies":[{}]}}"#,
        rules.join(","),
        subjects.join(","),
        policies.join(",")
    )
}

/// The kinds of message a refusal names, in the order the report lists
/// them; anything else is counted as `other`.
pub const REFUSED_KINDS: [&str; 6] = [
    "put",
    "declare_subscriber",
    "liveliness_token",
    "query",
    "declare_liveliness_subscriber",
    "other",
];

static REFUSED: [AtomicU64; 6] = [const { AtomicU64::new(0) }; 6];
/// The first refusal of each kind, word for word, for the operator's log.
static FIRST: Mutex<[Option<String>; 6]> = Mutex::new([const { None }; 6]);

/// Call sites seen: (address, 1 allow or 2 deny). A handful exist; the
/// table is looked up without a lock.
static SITES: [(AtomicUsize, AtomicUsize); 32] =
    [const { (AtomicUsize::new(0), AtomicUsize::new(0)) }; 32];

/// Refusals so far, by [`REFUSED_KINDS`].
pub fn refused() -> [u64; 6] {
    std::array::from_fn(|i| REFUSED[i].load(Ordering::Relaxed))
}

/// The first refusal of each kind not yet taken.
pub fn take_first_refusals() -> Vec<String> {
    let mut g = FIRST.lock().unwrap_or_else(|e| e.into_inner());
    g.iter_mut().filter_map(Option::take).collect()
}

/// Counts Zenoh's access-control refusals (see the module's text).
pub struct RefusalCounter;

/// A message's first bytes, written without allocating.
struct Head {
    buf: [u8; 512],
    len: usize,
}

impl std::fmt::Write for Head {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        let n = s.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

impl Head {
    fn text(&self) -> &str {
        match std::str::from_utf8(&self.buf[..self.len]) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&self.buf[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

struct Message<'a>(&'a mut Head);

impl tracing::field::Visit for Message<'_> {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

fn site_class(addr: usize) -> Option<usize> {
    SITES
        .iter()
        .find(|(a, _)| a.load(Ordering::Acquire) == addr)
        .map(|(_, c)| c.load(Ordering::Acquire))
}

fn remember_site(addr: usize, class: usize) {
    for (a, c) in &SITES {
        if a.compare_exchange(0, addr, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
        {
            c.store(class, Ordering::Release);
            return;
        }
    }
}

impl<S: Subscriber> Layer<S> for RefusalCounter {
    fn on_event(&self, event: &tracing::Event<'_>, _ctx: LayerContext<'_, S>) {
        let addr = event.metadata().callsite().0 as *const dyn tracing::callsite::Callsite
            as *const () as usize;
        if site_class(addr) == Some(1) {
            return;
        }
        let mut head = Head {
            buf: [0; 512],
            len: 0,
        };
        event.record(&mut Message(&mut head));
        let text = head.text();
        // The final verdict on one message: Zenoh judges each (key, kind)
        // once per link, subject by subject (those verdicts are not final,
        // another subject may allow), and then each message by the cached
        // result.
        let deny =
            text.starts_with("Using cached result:") && text.contains(" is unauthorized to ");
        if site_class(addr).is_none() {
            remember_site(addr, if deny { 2 } else { 1 });
        }
        if !deny {
            return;
        }
        let what = text
            .split_once("unauthorized to ")
            .map_or("", |(_, r)| r)
            .to_ascii_lowercase();
        let kind = if what.starts_with("put") {
            0
        } else if what.starts_with("declare subscriber") {
            1
        } else if what.starts_with("liveliness token") {
            2
        } else if what.starts_with("query") {
            3
        } else if what.starts_with("declare liveliness subscriber") {
            4
        } else {
            5
        };
        if REFUSED[kind].fetch_add(1, Ordering::Relaxed) == 0 {
            let mut g = FIRST.lock().unwrap_or_else(|e| e.into_inner());
            g[kind] = Some(text.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_acl_is_a_zenoh_configuration() {
        let mut c = zenoh::Config::default();
        c.insert_json5("access_control", &acl_json("t1", "host-a"))
            .expect("zenoh takes the access control");
        let s = acl_json("t1", "host-a");
        assert!(s.contains(r#""vservo/t1/controller/torque""#));
        assert!(s.contains(r#""cert_common_names":["vision"]"#));
    }
}
