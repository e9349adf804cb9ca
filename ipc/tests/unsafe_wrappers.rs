//! The safe wrappers around this crate's `unsafe` blocks, exercised through
//! their public API over real iceoryx2 shared memory: what they promise
//! holds, and what would break their argument panics instead.

use std::mem::MaybeUninit;
use std::sync::atomic::Ordering;

use vservo_ipc::frame::copy_pixels;
use vservo_ipc::{Depth, FrameOutbox, Inbox, Outbox, SharedPage};
use vservo_shm_types::{FrameHeader, PlantState};

/// A name no other test (or run) uses.
fn unique(tag: &str) -> String {
    use std::sync::atomic::AtomicU32;
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "vservo_unsafe_{tag}_{}_{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

#[test]
fn a_loaned_sample_initialised_in_place_arrives_whole() {
    let node = vservo_ipc::node(&unique("node"), vservo_ipc::Transport::Iceoryx2).unwrap();
    let svc = unique("state");
    let out = Outbox::<PlantState>::open(&node, &svc).unwrap();
    let inbox = Inbox::<PlantState>::open(&node, &svc, Depth::Stage).unwrap();
    let mut want = PlantState {
        step: 41,
        joints: 6,
        ..Default::default()
    };
    want.q[5] = -1.25;
    let mut ready = out.loan().unwrap().init(|slot| slot.write(want));
    assert_eq!(*ready.payload_mut(), want);
    ready.payload_mut().step = 42;
    out.send_ready(ready).unwrap();
    let got = inbox.take().unwrap().expect("a sample");
    assert_eq!(got, PlantState { step: 42, ..want });
}

#[test]
#[should_panic(expected = "another value than the payload")]
fn an_initialiser_that_returns_another_value_panics() {
    let node = vservo_ipc::node(&unique("node"), vservo_ipc::Transport::Iceoryx2).unwrap();
    let out = Outbox::<PlantState>::open(&node, &unique("state")).unwrap();
    let elsewhere: &'static mut PlantState = Box::leak(Box::default());
    let _ = out.loan().unwrap().init(|_| elsewhere);
}

#[test]
fn a_loaned_frame_carries_its_header_and_every_pixel() {
    let node = vservo_ipc::node(&unique("node"), vservo_ipc::Transport::Iceoryx2).unwrap();
    let svc = unique("frame");
    let pixels = 64 * 48;
    let out = FrameOutbox::open(&node, &svc, pixels).unwrap();
    let inbox = Inbox::open_frames(&node, &svc, Depth::Stage, pixels, false).unwrap();
    let src: Vec<u8> = (0..pixels).map(|i| (i * 7 % 251) as u8).collect();
    let mut ready = out.loan().unwrap().init(|h, px| {
        *h = FrameHeader {
            step: 9,
            width: 64,
            height: 48,
            ..FrameHeader::default()
        };
        copy_pixels(px, &src)
    });
    ready.frame_mut().pixels[0] = 255;
    out.send_ready(ready).unwrap();
    let got = inbox.receive_frame().unwrap().expect("a frame");
    let f = got.frame();
    assert_eq!(
        (f.header.step, f.header.width, f.header.height),
        (9, 64, 48)
    );
    assert_eq!(f.pixels[0], 255);
    assert_eq!(&f.pixels[1..], &src[1..]);
}

#[test]
#[should_panic(expected = "other pixels than the frame's")]
fn a_frame_initialiser_that_returns_other_pixels_panics() {
    let node = vservo_ipc::node(&unique("node"), vservo_ipc::Transport::Iceoryx2).unwrap();
    let out = FrameOutbox::open(&node, &unique("frame"), 16).unwrap();
    let elsewhere: &'static mut [u8] = Box::leak(vec![0u8; 16].into_boxed_slice());
    let _ = out.loan().unwrap().init(|_, _| elsewhere);
}

#[test]
#[should_panic(expected = "frames of different sizes")]
fn copying_pixels_of_another_size_panics() {
    let mut dst = [MaybeUninit::<u8>::uninit(); 8];
    copy_pixels(&mut dst, &[1, 2, 3]);
}

#[test]
fn copied_pixels_are_the_source() {
    let mut dst = [MaybeUninit::<u8>::uninit(); 5];
    assert_eq!(copy_pixels(&mut dst, &[5, 4, 3, 2, 1]), &[5, 4, 3, 2, 1]);
}

#[test]
fn a_shared_page_is_one_memory_for_both_of_its_mappings() {
    let (a, path) = SharedPage::create(&unique("page")).unwrap();
    // SAFETY: the page this test has just created, reached only through
    // `SharedPage`, never truncated.
    let b = unsafe { SharedPage::open(&path) }.unwrap();
    a.line(0).store(7, Ordering::Release);
    b.line(63).store(u64::MAX, Ordering::Release);
    assert_eq!(b.line(0).load(Ordering::Acquire), 7);
    assert_eq!(a.line(63).load(Ordering::Acquire), u64::MAX);
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 4096);
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&path).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o600, "readable by its owner alone");
    drop((a, b));
    std::fs::remove_file(&path).unwrap();
}

#[test]
fn waiting_on_an_inbox_wakes_on_a_notification_and_times_out_without() {
    let node = vservo_ipc::node(&unique("node"), vservo_ipc::Transport::Iceoryx2).unwrap();
    let svc = unique("state");
    let out = Outbox::<PlantState>::open(&node, &svc).unwrap();
    let inbox = Inbox::<PlantState>::open(&node, &svc, Depth::Stage).unwrap();
    assert!(!inbox.wait(std::time::Duration::from_millis(5)).unwrap());
    out.send(&PlantState::default()).unwrap();
    out.notify().unwrap();
    assert!(inbox.wait(std::time::Duration::from_secs(10)).unwrap());
    assert!(inbox.take().unwrap().is_some());
}

#[test]
#[should_panic(expected = "64 cache lines")]
fn a_line_past_the_page_panics() {
    let (page, path) = SharedPage::create(&unique("page")).unwrap();
    std::fs::remove_file(&path).unwrap();
    page.line(64);
}

/// SCHED_FIFO set and undone on one thread that only blocks, so nothing
/// here can starve the machine; skipped where the policy is not allowed.
#[test]
fn a_thread_put_under_fifo_is_seen_and_demoted() {
    let (tx, rx) = std::sync::mpsc::channel();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let worker = std::thread::spawn(move || {
        let ok = vservo_ipc::set_fifo(1).is_ok();
        let seen = vservo_ipc::sched_of(0);
        tx.send((ok, nix::unistd::gettid().as_raw() as u32, seen))
            .unwrap();
        let _ = done_rx.recv_timeout(std::time::Duration::from_secs(30));
        vservo_ipc::set_time_sharing();
        vservo_ipc::sched_of(0)
    });
    let (ok, tid, seen) = rx.recv_timeout(std::time::Duration::from_secs(30)).unwrap();
    if !ok {
        eprintln!("SCHED_FIFO not permitted here: only the read-back is checked");
        assert!(seen.is_some_and(|s| !s.fifo));
        done_tx.send(()).unwrap();
        worker.join().unwrap();
        return;
    }
    let s = seen.expect("the thread's own policy");
    assert!(s.fifo && s.priority == 1, "{s:?}");
    assert!(vservo_ipc::demote_to_time_sharing(std::process::id()) >= 1);
    assert!(vservo_ipc::sched_of(tid).is_some_and(|s| !s.fifo));
    done_tx.send(()).unwrap();
    let after = worker.join().unwrap().expect("still there");
    assert!(!after.fifo);
}
