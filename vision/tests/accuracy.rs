//! Extraction accuracy on frames rendered by the plant's renderer.

use vservo_plant::{RenderParams, Renderer, SplitMix64};
use vservo_shm_types::FrameBuf;
use vservo_vision::{ExtractParams, Extractor};

fn worst_error(noise_sigma: f64, blur_sigma: f64, trials: usize) -> f64 {
    let mut r = Renderer::new(RenderParams {
        width: 640,
        height: 480,
        radius: 3.0,
        background: 16,
        level: 240,
        blur_sigma,
        noise_sigma,
        seed: 7,
    });
    let mut rng = SplitMix64(42);
    let mut frame = FrameBuf::new(640 * 480);
    let mut worst = 0.0f64;
    for _ in 0..trials {
        // A fresh extractor each time: every frame goes through acquisition.
        let mut ex = Extractor::new(ExtractParams {
            threshold: 60,
            window: 12,
            radius: 3.0,
        });
        let cu = 150.0 + 340.0 * rng.uniform();
        let cv = 100.0 + 280.0 * rng.uniform();
        let ang = std::f64::consts::TAU * rng.uniform();
        let (s, c) = ang.sin_cos();
        let truth = [
            (cu + 60.0 * c, cv + 60.0 * s),
            (cu - 60.0 * c, cv - 60.0 * s),
        ];
        r.render(frame.frame_mut(), 0, 0, &truth);
        let got = ex.extract(&frame.pixels, 640, 480).dots.expect("two dots");
        for t in truth {
            let e = got
                .iter()
                .map(|d| (d.u - t.0).hypot(d.v - t.1))
                .fold(f64::MAX, f64::min);
            worst = worst.max(e);
        }
        assert!(got.iter().all(|d| d.inside));
    }
    eprintln!("noise {noise_sigma} blur {blur_sigma}: worst {worst:.5} px");
    worst
}

#[test]
fn noise_free_centroids_within_two_hundredths_of_a_pixel() {
    let e = worst_error(0.0, 0.0, 400);
    assert!(e <= 0.02, "worst centroid error {e} px");
}

#[test]
fn noisy_centroids_within_a_tenth_of_a_pixel() {
    let e = worst_error(2.0, 0.0, 400);
    assert!(e <= 0.1, "worst centroid error {e} px with σ = 2");
}

#[test]
fn blurred_centroids_stay_accurate() {
    let e = worst_error(0.0, 0.8, 200);
    assert!(e <= 0.02, "worst centroid error {e} px with blur");
}
