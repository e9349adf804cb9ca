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
import glob
import os
import sys
import time
import tomllib

import numpy as np
import iceoryx2 as iox2

PROTOCOL_VERSION = 6
ROLE_VISION = 2
HELLO_READY, HELLO_ALIVE, HELLO_EXIT = 1, 2, 3
CMD_START, CMD_STOP, CMD_REFUSE = 1, 3, 6
LAYOUT = []

u32, u64, f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


def run_scenario(instance):
    """The run's validated scenario, from the run folder of this account
    (docs/wire.md, "Where a run's files are"), or None where it cannot be
    read (a stage of another account, or a supervisor of another version)."""
    base = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"vservo-{os.getuid()}")
    found = glob.glob(os.path.join(base, f"run-{instance}-*", "scenario.toml"))
    if not found:
        return None
    try:
        with open(max(found, key=os.path.getmtime), "rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return None


def unsupported(sc):
    """Why this stage cannot serve the scenario, or None: it finds the two
    dots of the paper's two-link arm, in image coordinates about the
    principal point; a serial arm's N points in absolute pixels it does
    not."""
    links = sc.get("arm", {}).get("links", [])
    if links:
        n = len(sc.get("target", {}).get("points", []))
        return (f"the run's scenario `{sc.get('name', '?')}` is a serial arm of {len(links)} "
                f"joints watching {n} points; this example extracts the two dots of the "
                "paper's two-link arm only")
    return None


def vservo_config():
    """The iceoryx2 configuration of this account's runs (docs/wire.md,
    "Where a run's files are"): the root folder in the account's own
    folder, and the account in the segments' prefix."""
    uid = os.geteuid()
    root = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"vservo-{uid}", "iceoryx2")
    c = iox2.config.default()
    c.global_cfg.root_path = iox2.Path.new(root + "/")
    c.global_cfg.prefix = iox2.FileName.new(f"iox2u{uid}_")
    return c


