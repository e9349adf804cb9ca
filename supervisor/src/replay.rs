//! `vservo replay`: the recorded PlantState, Features and GroundTruth of a
//! run fed, step by step, to a fresh controller and monitor. With the
//! recording's own scenario and law, every torque and every supervisor
//! status must come out equal to the recorded ones, bit for bit (the JSON
//! channels hold every f64 in its shortest round-trip form, so they read
//! back exact). With another law or scenario it is a what-if, open loop: the
//! torques that law would have sent on the recorded states, which the arm
//! never received.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Result, anyhow};
use serde::Deserialize;
use serde_json::{Value, json};
use vservo_controller::Controller;
use vservo_model::scenario::Hop;
use vservo_model::{Law, Scenario};
use vservo_runtime::Observer;
use vservo_runtime::fault::FaultPlan;
use vservo_shm_types::{Features, GroundTruth, PlantState, SupervisorStatus, Torque};

use crate::record::NotMcap;

/// What to replay.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Another law than the recording's (a what-if).
    pub law: Option<Law>,
    /// Another scenario than the recording's (a what-if).
    pub scenario: Option<Scenario>,
    /// `--verify`: a bit-for-bit check, refused up front for a realtime
    /// recording.
    pub verify: bool,
}

/// A difference between the replayed and the recorded outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Difference {
    /// The step.
    pub step: u64,
    /// `torque` or `status`.
    pub what: &'static str,
    /// The recorded value (JSON).
    pub recorded: Value,
    /// The replayed value (JSON).
    pub replayed: Value,
}

/// The outcome of a replay.
#[derive(Debug, Clone)]
pub struct ReplayOutcome {
    /// The replay's JSON report.
    pub report: Value,
    /// The first step whose outputs differ.
    pub first_difference: Option<Difference>,
    /// Whether the recording's own scenario and law were used (a
    /// verification, not a what-if).
    pub same_inputs: bool,
}

#[derive(Default)]
struct Step {
    state: Option<PlantState>,
    truth: Option<GroundTruth>,
    features: Option<Features>,
    torque: Option<Torque>,
    status: Option<SupervisorStatus>,
}

/// A JSON number that may have been written as null (not finite).
fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// A recorded array, padded with zeros to the wire's size (a null entry,
/// a number that was not finite, is NaN).
fn arr<const N: usize>(v: &Value) -> [f64; N] {
    let mut out = [0.0; N];
    if let Some(a) = v.as_array() {
        for (o, x) in out.iter_mut().zip(a) {
            *o = f(x);
        }
    }
    out
}

