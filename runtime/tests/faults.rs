//! The fault plan applied in one process: what each fault does to the
//! samples of the step it hits.

use vservo_model::Scenario;
use vservo_runtime::fault::{Fate, FaultPlan};
use vservo_runtime::{Fault, InProcess};

fn scenario(faults: impl FnOnce(&mut Scenario)) -> Scenario {
    let mut sc = Scenario::load("paper").unwrap();
    sc.master.maneuver_time = 1.0;
    sc.run.settle_time = 0.2;
    faults(&mut sc);
    sc.validate().unwrap();
    sc
}

#[test]
fn the_plan_is_parsed_once_into_typed_faults() {
    let sc = scenario(|sc| {
        sc.faults.freeze_camera = "30@400".into();
        sc.faults.inject_nan = "torque@12".into();
    });
    let plan = FaultPlan::from_config(&sc.faults);
    assert!(plan.faults.contains(&Fault::FreezeCamera {
        from: 400,
        steps: 30
    }));
    assert!(plan.faults.contains(&Fault::Nan {
        hop: vservo_model::scenario::Hop::Torque,
        step: 12
    }));
    let mut cam = plan.camera();
    let fates: Vec<Fate> = (398..432).map(|k| cam.fate(k)).collect();
    assert_eq!(fates[..2], [Fate::Fresh, Fate::Fresh]);
    assert!(fates[2..32].iter().all(|f| *f == Fate::Frozen));
    assert_eq!(fates[32..], [Fate::Fresh, Fate::Fresh]);
}

#[test]
fn a_frozen_camera_gives_invalid_features_for_exactly_its_steps() {
    let sc = scenario(|sc| sc.faults.freeze_camera = "30@400".into());
    let mut lp = InProcess::new(&sc, None, false, true);
    while lp.step() {}
    assert_eq!(lp.observer.metrics.invalid_features, 30);
    assert_eq!(lp.observer.metrics.frames_dropped, 0);
    // Thirty steps are well inside the 50 ms age limit: no fault.
    let (_, m) = lp.observer.monitor.as_ref().unwrap();
    assert!(m.fault.is_none(), "{:?}", m.fault);
    // Without the freeze every step has valid features.
    let mut lp = InProcess::new(&scenario(|_| {}), None, false, false);
    while lp.step() {}
    assert_eq!(lp.observer.metrics.invalid_features, 0);
}
