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

fn noise_free_renderer() -> Renderer {
    Renderer::new(RenderParams {
        width: 640,
        height: 480,
        radius: 3.0,
        background: 16,
        level: 240,
        blur_sigma: 0.0,
        noise_sigma: 0.0,
        seed: 7,
    })
}

const PARAMS: ExtractParams = ExtractParams {
    threshold: 60,
    window: 12,
    radius: 3.0,
};

/// `n` dots on a ring around a random centre, at a random phase.
fn ring(rng: &mut SplitMix64, n: usize) -> Vec<(f64, f64)> {
    let (cu, cv) = (200.0 + 240.0 * rng.uniform(), 160.0 + 160.0 * rng.uniform());
    let phase = std::f64::consts::TAU * rng.uniform();
    (0..n)
        .map(|i| {
            let a = phase + std::f64::consts::TAU * i as f64 / n as f64;
            (cu + 110.0 * a.cos(), cv + 110.0 * a.sin())
        })
        .collect()
}

#[test]
fn n_dots_are_found_in_the_order_of_the_reference_and_tracked_as_they_move() {
    let mut r = noise_free_renderer();
    let mut rng = SplitMix64(11);
    let mut frame = FrameBuf::new(640 * 480);
    let p = PARAMS;
    for n in [3, 4, 8] {
        for _ in 0..20 {
            let truth = ring(&mut rng, n);
            // The reference is where the points were expected: 15 px off.
            let reference: Vec<(f64, f64)> =
                truth.iter().map(|&(u, v)| (u + 9.0, v - 12.0)).collect();
            let mut ex = Extractor::with_reference(p, &reference);
            assert_eq!(ex.count(), n);
            let mut at = truth.clone();
            // Acquisition, then 30 tracked frames moving 2 px a frame.
            for k in 0..31 {
                r.render(frame.frame_mut(), k, 0, &at);
                let got = ex.extract(&frame.pixels, 640, 480);
                assert_eq!(got.found, n, "{n} dots, frame {k}");
                assert_eq!(got.dots.is_some(), n == 2);
                for (i, (d, t)) in got.all[..n].iter().zip(&at).enumerate() {
                    let e = (d.u - t.0).hypot(d.v - t.1);
                    assert!(e < 0.02, "{n} dots, frame {k}: dot {i} off by {e} px");
                    assert!(d.inside);
                }
                for p in &mut at {
                    p.0 += 2.0;
                    p.1 += 1.0;
                }
            }
        }
    }
}

#[test]
fn a_missing_dot_is_no_measurement() {
    let mut r = noise_free_renderer();
    let mut frame = FrameBuf::new(640 * 480);
    let truth = ring(&mut SplitMix64(3), 4);
    let mut ex = Extractor::with_reference(PARAMS, &truth);
    r.render(frame.frame_mut(), 0, 0, &truth[..3]);
    let got = ex.extract(&frame.pixels, 640, 480);
    assert_eq!((got.found, got.blobs), (0, 3));
    // All four again: found, in order.
    r.render(frame.frame_mut(), 1, 0, &truth);
    let got = ex.extract(&frame.pixels, 640, 480);
    assert_eq!(got.found, 4);
    for (d, t) in got.all.iter().zip(&truth) {
        assert!((d.u - t.0).hypot(d.v - t.1) < 0.02);
    }
}