/// The length of a recorded array.
fn len(v: &Value) -> u32 {
    v.as_array().map_or(0, |a| a.len() as u32)
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

fn state_of(v: &Value) -> PlantState {
    PlantState {
        step: u(&v["step"]),
        t_pub_ns: u(&v["t_pub_ns"]),
        sim_time: f(&v["sim_time"]),
        tick_ns: u(&v["tick_ns"]),
        q: arr(&v["q"]),
        qd: arr(&v["qd"]),
        applied_torque: arr(&v["applied_torque"]),
        torque_rx_ns: u(&v["torque_rx_ns"]),
        hold: u(&v["hold"]) as u32,
        last: u(&v["last"]) as u32,
        rejected_torques: u(&v["rejected_torques"]),
        joints: len(&v["q"]),
        reserved: 0,
    }
}

fn truth_of(v: &Value) -> GroundTruth {
    GroundTruth {
        step: u(&v["step"]),
        t_pub_ns: u(&v["t_pub_ns"]),
        master_q: arr(&v["master_q"]),
        master_qd: arr(&v["master_qd"]),
        master_tip: arr(&v["master_tip"]),
        master_tip_dot: arr(&v["master_tip_dot"]),
        master_tip_ddot: arr(&v["master_tip_ddot"]),
        pi: arr(&v["pi"]),
        pi_dot: arr(&v["pi_dot"]),
        pi_ddot: arr(&v["pi_ddot"]),
        slave_tip: arr(&v["slave_tip"]),
        frame_dropped: u(&v["frame_dropped"]),
        pi_len: len(&v["pi"]),
        points: len(&v["pi"]) / if len(&v["pi"]) == 4 { 2 } else { 3 },
        master_joints: len(&v["master_q"]),
        reserved: 0,
    }
}

fn features_of(v: &Value) -> Features {
    Features {
        step: u(&v["step"]),
        t_pub_ns: u(&v["t_pub_ns"]),
        t_frame_rx_ns: u(&v["t_frame_rx_ns"]),
        t_vision_ns: u(&v["t_vision_ns"]),
        points: arr(&v["points"]),
        depth: f(&v["depth"]),
        valid: u(&v["valid"]) as u32,
        blobs: u(&v["blobs"]) as u32,
        count: len(&v["points"]) / 2,
        reserved: 0,
    }
}

fn torque_of(v: &Value) -> Torque {
    Torque {
        step: u(&v["step"]),
        t_pub_ns: u(&v["t_pub_ns"]),
        t_features_rx_ns: u(&v["t_features_rx_ns"]),
        t_ctrl_ns: u(&v["t_ctrl_ns"]),
        tau: arr(&v["tau"]),
        saturated: u(&v["saturated"]) as u32,
        held: u(&v["held"]) as u32,
        joints: len(&v["tau"]),
        reserved: 0,
    }
}

fn status_of(v: &Value) -> SupervisorStatus {
    SupervisorStatus {
        step: u(&v["step"]),
        t_pub_ns: u(&v["t_pub_ns"]),
        state: match v["state"].as_str() {
            Some("ok") => 0,
            Some("warn") => 1,
            _ => 2,
        },
        reason: u(&v["reason"]) as u32,
        psi: f(&v["psi"]),
        r1: f(&v["r1"]),
        r2: f(&v["r2"]),
        feature_error: f(&v["feature_error"]),
        tip_error: f(&v["tip_error"]),
    }
}

/// Equal to the bit, NaN equal to NaN (the JSON keeps no NaN payload).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

#[derive(Deserialize, Default)]
struct Meta {
    scenario_toml: Option<String>,
    law: Option<String>,
    mode: Option<String>,
}

/// A recording whose samples replay cannot use as asked (exit code 2):
/// no vservo metadata and no `--scenario`, or `--verify` of a realtime
/// recording.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {why}")]
pub struct NotReplayable {
    /// The file.
    pub path: String,
    /// Why.
    pub why: String,
}

/// Reads the recording as `inspect` does ([`crate::record::stream`]): its
/// metadata and every step's samples, up to where a recording cut short
/// ends (the reason is returned).
fn read(path: &Path) -> Result<(Meta, BTreeMap<u64, Step>, Option<String>)> {
    let not_mcap = |why: String| NotMcap {
        path: path.display().to_string(),
        why,
    };
    let mut meta = serde_json::Map::new();
    let mut topics: BTreeMap<u16, u8> = BTreeMap::new();
    let mut steps: BTreeMap<u64, Step> = BTreeMap::new();
    let ended = crate::record::stream(path, |r| {
        match r {
            mcap::records::Record::Metadata(m) if m.name == "vservo.run" => {
                for (k, v) in m.metadata {
                    meta.insert(k, Value::String(v));
                }
            }
            mcap::records::Record::Channel(c) => {
                let key = match c.topic.as_str() {
                    "/vservo/plant/state" => 0,
                    "/vservo/plant/truth" => 1,
                    "/vservo/vision/features" => 2,
                    "/vservo/controller/torque" => 3,
                    "/vservo/supervisor/status" => 4,
                    _ => return Ok(()),
                };
                topics.insert(c.id, key);
            }
            mcap::records::Record::Message { header, data } => {
                let Some(&key) = topics.get(&header.channel_id) else {
                    return Ok(());
                };
                let v: Value = serde_json::from_slice(&data)
                    .map_err(|e| not_mcap(format!("channel {}: {e}", header.channel_id)))?;
                let s = steps.entry(u(&v["step"])).or_default();
                match key {
                    // The first of a step: a restarted plant publishes its step again.
                    0 => {
                        s.state.get_or_insert_with(|| state_of(&v));
                    }
                    1 => {
                        s.truth.get_or_insert_with(|| truth_of(&v));
                    }
                    2 => {
                        s.features.get_or_insert_with(|| features_of(&v));
                    }
                    3 => {
                        s.torque.get_or_insert_with(|| torque_of(&v));
                    }
                    _ => {
                        s.status.get_or_insert_with(|| status_of(&v));
                    }
                }
            }
            _ => {}
        }
        Ok(())
    })?;
    if steps.values().all(|s| s.state.is_none()) {
        return Err(not_mcap("no /vservo/plant/state messages".into()).into());
    }
    let meta: Meta = serde_json::from_value(Value::Object(meta)).unwrap_or_default();
    Ok((meta, steps, ended))
}

/// Replays `path` (see the module's text).
pub fn replay(path: &Path, opts: &ReplayOptions) -> Result<ReplayOutcome> {
    let (meta, steps, cut_short) = read(path)?;
    if opts.verify && meta.mode.as_deref() == Some("realtime") {
        return Err(NotReplayable {
            path: path.display().to_string(),
            why: "a realtime recording cannot be verified bit for bit: which torque each step was integrated with, and when vision saw each frame, depend on the run's timing, which the recording does not hold; replay it without --verify to compare the law open loop".into(),
        }
        .into());
    }
    let recorded_sc = match &meta.scenario_toml {
        Some(t) => Some(
            Scenario::parse(t, &format!("{} (metadata)", path.display()))
                .map_err(|e| anyhow!("the recording's scenario: {e}"))?,
        ),
        None => None,
    };
    let recorded_law = meta.law.as_deref().and_then(Law::parse);
    let sc = match (&opts.scenario, &recorded_sc) {
        (Some(s), _) => s.clone(),
        (None, Some(s)) => s.clone(),
        (None, None) => {
            return Err(NotReplayable {
                path: path.display().to_string(),
                why: "no vservo scenario in its metadata (recorded by another tool, or before replay existed): pass --scenario".into(),
            }
            .into());
        }
    };
    let law = opts.law.or(recorded_law).unwrap_or(sc.controller.law);
    // A realtime recording is replayed open loop: its steps' timing is
    // not in it, so a difference is no error.
    let same_inputs = opts.scenario.is_none()
        && recorded_sc.is_some()
        && meta.mode.as_deref() != Some("realtime")
        && opts.law.is_none_or(|l| {
            Some(l) == recorded_law || (recorded_law.is_none() && l == sc.controller.law)
        });
    let mut controller = Controller::new(&sc, Some(law));
    let needs_truth = controller.info().needs_truth;
    let fault = FaultPlan::from_config(&sc.faults).output(Hop::Torque);
    let mut observer = Observer::new(&sc, law, false, true);
    let mut first: Option<Difference> = None;
    let (mut torques, mut statuses, mut skipped) = (0u64, 0u64, 0u64);
    let (mut max_dtau, mut sum_dtau2, mut entries) = (0.0f64, 0.0f64, 0u64);
    for (&k, s) in &steps {
        let (Some(state), Some(features)) = (s.state, s.features) else {
            skipped += 1;
            continue;
        };
        let truth = s.truth.unwrap_or_default();
        let mut tau = Torque::default();
        controller.step(
            &state,
            &features,
            needs_truth.then_some(&truth),
            0,
            &mut tau,
        );
        fault.inject(tau.step, &mut tau);
        if let Some(rec) = s.torque {
            torques += 1;
            let n = state.n();
            entries += n as u64;
            for i in 0..n {
                let d = (tau.tau[i] - rec.tau[i]).abs();
                if d.is_finite() {
                    max_dtau = max_dtau.max(d);
                    sum_dtau2 += d * d;
                }
            }
            let equal = (0..n).all(|i| same(tau.tau[i], rec.tau[i]))
                && tau.saturated == rec.saturated
                && tau.held == rec.held;
            if !equal && first.is_none() {
                first = Some(Difference {
                    step: k,
                    what: "torque",
                    recorded: json!({"tau": rec.tau.map(num), "saturated": rec.saturated, "held": rec.held}),
                    replayed: json!({"tau": tau.tau.map(num), "saturated": tau.saturated, "held": tau.held}),
                });
            }
        }
        // The monitor judges the step with the torque the arm was sent, as
        // the supervisor did.
        let sent = s.torque.unwrap_or(Torque {
            step: k,
            held: 1,
            ..Torque::default()
        });
        let Some(verdict) = observer.observe(&state, &truth, &features, &sent) else {
            continue;
        };
        if let Some(rec) = s.status {
            statuses += 1;
            let v = verdict.status;
            let equal = v.state == rec.state
                && v.reason == rec.reason
                && same(v.psi, rec.psi)
                && same(v.r1, rec.r1)
                && same(v.r2, rec.r2)
                && same(v.feature_error, rec.feature_error)
                && same(v.tip_error, rec.tip_error);
            if !equal && first.is_none() {
                let js = |x: &SupervisorStatus| {
                    json!({"state": x.state, "reason": x.reason, "psi": num(x.psi), "r1": num(x.r1),
                           "r2": num(x.r2), "feature_error": num(x.feature_error), "tip_error": num(x.tip_error)})
                };
                first = Some(Difference {
                    step: k,
                    what: "status",
                    recorded: js(&rec),
                    replayed: js(&v),
                });
            }
        }
    }
    let report = json!({
        "file": path.display().to_string(),
        "scenario": sc.name,
        "law": law.name(),
        "mode": if same_inputs { "verify" } else { "what-if" },
        "open_loop": !same_inputs,
        "steps": steps.len(),
        "steps_skipped": skipped,
        "torques_compared": torques,
        "statuses_compared": statuses,
        "torque_max_abs_diff": max_dtau,
        "torque_rms_diff": if torques > 0 { (sum_dtau2 / entries.max(1) as f64).sqrt() } else { 0.0 },
        "matched": first.is_none(),
        "cut_short": cut_short,
        "first_difference": first.as_ref().map(|d| json!({
            "step": d.step, "what": d.what, "recorded": d.recorded, "replayed": d.replayed})),
    });
    Ok(ReplayOutcome {
        report,
        first_difference: first,
        same_inputs,
    })
}
