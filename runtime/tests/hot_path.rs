//! The 1 kHz hot path allocates nothing per step: a counting global
//! allocator watches the in-process loop after start-up.

use vservo_model::{Law, Scenario};
use vservo_runtime::InProcess;
use vservo_runtime::allocs::{Counting, count};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn in_process_steps_do_not_allocate() {
    // Every law on both arms, so that a law added to the list is covered,
    // and on a URDF arm with a null space (its term and the self-motion
    // watch run every step).
    let runs = [
        ("paper", Law::ALL.as_slice()),
        ("puma560-3pt", Law::ALL.as_slice()),
        ("panda-3pt", Law::ALL.as_slice()),
    ]
    .into_iter()
    .flat_map(|(name, laws)| laws.iter().map(move |l| (name, *l)))
    .chain([("certified", Law::Simplified)]);
    for (name, law) in runs {
        let sc = Scenario::load(name).unwrap();
        let mut lp = InProcess::new(&sc, Some(law), true, true);
        for _ in 0..10 {
            lp.step();
        }
        let before = count();
        for _ in 0..2000 {
            assert!(lp.step());
        }
        let after = count();
        assert_eq!(
            after - before,
            0,
            "{name}/{}: {} allocations in 2000 steps",
            law.name(),
            after - before
        );
    }
}
