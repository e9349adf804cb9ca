//! The process shells of the three stages: each opens its ports, tells the
//! supervisor it is ready, then moves samples between the transport and its
//! plain core until told to stop. Nothing here computes the loop's physics.

pub mod controller;
pub mod plant;
pub mod vision;

/// The scenario fingerprint a plant or vision stage sends in its hello:
/// FNV-1a of the scenario's canonical TOML (every override applied).
pub fn scenario_fingerprint(sc: &vservo_model::Scenario) -> u64 {
    vservo_shm_types::fnv1a(sc.to_toml().as_bytes())
}

/// The controller's: the scenario's TOML and the law it runs, which
/// `run --law` sets outside the scenario.
pub fn controller_fingerprint(sc: &vservo_model::Scenario, law: vservo_model::Law) -> u64 {
    controller_fingerprint_named(sc, law.name())
}

/// The law a controller's hello declares when it runs one of its own, not
/// one of vservo's (docs/wire.md, the handshake).
pub const EXTERNAL_LAW: &str = "external";

/// The fingerprint of a controller that runs the law `name`: one of
/// vservo's, or [`EXTERNAL_LAW`].
pub fn controller_fingerprint_named(sc: &vservo_model::Scenario, name: &str) -> u64 {
    vservo_shm_types::fnv1a(format!("{}law = {name:?}\n", sc.to_toml()).as_bytes())
}
