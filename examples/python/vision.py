#!/usr/bin/env python3
"""A vision stage for vservo written in Python: iceoryx2 from PyPI and numpy.

It takes the vision role of a run started with `vservo run --external vision`
(docs/wire.md is its contract): it opens the run's services, announces itself
ready, and for every camera frame finds the two bright dots and publishes
their image coordinates as Features. The frame is read where it lies in
shared memory, through a numpy view, never copied into Python objects.

    vservo run --external vision --instance cell1 &
    python3 examples/python/vision.py --instance cell1
"""

import argparse
import ctypes
import sys

import numpy as np
import iceoryx2 as iox2

from vservo_wire import (
    ROLE_VISION, Command, Features, FrameHeader, Hello, Link, Services, fingerprint, layout,
    now_ns, run_scenario, u32,
)

LAYOUT = []


def unsupported(sc):
    """Why this stage cannot serve the scenario, or None: it finds the two
    dots of the paper's two-link arm, in image coordinates about the
    principal point; a serial arm's N points, ordered by its start view,
    it does not."""
    links = sc.get("arm", {}).get("links", [])
    if links:
        n = len(sc.get("target", {}).get("points", []))
        return (f"the run's scenario `{sc.get('name', '?')}` is a serial arm of {len(links)} "
                f"joints watching {n} points; this example extracts the two dots of the "
                "paper's two-link arm only")
    return None