class FrameHeader(ctypes.Structure):
    """The camera frame's header (user header of camera/frame)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("capture_step", u64),
        ("width", u32),
        ("height", u32),
        ("dropped", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::CameraFrame::v3"


class Features(ctypes.Structure):
    """Image features of step k (vision → controller, supervisor)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("t_frame_rx_ns", u64),
        ("t_vision_ns", u64),
        # Two entries per point, for up to 8 points: this stage fills 4.
        ("points", f64 * 16),
        ("depth", f64),
        ("valid", u32),
        ("blobs", u32),
        ("count", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::Features::v2"


class Command(ctypes.Structure):
    """Supervisor commands."""

    _fields_ = [("seq", u64), ("kind", u32), ("reason", u32)]

    @staticmethod
    def type_name() -> str:
        return "vservo::Command::v1"


class Hello(ctypes.Structure):
    """Readiness and liveness of a stage."""

    _fields_ = [
        ("role", u32),
        ("pid", u32),
        ("protocol", u32),
        ("state", u32),
        ("step", u64),
        ("t_ns", u64),
        ("deadline_misses", u64),
        ("cpu_ns", u64),
        ("published", u64 * 4),
        ("layout", u64 * 8),
        # The scenario's fingerprint; 0: this stage does not read scenarios.
        ("scenario", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::Hello::v3"


def fingerprint(cls) -> int:
    """FNV-1a (64-bit) over `name:offset:size;` of each field of a ctypes
    structure, from its own declaration (docs/wire.md, the layout
    fingerprint)."""
    h = 0xCBF29CE484222325
    for name, _ in cls._fields_:
        f = getattr(cls, name)
        for b in f"{name}:{f.offset}:{f.size};".encode():
            h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def layout() -> list:
    """The fingerprints of the samples this stage uses, in the wire's
    order (PlantState, GroundTruth, FrameHeader, Features, Torque, Command,
    SupervisorStatus, Hello); 0 for the others."""
    return [0, 0, fingerprint(FrameHeader), fingerprint(Features), 0,
            fingerprint(Command), 0, fingerprint(Hello)]


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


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
    LAYOUT = layout()
    if a.swap_fields:
        # A test of the supervisor's layout check: Features declared with
        # `valid` and `blobs` swapped, as a mistaken port of the header would.
        class Swapped(ctypes.Structure):
            _fields_ = Features._fields_[:-4] + [("blobs", u32), ("valid", u32)] + Features._fields_[-2:]
        LAYOUT[3] = fingerprint(Swapped)

    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().config(vservo_config()).create(iox2.ServiceType.Ipc)
    name = lambda s: iox2.ServiceName.new(f"vservo/{a.instance}/{s}")  # noqa: E731

    def publishers(s):
        # Only the publishers the loop needs (docs/wire.md): the
        # supervisor's services one, hello six, the others two.
        return 1 if s.startswith("supervisor/") else 6 if s == "hello" else 2

    def pubsub(s, payload, header=None, depth=1024):
        b = node.service_builder(name(s)).publish_subscribe(payload)
        if header is not None:
            b = b.user_header(header)
        # The settings the run created its services with (docs/wire.md):
        # frame services have room for fewer subscribers than the others.
        return (
            b.max_publishers(publishers(s))
            .max_subscribers(6 if header is not None else 12)
            .max_nodes(16)
            .subscriber_max_buffer_size(depth)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(True)
            .open_or_create()
        )

    def event(s):
        return (
            node.service_builder(name(s))
            .event()
            .max_notifiers(publishers(s) + 2)
            .max_listeners(12)
            .max_nodes(16)
            .open_or_create()
        )

    frames = pubsub("camera/frame", iox2.Slice[ctypes.c_uint8], FrameHeader, 4)
    frames_in = frames.subscriber_builder().buffer_size(4).create()
    frame_wake = event("camera/frame").listener_builder().create()
    features_out = pubsub("vision/features", Features).publisher_builder().create()
    features_wake = event("vision/features").notifier_builder().create()
    hello_out = pubsub("hello", Hello).publisher_builder().create()
    hello_wake = event("hello").notifier_builder().create()
    commands = pubsub("supervisor/command", Command).subscriber_builder().buffer_size(16).create()
    command_wake = event("supervisor/command").listener_builder().create()

    sent = 0

    def hello(state, step):
        h = Hello(role=ROLE_VISION, pid=os.getpid(), protocol=PROTOCOL_VERSION, state=state,
                  step=step, t_ns=now_ns(), cpu_ns=time.process_time_ns())
        h.published[0] = sent
        h.layout[:] = LAYOUT
        hello_out.loan_uninit().write_payload(h).send()
        hello_wake.notify()

    def command():
        s = commands.receive()
        if s is None:
            return None
        c = s.payload().contents
        if c.kind == CMD_REFUSE and c.reason == os.getpid():
            # The supervisor will not run with this stage (docs/wire.md).
            print("vision.py: refused by the supervisor: another scenario or sample layout "
                  "than the run's, or the run has a vision stage already", file=sys.stderr)
            sys.exit(1)
        return c.kind

    # Ready, repeated every 100 ms until the supervisor says start.
    t0, last_ready = time.monotonic(), 0.0
    started = False
    while not started:
        if time.monotonic() - last_ready >= 0.1:
            hello(HELLO_READY, 0)
            last_ready = time.monotonic()
        command_wake.timed_wait(iox2.Duration.from_millis(20))
        while (k := command()) is not None:
            if k == CMD_START:
                started = True
            elif k == CMD_STOP:
                return 0
        sc = run_scenario(a.instance) if started else None
        why = sc and unsupported(sc)
        if why:
            # Refused before the first frame, rather than publishing features
            # the run cannot use.
            print(f"vision.py: {why}", file=sys.stderr)
            return 2
        if time.monotonic() - t0 > a.ready_timeout:
            print("vision.py: no start from the supervisor", file=sys.stderr)
            return 1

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
            sent += 1
        if time.monotonic() - last_beat >= 0.05:
            hello(HELLO_ALIVE, step)
            last_beat = time.monotonic()
        while (k := command()) is not None:
            if k == CMD_STOP:
                hello(HELLO_EXIT, step)
                return 0


if __name__ == "__main__":
    sys.exit(main())
