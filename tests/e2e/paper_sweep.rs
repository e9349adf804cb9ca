//! The paper's sweep behaves as the physics says (issue: foundation).

use vservo::sweep;
use vservo_model::{Law, Scenario};

#[test]
fn fig2_sweep_follows_the_physics() {
    let sc = Scenario::load("paper").unwrap();
    let times = [40.0, 20.0, 10.0, 5.0];
    let rows = sweep::run(&sc, &[Law::Full, Law::Simplified], &times, None).unwrap();
    let get = |law: Law, t: f64| {
        rows.iter()
            .find(|r| r.law == law && r.maneuver_time == t)
            .unwrap()
            .tip_max
    };
    for &t in &times {
        let (f, s) = (get(Law::Full, t), get(Law::Simplified, t));
        assert!(
            f < 0.2 * s,
            "T = {t}: full {f} m not well below simplified {s} m"
        );
    }
    // Law (5) neglects J_T Π̈ ∝ 1/T²: halving T should quadruple its error.
    for w in times.windows(2) {
        let ratio = get(Law::Simplified, w[1]) / get(Law::Simplified, w[0]);
        assert!(
            (3.2..4.8).contains(&ratio),
            "simplified error ratio T {} → {}: {ratio}",
            w[0],
            w[1]
        );
    }
}

#[test]
fn task_ct_steady_error_is_a_eleventh_of_the_reach() {
    let mut sc = Scenario::load("paper").unwrap();
    sc.master.maneuver_time = 10.0;
    sc.run.settle_time = 3.0;
    let r = vservo_runtime::inprocess::run(&sc, Some(Law::TaskCt), false, false);
    // At rest p̂(q) = 1.1 p(q) = p_d, so the error is |p_d| (1 − 1/1.1) = |p_d|/11.
    let arm = sc.arm();
    let q_end = sc.master_trajectory().at(1e9).q;
    let expected = arm.tip(&q_end).norm() / 11.0;
    let got = r.metrics.tip.last;
    assert!(
        (got - expected).abs() < 0.01 * expected,
        "final task-ct error {got} m, expected {expected} m"
    );
    assert!((expected - 0.063).abs() < 0.001);
}

#[test]
fn ibvs_is_in_the_sweep_between_full_and_simplified() {
    let sc = Scenario::load("paper").unwrap();
    let times = [20.0, 10.0];
    let laws = [Law::Full, Law::Simplified, Law::Ibvs];
    let rows = sweep::run(&sc, &laws, &times, None).unwrap();
    for &t in &times {
        let get = |law: Law| {
            rows.iter()
                .find(|r| r.law == law && r.maneuver_time == t)
                .unwrap()
                .tip_max
        };
        let (f, s, i) = (get(Law::Full), get(Law::Simplified), get(Law::Ibvs));
        // Its velocity feed-forward puts it below law (5), and without the
        // acceleration and J̇ terms it stays above law (2).
        assert!(
            f < i && i < s,
            "T = {t}: full {f}, ibvs {i}, simplified {s} m"
        );
    }
}
