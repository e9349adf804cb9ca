//! What a stage on another host needs, in every build: what a Zenoh
//! router refused, and whether a stage on the far end of a
//! network link is still there. Over Zenoh every stage declares a
//! liveliness token under its role; the supervisor watches them. A token goes away when its stage's session
//! closes or when the link to it stays silent past Zenoh's lease: a
//! process id on another host says nothing, this does. On the other
//! transports every stage shares the supervisor's host, and its pid is
//! watched instead; these calls then do nothing.

use anyhow::Result;

/// Whether `node`'s Zenoh links are TLS, and what this process's router
/// refused so far, by kind of message (plain and nothing without the
/// feature). The refusals are counted process-wide: they come through
/// the process's one tracing subscriber ([`crate::zenoh_acl`]).
pub fn zenoh_security(node: &crate::IpcNode) -> (bool, Vec<(&'static str, u64)>) {
    #[cfg(feature = "zenoh")]
    {
        let r = crate::zenoh_acl::refused();
        (
            node.zenoh_tls(),
            crate::zenoh_acl::REFUSED_KINDS
                .iter()
                .copied()
                .zip(r)
                .collect(),
        )
    }
    #[cfg(not(feature = "zenoh"))]
    {
        let _ = node;
        (false, Vec::new())
    }
}

/// The first refusal of each kind of message not told yet, word for word,
/// for the operator's log.
pub fn zenoh_refusals() -> Vec<String> {
    #[cfg(feature = "zenoh")]
    return crate::zenoh_acl::take_first_refusals();
    #[cfg(not(feature = "zenoh"))]
    Vec::new()
}

/// A stage's token: present while it is held.
pub struct PresenceToken {
    #[cfg(feature = "zenoh")]
    _token: Option<zenoh::liveliness::LivelinessToken>,
}

/// Declares this stage's presence as role `index` (0 plant, 1 vision, 2
/// controller) under `prefix`, over Zenoh; nothing on other transports.
pub fn announce(node: &crate::IpcNode, prefix: &str, index: usize) -> Result<PresenceToken> {
    #[cfg(feature = "zenoh")]
    if node.transport() == crate::Transport::Zenoh {
        use zenoh::Wait;
        let key = format!("{prefix}/{index}");
        let token = node
            .zenoh()?
            .session()
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(|e| anyhow::anyhow!("Zenoh liveliness token {key}: {e}"))?;
        return Ok(PresenceToken {
            _token: Some(token),
        });
    }
    let _ = (node, prefix, index);
    Ok(PresenceToken {
        #[cfg(feature = "zenoh")]
        _token: None,
    })
}

/// Per role: 0 never seen, 1 present, 2 gone.
#[cfg(feature = "zenoh")]
type RoleStates = std::sync::Arc<[std::sync::atomic::AtomicU8; 3]>;

#[cfg(feature = "zenoh")]
fn on_sample(state: &RoleStates, s: &zenoh::sample::Sample) {
    let i = s
        .key_expr()
        .as_str()
        .rsplit('/')
        .next()
        .and_then(|v| v.parse::<usize>().ok());
    if let Some(i) = i.filter(|i| *i < 3) {
        let v = match s.kind() {
            zenoh::sample::SampleKind::Put => 1,
            zenoh::sample::SampleKind::Delete => 2,
        };
        state[i].store(v, std::sync::atomic::Ordering::Release);
    }
}

/// The supervisor's watch of its stages' liveliness tokens, over Zenoh (on
/// another transport it sees nothing): each remote stage holds a clone, and
/// the watch ends when the last one is dropped.
#[derive(Clone, Default)]
pub struct Presence {
    #[cfg(feature = "zenoh")]
    state: RoleStates,
    #[cfg(feature = "zenoh")]
    _watcher: Option<std::sync::Arc<zenoh::pubsub::Subscriber<()>>>,
}

impl std::fmt::Debug for Presence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Presence").finish_non_exhaustive()
    }
}

impl Presence {
    /// True once the token of role `index` was seen and then went away (its
    /// session closed, or its link was silent past the lease).
    pub fn gone(&self, index: usize) -> bool {
        #[cfg(feature = "zenoh")]
        return self.state[index].load(std::sync::atomic::Ordering::Acquire) == 2;
        #[cfg(not(feature = "zenoh"))]
        {
            let _ = index;
            false
        }
    }
}

/// Starts watching the stages' tokens under `prefix` (the supervisor,
/// over Zenoh; nothing otherwise). Tokens already declared are reported
/// at once.
pub fn watch(node: &crate::IpcNode, prefix: &str) -> Result<Presence> {
    #[cfg(feature = "zenoh")]
    if node.transport() == crate::Transport::Zenoh {
        use zenoh::Wait;
        let state = RoleStates::default();
        let seen = state.clone();
        let sub = node
            .zenoh()?
            .session()
            .liveliness()
            .declare_subscriber(format!("{prefix}/*"))
            .history(true)
            .callback(move |s| on_sample(&seen, &s))
            .wait()
            .map_err(|e| anyhow::anyhow!("watching Zenoh liveliness under {prefix}: {e}"))?;
        return Ok(Presence {
            state,
            _watcher: Some(std::sync::Arc::new(sub)),
        });
    }
    let _ = (node, prefix);
    Ok(Presence::default())
}

/// Removes the names of the Zenoh shared-memory segments this process has
/// mapped, as it leaves: Zenoh's own clean-up at exit spares the segments
/// of the process that runs it, which are still in use then, and would
/// leave them in `/dev/shm` until the next Zenoh process starts. The
/// mappings stay valid until the process is gone; by then the peers of this
/// run, which mapped them too, have left. Nothing without the feature, or
/// when the process never used Zenoh's shared memory.
pub fn release_shared_memory() {
    #[cfg(feature = "zenoh")]
    {
        let Ok(maps) = std::fs::read_to_string("/proc/self/maps") else {
            return;
        };
        let mut seen = std::collections::BTreeSet::new();
        for path in maps.lines().filter_map(|l| l.split_whitespace().nth(5)) {
            if path.starts_with("/dev/shm/") && path.ends_with(".zenoh") && seen.insert(path) {
                let _ = std::fs::remove_file(path);
            }
        }
    }
}
