//! Property tests of the numeric flags (issue 11): any value on the command
//! line is either refused as bad input (exit code 2) or gives a scenario, and
//! for `run` launcher options, inside the loop's bounds.

use clap::Parser;
use proptest::prelude::*;
use vservo::cli::{EXIT_BAD_INPUT, Failure, RunArgs, ScenarioArgs, run_options};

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

/// Most of `run`'s flags take integers: small ones mostly, so that cases
/// get past clap and into the checks.
fn run_value() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (0u64..5000).prop_map(|v| v.to_string()),
        2 => (0.0f64..3000.0).prop_map(|v| format!("{v}")),
        1 => number(),
    ]
}

#[derive(Parser)]
struct Run {
    #[command(flatten)]
    run: RunArgs,
}

/// The flags only `run` has.
const RUN_FLAGS: &[&str] = &[
    "--spin-us",
    "--ready-timeout",
    "--stall-ms",
    "--plant-stall-ms",
    "--progress-every",
    "--timer-slack-ns",
    "--rt-priority",
    "--record-image-every",
    "--record-image-scale",
    "--delay-us",
    "--maneuver-time",
];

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

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn any_run_flag_is_refused_as_bad_input_or_gives_options_the_loop_can_take(
        picks in prop::collection::vec((0..RUN_FLAGS.len(), run_value()), 1..5),
        realtime in any::<bool>(),
    ) {
        let mut argv = vec!["vservo".to_string()];
        if realtime {
            argv.extend(["--mode".into(), "realtime".into()]);
        }
        for (i, v) in &picks {
            argv.push(RUN_FLAGS[*i].to_string());
            argv.push(v.clone());
        }
        let Ok(flags) = Run::try_parse_from(&argv) else {
            return Ok(());
        };
        let opts = flags
            .run
            .scenario
            .load()
            .map_err(Failure::from)
            .and_then(|sc| run_options(&flags.run, &sc).map(|o| (sc, o)));
        match opts {
            Ok((sc, o)) => {
                let period_us = sc.dt() * 1e6;
                // A stage that polls for more than half the period would
                // never sleep, and under SCHED_FIFO starve the supervisor.
                prop_assert!(o.spin_us as f64 <= 0.5 * period_us, "spin {}", o.spin_us);
                let ready = o.ready_timeout.as_secs_f64();
                prop_assert!(ready > 0.0 && ready <= 3600.0, "ready {ready}");
                for s in [o.stall_timeout, o.plant_stall_timeout] {
                    prop_assert!((1e-3..=600.0).contains(&s.as_secs_f64()), "stall {s:?}");
                }
                prop_assert!(sc.faults.delay_us as f64 * 1e-3 < o.stall_timeout.as_secs_f64() * 1e3);
                if let Some(p) = o.progress_every {
                    prop_assert!(p.is_finite() && p > 0.0, "progress {p}");
                }
                prop_assert!(o.timer_slack_ns as f64 <= period_us * 1e3);
                prop_assert!((0..=97).contains(&o.rt_priority));
                prop_assert!(o.images.scale >= 1);
            }
            Err(f) => prop_assert_eq!(f.code, EXIT_BAD_INPUT, "{:#}", f.error),
        }
    }
}
