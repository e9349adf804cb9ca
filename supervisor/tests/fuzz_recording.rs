//! Property tests of the MCAP reader behind `vservo inspect` (issue 11): a
//! recording with any bytes changed, cut at any length, is read up to the
//! damage or refused — never a panic, an abort or an allocation beyond the
//! file.

use std::collections::BTreeMap;

use proptest::prelude::*;
use vservo_supervisor::record::{ImageOptions, Record, Recorder, inspect};

/// A small real recording, written once by the recorder itself.
fn recording() -> Vec<u8> {
    let path = std::env::temp_dir().join(format!("vservo-fuzz-{}.mcap", std::process::id()));
    let mut r =
        Recorder::start(&path, ImageOptions { every: 0, scale: 1 }, BTreeMap::new()).unwrap();
    for k in 0..300u64 {
        r.push(Record::State(vservo_shm_types::PlantState {
            step: k,
            ..Default::default()
        }));
        r.push(Record::Torque(vservo_shm_types::Torque {
            step: k,
            tau: vservo_shm_types::padded(&[0.5, -0.5]),
            ..Default::default()
        }));
    }
    r.finish().unwrap();
    let b = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    b
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn a_damaged_recording_is_read_or_refused(
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 0..6),
        cut in any::<prop::sample::Index>(),
        truncate in any::<bool>(),
    ) {
        let mut b = recording();
        for (i, v) in flips {
            let at = i.index(b.len());
            b[at] ^= v | 1;
        }
        if truncate {
            b.truncate(cut.index(b.len()));
        }
        let path = std::env::temp_dir().join(format!(
            "vservo-fuzz-bad-{}-{:x}.mcap",
            std::process::id(),
            b.len() ^ b.iter().fold(0usize, |h, &x| h.wrapping_mul(31).wrapping_add(x as usize))
        ));
        std::fs::write(&path, &b).unwrap();
        let r = inspect(&path);
        let _ = std::fs::remove_file(&path);
        if let Ok(text) = r {
            prop_assert!(text.contains("messages"));
        }
    }
}
