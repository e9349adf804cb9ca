//! Property tests of the scenario parser (issue 11): no text makes it panic
//! or hang, and whatever it accepts is inside the bounds the loop needs.
//! Failing cases proptest finds are kept in `proptest-regressions/`.

use proptest::prelude::*;
use vservo_model::Scenario;

/// Keys that take one number, with the table they live in.
const NUMBERS: &[(&str, &str)] = &[
    ("master", "maneuver_time"),
    ("run", "settle_time"),
    ("run", "rate_hz"),
    ("camera", "focal_length"),
    ("camera", "dot_radius"),
    ("camera", "noise_sigma"),
    ("target", "segment_length"),
    ("controller", "beta"),
    ("controller", "damping"),
    ("controller", "ibvs_lambda"),
    ("faults", "drop_frames"),
    ("supervisor", "feature_age_limit_ms"),
];

/// Keys that take two numbers.
const PAIRS: &[(&str, &str)] = &[
    ("arm", "lengths"),
    ("arm", "masses"),
    ("master", "q_f_deg"),
    ("master", "q_o_deg"),
    ("slave", "initial_offset_deg"),
    ("slave", "initial_velocity"),
];

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| format!("{v:e}")),
        (-1e4f64..1e4).prop_map(|v| format!("{v:?}")),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("nan".to_string()),
        any::<i64>().prop_map(|v| v.to_string()),
        Just("\"x\"".to_string()),
    ]
}

fn accepted_is_bounded(sc: &Scenario) {
    assert!(sc.master.maneuver_time.is_finite() && sc.master.maneuver_time > 0.0);
    assert!(sc.master.maneuver_time <= vservo_model::scenario::MAX_DURATION_S);
    assert!(sc.run.settle_time <= vservo_model::scenario::MAX_DURATION_S);
    assert!(sc.steps() <= 100_000 * 2 * 3600);
    for v in sc.arm.lengths.iter().chain(&sc.arm.masses) {
        assert!(v.is_finite() && *v > 0.0);
    }
    for v in sc.master.q_f_deg.iter().chain(&sc.slave.initial_offset_deg) {
        assert!(v.is_finite());
    }
    assert!(sc.camera.width <= vservo_model::MAX_FRAME_WIDTH);
    assert!(sc.camera.height <= vservo_model::MAX_FRAME_HEIGHT);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_text_parses_or_is_refused(src in "\\PC{0,300}") {
        if let Ok(sc) = Scenario::parse(&src, "fuzz") {
            accepted_is_bounded(&sc);
        }
    }

    #[test]
    fn any_number_in_any_key_parses_or_is_refused_naming_the_key(
        picks in prop::collection::vec((0..NUMBERS.len(), number()), 1..4),
        pairs in prop::collection::vec((0..PAIRS.len(), number(), number(), prop::option::of(number())), 0..3),
    ) {
        let mut tables: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
        for (i, v) in &picks {
            let (t, k) = NUMBERS[*i];
            tables.entry(t).or_default().push(format!("{k} = {v}"));
        }
        for (i, a, b, c) in &pairs {
            let (t, k) = PAIRS[*i];
            let extra = c.as_ref().map(|c| format!(", {c}")).unwrap_or_default();
            tables.entry(t).or_default().push(format!("{k} = [{a}, {b}{extra}]"));
        }
        let mut src = String::new();
        for (t, lines) in &tables {
            src += &format!("[{t}]\n");
            // A key given twice is a TOML error: keep the first.
            let mut seen = std::collections::BTreeSet::new();
            for l in lines {
                if seen.insert(l.split(' ').next().unwrap_or("").to_string()) {
                    src += l;
                    src += "\n";
                }
            }
        }
        match Scenario::parse(&src, "fuzz") {
            Ok(sc) => accepted_is_bounded(&sc),
            Err(e) => prop_assert!(!e.key.is_empty(), "{e}"),
        }
    }
}