class Dots:
    """Finds the two dots: the background from the border's median, pixels
    above it by `threshold`, each dot tracked in a window around its last
    position (plus its last motion), the whole frame scanned when a dot is
    lost; intensity-weighted centroids over each blob's box grown by 2 px."""

    def __init__(self, threshold: int, window: int, radius: float):
        self.threshold, self.window, self.radius = threshold, window, radius
        self.track = None
        self.motion = [(0.0, 0.0), (0.0, 0.0)]

    @staticmethod
    def background(img: np.ndarray) -> float:
        h, w = img.shape
        k = np.arange(16)
        u, v = k * (w - 1) // 15, k * (h - 1) // 15
        vals = np.concatenate([img[0, u], img[h - 1, u], img[v, 0], img[v, w - 1]])
        vals.sort()
        return (float(vals[31]) + float(vals[32])) / 2.0

    def centroid(self, img, bg, box):
        h, w = img.shape
        u0, u1, v0, v1 = box
        gu0, gv0 = max(u0 - 2, 0), max(v0 - 2, 0)
        gu1, gv1 = min(u1 + 2, w - 1), min(v1 + 2, h - 1)
        inside = gu0 > 0 and gv0 > 0 and gu1 + 1 < w and gv1 + 1 < h and u0 >= 2 and v0 >= 2
        patch = img[gv0 : gv1 + 1, gu0 : gu1 + 1].astype(np.float64) - bg
        s = patch.sum()
        if s <= 0.0:
            return ((u0 + u1) / 2.0, (v0 + v1) / 2.0, False)
        su = (patch.sum(axis=0) * np.arange(gu0, gu1 + 1)).sum()
        sv = (patch.sum(axis=1) * np.arange(gv0, gv1 + 1)).sum()
        return (su / s, sv / s, inside)

    def tracked(self, img, bg, thr):
        h, w = img.shape
        out = []
        for i in range(2):
            pu = self.track[i][0] + self.motion[i][0]
            pv = self.track[i][1] + self.motion[i][1]
            u0, u1 = int(max(pu - self.window, 0)), int(min(pu + self.window, w - 1))
            v0, v1 = int(max(pv - self.window, 0)), int(min(pv + self.window, h - 1))
            if u1 < u0 or v1 < v0:
                return None
            vs, us = np.nonzero(img[v0 : v1 + 1, u0 : u1 + 1] > thr)
            if us.size == 0:
                return None
            box = (u0 + us.min(), u0 + us.max(), v0 + vs.min(), v0 + vs.max())
            # A blob touching the window's edge may be cut off: scan it all.
            if (box[0] == u0 and u0 > 0) or (box[1] == u1 and u1 + 1 < w) or (
                box[2] == v0 and v0 > 0
            ) or (box[3] == v1 and v1 + 1 < h):
                return None
            out.append(self.centroid(img, bg, box))
        if np.hypot(out[0][0] - out[1][0], out[0][1] - out[1][1]) <= 2 * self.radius + 2:
            return None
        return out

    def acquired(self, img, bg, thr):
        vs, us = np.nonzero(img > thr)
        if us.size == 0:
            return None, 0
        # Two blobs: the pixels near the first one found, and the rest.
        reach = 2 * self.radius + 4
        near = np.hypot(us - us[0], vs - vs[0]) <= reach
        groups = [(us[near], vs[near]), (us[~near], vs[~near])]
        if groups[1][0].size == 0:
            return None, 1
        far = groups[1]
        if np.hypot(far[0] - far[0][0], far[1] - far[1][0]).max() > reach:
            return None, 3
        dots = [
            self.centroid(img, bg, (g[0].min(), g[0].max(), g[1].min(), g[1].max()))
            for g in groups
        ]
        # "+" is the dot with the larger column (then row), as vservo's vision.
        dots.sort(key=lambda d: (d[0], d[1]), reverse=True)
        return dots, 2

    def find(self, img):
        bg = self.background(img)
        thr = min(bg + self.threshold, 254.0)
        dots = self.tracked(img, bg, thr) if self.track else None
        blobs = 2
        if dots is None:
            dots, blobs = self.acquired(img, bg, thr)
        if dots is None:
            self.track = None
            return None, blobs
        now = [(d[0], d[1]) for d in dots]
        self.motion = (
            [(n[0] - p[0], n[1] - p[1]) for n, p in zip(now, self.track)]
            if self.track
            else [(0.0, 0.0), (0.0, 0.0)]
        )
        self.track = now
        return dots, 2


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", required=True, help="the run's --instance")
    ap.add_argument("--threshold", type=int, default=60, help="grey levels above the background")
    ap.add_argument("--window", type=int, default=12, help="half-size of the tracking window (px)")
    ap.add_argument("--radius", type=float, default=3.0, help="dot radius (px)")
    ap.add_argument("--alpha-lambda", type=float, default=800.0, help="α·λ of the camera (px)")
    ap.add_argument("--segment-length", type=float, default=0.12, help="between the dots (m)")
    ap.add_argument("--ready-timeout", type=float, default=30.0, help="s to wait for the start")
    ap.add_argument("--swap-fields", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    global LAYOUT
    LAYOUT = layout(FrameHeader, Features, Command, Hello)
    if a.swap_fields:
        # A test of the supervisor's layout check: Features declared with
        # `valid` and `blobs` swapped, as a mistaken port of the header would.
        class Swapped(ctypes.Structure):
            _fields_ = Features._fields_[:-4] + [("blobs", u32), ("valid", u32)] + Features._fields_[-2:]
        LAYOUT[3] = fingerprint(Swapped)

    run = Services(a.instance)
    pubsub, event = run.pubsub, run.event

    frames = pubsub("camera/frame", iox2.Slice[ctypes.c_uint8], FrameHeader, 4)
    frames_in = frames.subscriber_builder().buffer_size(4).create()
    frame_wake = event("camera/frame").listener_builder().create()
    features_out = pubsub("vision/features", Features).publisher_builder().create()
    features_wake = event("vision/features").notifier_builder().create()
    link = Link(run, ROLE_VISION, "vision.py", LAYOUT)

    if not link.wait_start(a.ready_timeout):
        return 0
    sc = run_scenario(a.instance)
    why = sc and unsupported(sc)
    if why:
        # Refused before the first frame, rather than publishing features
        # the run cannot use.
        print(f"vision.py: {why}", file=sys.stderr)
        return 2

    dots = Dots(a.threshold, a.window, a.radius)
    last_beat, step, last_capture = 0.0, 0, None
    while True:
        frame_wake.timed_wait(iox2.Duration.from_millis(10))
        while (sample := frames_in.receive()) is not None:
            rx = now_ns()
            h = sample.user_header().contents
            px = sample.payload()
            f = Features(step=h.step, t_pub_ns=h.t_pub_ns, t_frame_rx_ns=rx, count=2)
            img = buf = None
            stale = last_capture is not None and h.step > last_capture[0] and h.capture_step <= last_capture[1]
            if not h.dropped and not stale and px.len() >= h.width * h.height:
                # The pixels where they lie in shared memory, as a numpy view.
                buf = (ctypes.c_uint8 * px.len()).from_address(px.as_ptr())
                img = np.frombuffer(buf, dtype=np.uint8, count=h.width * h.height)
                img = img.reshape(h.height, h.width)
                found, f.blobs = dots.find(img)
                if found is not None:
                    cu, cv = (h.width - 1) / 2.0, (h.height - 1) / 2.0
                    (ua, va, ia), (ub, vb, ib) = found
                    f.points[:4] = [ua - cu, va - cv, ub - cu, vb - cv]
                    length = float(np.hypot(ua - ub, va - vb))
                    f.depth = a.alpha_lambda * a.segment_length / length if length > 0 else float("inf")
                    f.valid = int(ia and ib and np.isfinite(f.depth))
                last_capture = (h.step, h.capture_step)
            step = h.step
            # The sample goes back to the plant; no view of it outlives this.
            img = buf = None
            del sample
            f.t_vision_ns = now_ns()
            features_out.loan_uninit().write_payload(f).send()
            features_wake.notify()
            link.published[0] += 1
        stopped, last_beat = link.beat_or_stop(step, last_beat)
        if stopped:
            return 0


if __name__ == "__main__":
    sys.exit(main())
