//! One `[[arm.links]]` entry of a scenario: a joint and its link, as
//! written in TOML (`serial_scenario` turns it into a [`crate::serial::DhLink`]).

use serde::Deserialize;

/// A joint's kind as written in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum JointName {
    /// Rotates about z of the previous frame.
    #[default]
    Revolute,
    /// Slides along z of the previous frame.
    Prismatic,
}

/// One joint and the link after it, `[[arm.links]]`: standard DH
/// parameters, A_i = Rz(θ) Tz(d) Tx(a) Rx(α), and the link's inertia.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// `revolute` (default) or `prismatic`.
    pub joint: JointName,
    /// Link length a (m).
    pub a: f64,
    /// Link twist α (deg).
    pub alpha_deg: f64,
    /// Link offset d (m; the fixed part for a revolute joint).
    pub d: f64,
    /// Joint offset added to q (deg for a revolute joint, m for a prismatic one).
    pub offset: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link's frame (m).
    #[serde(deserialize_with = "crate::exact::exact")]
    pub com: [f64; 3],
    /// Inertia about the centre of mass in the link's frame (kg m²):
    /// I_xx, I_yy, I_zz, I_xy, I_yz, I_xz.
    #[serde(deserialize_with = "crate::exact::exact")]
    pub inertia: [f64; 6],
    /// Motor inertia reflected through the gears, J_m G² (kg m²), on M's diagonal.
    pub armature: f64,
    /// Viscous friction (N m s/rad, or N s/m for a prismatic joint).
    pub friction: f64,
    /// This joint's torque limit (N m; 0: `arm.torque_limit`).
    pub torque_limit: f64,
    /// Position limits [lower, upper] (deg for a revolute joint, m for a
    /// prismatic one); absent: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::exact::opt_exact")]
    pub limits: Option<[f64; 2]>,
    /// Velocity limit (deg/s, or m/s for a prismatic joint; 0: none).
    pub velocity_limit: f64,
}
