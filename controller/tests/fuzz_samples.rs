//! Property tests of the wire-sample validation at the controller (issue
//! 11): whatever values arrive in PlantState and Features — NaN, infinities,
//! huge or absurd numbers — the torque it publishes is finite and within
//! the limit; unusable inputs hold the previous torque.

use proptest::prelude::*;
use vservo_controller::Controller;
use vservo_model::{Law, Scenario};
use vservo_shm_types::{Features, PlantState, Torque, padded};

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..10.0,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e308),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn every_published_torque_is_finite_and_limited(
        law in 0..Law::ALL.len(),
        scenario in prop_oneof![Just("paper"), Just("certified")],
        steps in prop::collection::vec(
            (value(), value(), value(), value(), prop::array::uniform4(value()), value(), any::<bool>()),
            1..20,
        ),
    ) {
        let sc = Scenario::load(scenario).unwrap();
        let mut c = Controller::new(&sc, Some(Law::ALL[law]));
        let lim = sc.arm.torque_limit;
        for (k, (q0, q1, qd0, qd1, points, depth, valid)) in steps.into_iter().enumerate() {
            let state = PlantState { step: k as u64, q: padded(&[q0, q1]), qd: padded(&[qd0, qd1]), joints: 2, ..Default::default() };
            let features = Features { step: k as u64, points: padded(&points), depth, valid: valid as u32, count: 2, ..Default::default() };
            let mut out = Torque::default();
            c.step(&state, &features, None, 0, &mut out);
            prop_assert!(out.tau.iter().all(|t| t.is_finite() && t.abs() <= lim), "{:?}", out.tau);
        }
    }
}
