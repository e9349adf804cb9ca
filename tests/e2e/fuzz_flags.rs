//! Property test of the scenario flags every command shares (issue 11):
//! any numeric value on the command line is either refused as bad input
//! (exit code 2) or gives a scenario inside the loop's bounds.

use clap::Parser;
use proptest::prelude::*;
use vservo::cli::{EXIT_BAD_INPUT, Failure, ScenarioArgs};

#[derive(Parser)]
struct Flags {
    #[command(flatten)]
    scenario: ScenarioArgs,
}

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|v| format!("{v:e}")),
        (-10.0f64..100.0).prop_map(|v| format!("{v}")),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("nan".to_string()),
        any::<i64>().prop_map(|v| v.to_string()),
        any::<u64>().prop_map(|v| v.to_string()),
    ]
}

const FLAGS: &[&str] = &[
    "--maneuver-time",
    "--drop-frames",
    "--drop-burst",
    "--drop-every",
    "--seed",
    "--delay-us",
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_numeric_flag_is_refused_as_bad_input_or_gives_a_bounded_scenario(
        picks in prop::collection::vec((0..FLAGS.len(), number()), 1..4),
        nan_step in prop::option::of(any::<u64>()),
    ) {
        let mut argv = vec!["vservo".to_string()];
        for (i, v) in &picks {
            argv.push(FLAGS[*i].to_string());
            argv.push(v.clone());
        }
        if let Some(k) = nan_step {
            argv.push("--inject-nan".into());
            argv.push(format!("torque@{k}"));
        }
        // A value clap cannot read as its type is refused by clap (exit 2 in
        // the binary): nothing to check beyond that it is an error.
        let Ok(flags) = Flags::try_parse_from(&argv) else {
            return Ok(());
        };
        match flags.scenario.load() {
            Ok(sc) => {
                prop_assert!(sc.master.maneuver_time.is_finite() && sc.master.maneuver_time > 0.0);
                prop_assert!(sc.master.maneuver_time <= vservo_model::scenario::MAX_DURATION_S);
                prop_assert!((0.0..=1.0).contains(&sc.faults.drop_frames));
                prop_assert!(sc.faults.delay_us <= 1_000_000);
                if let Some((_, k)) = sc.faults.nan_injection() {
                    prop_assert!(k <= sc.steps());
                }
            }
            Err(e) => {
                let f = Failure::from(e);
                prop_assert_eq!(f.code, EXIT_BAD_INPUT, "{:#}", f.error);
            }
        }
    }
}
