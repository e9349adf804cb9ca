//! The vision process: the iceoryx2 shell around [`Vision`]. It wakes
//! on each frame notification, extracts features from the frame where it lies
//! in shared memory, and publishes them.

use std::time::Duration;

use anyhow::Result;
use vservo_ipc::{Depth, Directive, FrameInbox, Outbox, StageLink};
use vservo_model::Scenario;
use vservo_model::scenario::Hop;
use vservo_shm_types::{Features, HELLO_EXIT, ROLE_VISION, ServiceNames, monotonic_ns};
use vservo_vision::Vision;

use crate::Mode;
use crate::fault::FaultPlan;

/// Runs vision until told to stop or orphaned; returns frames handled.
/// `spin`: lockstep, how long to poll for the next frame before blocking;
/// realtime, how early to start polling before the frame is due.
pub fn run(
    node: &vservo_ipc::IpcNode,
    sc: &Scenario,
    names: &ServiceNames,
    parent: Option<u32>,
    spin: Duration,
    mode: Mode,
) -> Result<u64> {
    let fault = FaultPlan::from_config(&sc.faults).output(Hop::Features);
    let link = StageLink::open(node, names, ROLE_VISION, parent)?;
    link.set_scenario(crate::stage::scenario_fingerprint(sc));
    let frames = FrameInbox::open_frames(
        node,
        &names.camera_frame,
        Depth::Stage,
        sc.frame_pixels(),
        true,
    )?;
    let out = Outbox::<Features>::open(node, &names.features)?;
    let mut vision = Vision::new(sc);
    let mut handled = 0u64;
    let period_ns = (sc.dt() * 1e9).round() as u64;
    let mut expected: Option<u64> = None;
    if !link.ready_and_wait_start()? {
        return Ok(0);
    }
    loop {
        match mode {
            Mode::Lockstep => frames.spin_then_wait(spin, Duration::from_millis(10))?,
            Mode::Realtime => frames.await_near(expected, spin, Duration::from_millis(10))?,
        };
        // Every frame in order: lockstep has one in flight, and skipping
        // frames would make the run differ from the in-process one.
        while let Some(sample) = frames.receive_frame()? {
            if !link.admits(vservo_shm_types::ROLE_PLANT, sample.sender_pid())? {
                continue;
            }
            let rx = monotonic_ns();
            let frame = sample.frame();
            expected = Some(frame.header.t_pub_ns + period_ns);
            let mut f = Features::default();
            vision.step(frame, 0, &mut f);
            drop(sample);
            f.t_frame_rx_ns = rx;
            f.t_vision_ns = monotonic_ns();
            fault.delay();
            fault.inject(f.step, &mut f);
            out.send(&f)?;
            handled += 1;
            crate::allocs::stepped(handled);
            link.set_published([out.sent(), 0, 0, 0]);
            link.beat(f.step, 0)?;
        }
        if link.poll()? == Directive::Stop || link.orphaned() {
            break;
        }
    }
    crate::allocs::ended();
    link.set_published([out.sent(), 0, 0, 0]);
    link.hello(HELLO_EXIT, handled, 0)?;
    Ok(handled)
}
