//! The one rule that turns a law's output into the Torque sample, for
//! every arm: saturation at the limits, and the last command held when the
//! law gave none.

use vservo_shm_types::{PlantState, Torque, padded};

/// The Torque sample for a law's output `raw` (None: the law gave none):
/// each joint clamped to its limit (≤ 0: none), `saturated` when any was.
/// Unusable inputs never become torque: an output that is missing or not
/// finite repeats `last`, the previous command, and is marked `held`.
/// The one rule for every arm; `last` becomes what is sent.
pub(crate) fn command(
    raw: Option<&[f64]>,
    limits: &[f64],
    last: &mut [f64],
    state: &PlantState,
    t_ctrl_ns: u64,
) -> Torque {
    let n = last.len();
    let (saturated, held) = match raw {
        Some(u) if u[..n].iter().all(|v| v.is_finite()) => {
            let mut sat = false;
            for ((t, &u), &lim) in last.iter_mut().zip(u).zip(limits) {
                let lim = if lim > 0.0 { lim } else { f64::INFINITY };
                *t = u.clamp(-lim, lim);
                sat |= *t != u;
            }
            (sat as u32, 0)
        }
        _ => (0, 1),
    };
    Torque {
        step: state.step,
        t_pub_ns: state.t_pub_ns,
        t_ctrl_ns,
        tau: padded(last),
        saturated,
        held,
        joints: n as u32,
        ..Torque::default()
    }
}
