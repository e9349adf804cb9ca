//! Frames sized from the scenario's camera (issue 13): a 1920 × 1080 and a
//! 1280 × 1024 camera run in four processes over shared memory sized for
//! them, equal to `sim` bit for bit, and their recorded images have the
//! camera's size.

use crate::support::{messages, run_vservo, scratch, sim_digest};

#[test]
fn a_full_hd_camera_runs_in_four_processes_as_in_one() {
    let dir = scratch("camera-size");
    for (w, h) in [(1920, 1080), (1280, 1024)] {
        let sc = dir.join(format!("cam{w}.toml"));
        std::fs::write(&sc, format!("[camera]\nwidth = {w}\nheight = {h}\n")).unwrap();
        let sc = sc.to_str().unwrap();
        let args = ["--scenario", sc, "--maneuver-time", "1"];
        let want = sim_digest(&dir, &format!("cam{w}"), &args);
        let rec = dir.join(format!("cam{w}.mcap"));
        let mut run_args = args.to_vec();
        run_args.extend(["--record", rec.to_str().unwrap()]);
        let (code, v, err) = run_vservo(&dir, &format!("cam{w}"), &run_args);
        assert_eq!(code, 0, "{err}");
        assert_eq!(v["trajectory_digest"], want, "{w} × {h}");
        // Every 20th frame recorded, halved: the camera's size, not 640 × 480.
        let steps = v["steps"].as_u64().unwrap();
        let images: Vec<serde_json::Value> = messages(&rec)
            .into_iter()
            .filter(|m| m.0 == "/vservo/camera/image")
            .map(|m| serde_json::from_slice(&m.2).unwrap())
            .collect();
        assert_eq!(images.len() as u64, steps / 20 + 1);
        for i in &images {
            assert_eq!(i["width"], w / 2);
            assert_eq!(i["height"], h / 2);
        }
        // The tracked dots were found in the large frames.
        assert_eq!(v["invalid_features"], 0, "{v}");
    }
}
