#!/usr/bin/env python3
"""A plant stage on MuJoCo's physics: joins `vservo run --external plant`
over iceoryx2 as docs/wire.md ("The plant role") says a plant must.

    vservo model --scenario S --mjcf arm.xml
    vservo run --scenario S --external plant --instance I &
    python3 plant.py --instance I --mjcf arm.xml

It reads the run's validated scenario from the run's folder, loads the
arm's MJCF, and each step publishes PlantState, GroundTruth and the camera
frame (the target's dots drawn where MuJoCo's camera site sees them), waits
for the controller's torque (lockstep) or takes it if it is in by the next
tick (`--mode realtime`), and integrates one MuJoCo step of
the scenario's dt with that torque held (MuJoCo's RK4). It answers start,
hold, release, resync and stop, and sends its alive hellos.

A serial arm (a DH table or a URDF) watches the target moving along the
scenario's quintic pose trajectory, a mocap body in MuJoCo; the paper's
two-link arm watches the two points its MASTER carries (q_M(t) = q_start +
(q_f − q_o) s(t/T)), imaged by the paper's camera (x = k (cos φ dX +
sin φ dY), y = k (sin φ dX − cos φ dY), k = αλ/h). It takes the torques
of whoever publishes them (no admission check). A silent
supervisor makes it hold the arm itself, as docs/wire.md's rule 4 says:
in realtime after 150 ms without a status, in lockstep after 10 s waiting
256 steps ahead of the newest step judged.
"""

import argparse
import ctypes
import math
import os
import sys
import time

import mujoco
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
import iceoryx2 as iox2  # noqa: E402
from vservo_wire import (  # noqa: E402
    CMD_STOP, HELLO_ALIVE, HELLO_EXIT, ROLE_PLANT, Command, FrameHeader,
    GroundTruth, Hello, Link, PlantState, Services, SupervisorStatus, Torque, fnv1a, layout,
    now_ns, wait_for_scenario,
)

import tomllib  # noqa: E402

CMD_HOLD, CMD_RELEASE, CMD_RESYNC = 2, 4, 5
# PlantState.hold when the plant held the arm for a silent supervisor.
HOLD_SUPERVISOR_SILENT = 2
# docs/wire.md, "Timing rules": the silent supervisor's limits.
SILENCE_REALTIME_S, SILENCE_LOCKSTEP_S, LOCKSTEP_LEAD = 0.150, 10.0, 256


class Verdicts:
    """The supervisor's status samples as the plant sees them: the newest
    step judged and when one last came."""

    def __init__(self, run, limit_s):
        self.inbox = run.pubsub("supervisor/status", SupervisorStatus).subscriber_builder() \
            .buffer_size(64).create()
        self.judged, self.heard, self.limit, self.silent = None, time.monotonic(), limit_s, False

    def drain(self):
        while (smp := self.inbox.receive()) is not None:
            st = smp.payload().contents.step
            self.judged = st if self.judged is None else max(self.judged, st)
            self.heard = time.monotonic()
            del smp

    def hold_if_silent(self, step):
        """True once the supervisor has been silent past the limit (said
        once, on stderr, for the operator)."""
        quiet = time.monotonic() - self.heard
        if not self.silent and quiet > self.limit:
            self.silent = True
            print(f"plant.py: no status from the supervisor for {quiet * 1e3:.1f} ms (limit "
                  f"{self.limit * 1e3:.0f} ms): holding the arm at step {step}", file=sys.stderr,
                  flush=True)
        return self.silent


def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == 0:
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def pose(p):
    """[x, y, z, roll, pitch, yaw] (m, deg): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = rot(2, math.radians(p[5])) @ rot(1, math.radians(p[4])) @ rot(0, math.radians(p[3]))
    return np.array(p[:3], dtype=float), r


def log_so3(r):
    """The rotation vector w with exp(ŵ) = r."""
    c = max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0))
    a = math.acos(c)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if a < 1e-12:
        return v / 2.0
    return v * (a / (2.0 * math.sin(a)))


def exp_so3(w):
    a = float(np.linalg.norm(w))
    if a < 1e-15:
        return np.eye(3)
    k = w / a
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(a) * kx + (1 - math.cos(a)) * kx @ kx


def quintic(tau):
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    return (t2 * tau * (10 - 15 * tau + 6 * t2), 30 * t2 * (1 - tau) ** 2,
            60 * tau * (1 - tau) * (1 - 2 * tau))


class Target:
    """The scenario's target: its points carried from `target.pose` to
    `target.pose_final` along a quintic blend over the maneuver, in a
    straight line and about one axis (docs/scenarios.md)."""

    def __init__(self, sc):
        t = sc["target"]
        self.c0, self.r0 = pose(t.get("pose", [0.0] * 6))
        c1, r1 = pose(t.get("pose_final", t.get("pose", [0.0] * 6)))
        self.shift = c1 - self.c0
        self.w = log_so3(self.r0.T @ r1)
        self.points = [np.array(p, dtype=float) for p in t["points"]]
        self.tm = sc["master"]["maneuver_time"]

    def at(self, t):
        """(frame position, frame rotation, [(p, ṗ, p̈) per point])."""
        s, sd, sdd = quintic(t / self.tm)
        sd, sdd = sd / self.tm, sdd / self.tm ** 2
        r = self.r0 @ exp_so3(self.w * s)
        c = self.c0 + self.shift * s
        out = []
        for l in self.points:
            dp = self.shift + r @ np.cross(self.w, l)
            ddp = r @ np.cross(self.w, np.cross(self.w, l))
            out.append((c + r @ l, dp * sd, dp * sdd + ddp * sd * sd))
        return c, r, out


class Camera:
    """Draws the target's dots: discs of `camera.dot_radius` px at each
    point's projection, each pixel's grey level from its covered area (16 × 16
    samples), on the scenario's background."""

    def __init__(self, sc):
        c = sc["camera"]
        self.w, self.h = int(c["width"]), int(c["height"])
        self.f = c["focal_length"] * c["scale"]
        self.cu, self.cv = (self.w - 1) / 2.0, (self.h - 1) / 2.0
        self.r = c.get("dot_radius", 3.0)
        self.bg = c.get("background", 16)
        self.level = c.get("dot_level", 240)
        self.img = np.full((self.h, self.w), self.bg, dtype=np.uint8)
        self.dirty = []
        o = (np.arange(16) + 0.5) / 16.0 - 0.5
        self.sub = np.array(np.meshgrid(o, o)).reshape(2, -1)

    def draw_pixels(self, dots):
        """The frame with a disc at each (u, v)."""
        for (v0, v1, u0, u1) in self.dirty:
            self.img[v0:v1, u0:u1] = self.bg
        self.dirty = []
        for u, v in dots:
            n = int(math.ceil(self.r)) + 1
            u0, u1 = max(0, int(round(u)) - n), min(self.w, int(round(u)) + n + 1)
            v0, v1 = max(0, int(round(v)) - n), min(self.h, int(round(v)) + n + 1)
            if u0 >= u1 or v0 >= v1:
                continue
            jj, ii = np.mgrid[v0:v1, u0:u1]
            dx = ii[..., None] + self.sub[0] - u
            dy = jj[..., None] + self.sub[1] - v
            cover = np.mean(dx * dx + dy * dy <= self.r * self.r, axis=-1)
            g = (self.bg + (self.level - self.bg) * cover + 0.5).astype(np.uint8)
            patch = self.img[v0:v1, u0:u1]
            np.maximum(patch, g, out=patch)
            self.dirty.append((v0, v1, u0, u1))
        return self.img


class Planar:
    """The paper's MASTER and its target, and the SLAVE's camera: what a
    planar scenario's plant draws and knows (docs/spec.md §1–§3)."""

    def __init__(self, sc, camera):
        self.l1, self.l2 = sc["arm"]["lengths"]
        m = sc["master"]
        rad = [math.radians(v) for v in m.get("q_start_deg", [0.0, 0.0])]
        self.q_start = np.array(rad)
        self.disp = np.radians(np.array(m["q_f_deg"]) - np.array(m["q_o_deg"]))
        self.tm = m["maneuver_time"]
        self.half = 0.5 * sc["target"]["segment_length"]
        c = sc["camera"]
        self.k = c["scale"] * c["focal_length"] / c["plane_distance"]
        self.camera = camera

    def tip(self, q, qd=(0.0, 0.0), qdd=(0.0, 0.0)):
        l1, l2 = self.l1, self.l2
        f, fd, fdd = q[0] + q[1], qd[0] + qd[1], qdd[0] + qdd[1]
        c1, s1, c12, s12 = math.cos(q[0]), math.sin(q[0]), math.cos(f), math.sin(f)
        p = np.array([l1 * c1 + l2 * c12, l1 * s1 + l2 * s12])
        pd = np.array([-l1 * s1 * qd[0] - l2 * s12 * fd, l1 * c1 * qd[0] + l2 * c12 * fd])
        pdd = np.array([
            -l1 * c1 * qd[0] ** 2 - l1 * s1 * qdd[0] - l2 * c12 * fd ** 2 - l2 * s12 * fdd,
            -l1 * s1 * qd[0] ** 2 + l1 * c1 * qdd[0] - l2 * s12 * fd ** 2 + l2 * c12 * fdd,
        ])
        return p, pd, pdd

    def frame(self, t, q, g):
        """Fills GroundTruth `g` at time t with the SLAVE at q; the image."""
        s, sd, sdd = quintic(t / self.tm)
        qm = self.q_start + self.disp * s
        qmd, qmdd = self.disp * sd / self.tm, self.disp * sdd / self.tm ** 2
        tip, tip_d, tip_dd = self.tip(qm, qmd, qmdd)
        phi, w, wd = qm[0] + qm[1], qmd[0] + qmd[1], qmdd[0] + qmdd[1]
        u = self.half * np.array([math.cos(phi), math.sin(phi)])
        perp = np.array([-math.sin(phi), math.cos(phi)])
        ud = self.half * w * perp
        udd = self.half * (wd * perp - w * w * np.array([math.cos(phi), math.sin(phi)]))
        pts = [tip + u, tip - u]
        g.pi[:4] = [*(tip + u), *(tip - u)]
        g.pi_dot[:4] = [*(tip_d + ud), *(tip_d - ud)]
        g.pi_ddot[:4] = [*(tip_dd + udd), *(tip_dd - udd)]
        g.master_q[:2], g.master_qd[:2] = qm.tolist(), qmd.tolist()
        g.master_tip[:2], g.master_tip_dot[:2] = tip.tolist(), tip_d.tolist()
        g.master_tip_ddot[:2] = tip_dd.tolist()
        st, _, _ = self.tip(q)
        g.slave_tip[:2] = st.tolist()
        g.pi_len, g.points, g.master_joints = 4, 2, 2
        f = q[0] + q[1]
        c, sn = math.cos(f), math.sin(f)
        dots = []
        for p in pts:
            d = p - st
            x = self.k * (c * d[0] + sn * d[1])
            y = self.k * (sn * d[0] - c * d[1])
            dots.append((self.camera.cu + x, self.camera.cv + y))
        return self.camera.draw_pixels(dots)


class Serial:
    """A serial arm's target, a mocap body moved along its trajectory, and
    the eye-in-hand camera at MuJoCo's camera site."""

    def __init__(self, sc, arm, camera):
        self.target, self.arm, self.camera = Target(sc), arm, camera
        t = sc["target"]
        if "desired_camera" in t:
            self.dc, _ = pose(t["desired_camera"])
        else:
            c, r, _ = self.target.at(0.0)
            self.dc = r.T @ (arm.camera_pose()[0] - c)

    def frame(self, t, q, g):
        c, r, pts = self.target.at(t)
        arm = self.arm
        arm.d.mocap_pos[arm.mocap] = c
        q4 = np.zeros(4)
        mujoco.mju_mat2Quat(q4, r.flatten())
        arm.d.mocap_quat[arm.mocap] = q4
        mujoco.mj_forward(arm.m, arm.d)
        cp, cr = arm.camera_pose()
        for i, (p, pd, pdd) in enumerate(pts):
            g.pi[3 * i:3 * i + 3] = p.tolist()
            g.pi_dot[3 * i:3 * i + 3] = pd.tolist()
            g.pi_ddot[3 * i:3 * i + 3] = pdd.tolist()
        g.pi_len, g.points, g.master_joints = 3 * len(pts), len(pts), 0
        g.master_tip[:] = (c + r @ self.dc).tolist()
        g.slave_tip[:] = cp.tolist()
        cam = self.camera
        dots = []
        for p, _, _ in pts:
            pc = cr.T @ (p - cp)
            # A point behind the camera is not drawn.
            if pc[2] > 0:
                dots.append((cam.f * pc[0] / pc[2] + cam.cu, cam.f * pc[1] / pc[2] + cam.cv))
        return cam.draw_pixels(dots)


class Arm:
    """The arm in MuJoCo, with the torque's rule of docs/wire.md."""

    def __init__(self, sc, mjcf):
        self.m = mujoco.MjModel.from_xml_path(mjcf)
        self.d = mujoco.MjData(self.m)
        self.n = self.m.nu
        sl = sc["slave"]
        if "q0_deg" in sl:
            for i in range(self.n):
                hinge = self.m.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE
                self.d.qpos[i] = math.radians(sl["q0_deg"][i]) if hinge else sl["q0_deg"][i]
        else:
            # The planar SLAVE starts at the MASTER's start plus its offset.
            q_start = sc["master"].get("q_start_deg", [0.0, 0.0])
            off = sl.get("initial_offset_deg", [0.0, 0.0])
            self.d.qpos[:2] = [math.radians(q_start[i] + off[i]) for i in range(2)]
            self.d.qvel[:2] = sl.get("initial_velocity", [0.0, 0.0])
        self.limit = sc["arm"].get("torque_limit", 0.0) or math.inf
        self.ctrl_lo = [self.m.actuator_ctrlrange[i][0] if self.m.actuator_ctrllimited[i]
                        else -math.inf for i in range(self.n)]
        self.ctrl_hi = [self.m.actuator_ctrlrange[i][1] if self.m.actuator_ctrllimited[i]
                        else math.inf for i in range(self.n)]
        self.damping = sc.get("supervisor", {}).get("hold_damping", 20.0)
        # A serial arm's camera site and target body (the planar MJCF has neither).
        self.cam = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_SITE, "camera")
        body = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, "target")
        self.mocap = self.m.body_mocapid[body] if body >= 0 else -1
        mujoco.mj_forward(self.m, self.d)

    def gravity(self):
        """g(q): MuJoCo's bias force with the joints at rest."""
        qd = self.d.qvel.copy()
        self.d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, self.d)
        g = self.d.qfrc_bias[: self.n].copy()
        self.d.qvel[:] = qd
        mujoco.mj_forward(self.m, self.d)
        return g

    def saturate(self, tau):
        return [max(self.ctrl_lo[i], min(self.ctrl_hi[i], max(-self.limit, min(self.limit, u))))
                for i, u in enumerate(tau)]

    def step(self, tau, hold):
        if hold:
            g = self.gravity()
            tau = self.saturate([-self.damping * self.d.qvel[i] + g[i] for i in range(self.n)])
        self.d.ctrl[: self.n] = tau
        mujoco.mj_step(self.m, self.d)
        return tau

    def camera_pose(self):
        return self.d.site_xpos[self.cam].copy(), self.d.site_xmat[self.cam].reshape(3, 3).copy()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", required=True, help="the run's --instance")
    ap.add_argument("--mjcf", required=True, help="the arm, from `vservo model --mjcf`")
    ap.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep",
                    help="the run's --mode")
    ap.add_argument("--ready-timeout", type=float, default=30.0, help="s to wait for the run")
    a = ap.parse_args()
    realtime = a.mode == "realtime"

    text = wait_for_scenario(a.instance, a.ready_timeout)
    if text is None:
        print(f"plant.py: no run of instance {a.instance} for this account", file=sys.stderr)
        return 1
    sc = tomllib.loads(text.decode())
    rate = sc.get("run", {}).get("rate_hz", 1000.0)
    dt = 1.0 / rate
    steps = int(round((sc["master"]["maneuver_time"] + sc.get("run", {}).get("settle_time", 2.0)) * rate))
    arm, camera = Arm(sc, a.mjcf), Camera(sc)
    if abs(arm.m.opt.timestep - dt) > 1e-15:
        print(f"plant.py: {a.mjcf} steps {arm.m.opt.timestep} s, the run {dt} s", file=sys.stderr)
        return 2
    serial = "links" in sc.get("arm", {}) or "urdf" in sc.get("arm", {})
    if serial != (arm.cam >= 0 and arm.mocap >= 0):
        print(f"plant.py: {a.mjcf} is not the MJCF of the run's scenario "
              f"`{sc.get('name', '?')}` (`vservo model --scenario S --mjcf`)", file=sys.stderr)
        return 2
    world = Serial(sc, arm, camera) if serial else Planar(sc, camera)

    run = Services(a.instance)
    state_out = run.pubsub("plant/state", PlantState).publisher_builder().create()
    truth_out = run.pubsub("plant/truth", GroundTruth).publisher_builder().create()
    frames = run.pubsub("camera/frame", iox2.Slice[ctypes.c_uint8], FrameHeader, 4)
    frame_out = frames.publisher_builder().initial_max_slice_len(camera.w * camera.h).create()
    frame_wake = run.event("camera/frame").notifier_builder().create()
    torque_in = run.pubsub("controller/torque", Torque).subscriber_builder().buffer_size(64).create()
    torque_wake = run.event("controller/torque").listener_builder().create()
    verdicts = Verdicts(run, SILENCE_REALTIME_S if realtime else SILENCE_LOCKSTEP_S)
    link = Link(run, ROLE_PLANT, "plant.py",
                layout(PlantState, GroundTruth, FrameHeader, Torque, Command, Hello), fnv1a(text))
    if not link.wait_start(a.ready_timeout):
        link.hello(HELLO_EXIT, 0)
        return 0
    verdicts.heard = time.monotonic()

    n = arm.n
    applied, rx_prev, hold, rejected = [0.0] * n, 0, 0, 0
    last_beat = 0.0
    period = int(round(1e9 / rate))
    t0 = now_ns() + period
    k = 0
    while True:
        t = k * dt
        g = GroundTruth()
        img = world.frame(t, arm.d.qpos[:n], g)
        tick = 0
        if realtime:
            # Tick k; woken a whole period late, the schedule moves on by
            # whole periods rather than replaying the ticks it missed.
            tick = t0 + k * period
            late = now_ns() - tick
            if late > period:
                t0 += (late // period) * period
                tick = t0 + k * period
            while (left := tick - now_ns()) > 0:
                time.sleep(left / 1e9)
        # Publish step k: the state and the truth without a wake-up, then the frame.
        t_pub = now_ns()
        s = PlantState(step=k, t_pub_ns=t_pub, sim_time=t, tick_ns=tick, torque_rx_ns=rx_prev,
                       hold=hold, last=int(k >= steps), rejected_torques=rejected, joints=n)
        s.q[:n] = arm.d.qpos[:n].tolist()
        s.qd[:n] = arm.d.qvel[:n].tolist()
        s.applied_torque[:n] = applied
        state_out.loan_uninit().write_payload(s).send()
        g.step, g.t_pub_ns = k, t_pub
        truth_out.loan_uninit().write_payload(g).send()
        f = frame_out.loan_slice_uninit(camera.w * camera.h)
        h = f.user_header().contents
        h.step, h.t_pub_ns, h.capture_step = k, t_pub, k
        h.width, h.height, h.dropped = camera.w, camera.h, 0
        px = f.payload()
        ctypes.memmove(px.as_ptr(), img.ctypes.data, camera.w * camera.h)
        f.assume_init().send()
        frame_wake.notify()
        link.published[0] += 1
        link.published[1] += 1
        link.published[2] += 1
        # Torque k, the commands meanwhile: in lockstep waited for, in
        # realtime taken if it is in by tick k + 1 less 50 µs.
        tau, stop, resync, rx = None, False, False, 0
        due = tick + period - 50_000
        while tau is None and not stop and not resync:
            if realtime and now_ns() >= due:
                break
            if time.monotonic() - last_beat >= 0.05:
                link.hello(HELLO_ALIVE, k)
                last_beat = time.monotonic()
            while (cmd := link.command()) is not None:
                if cmd == CMD_STOP:
                    stop = True
                elif cmd == CMD_HOLD and hold != HOLD_SUPERVISOR_SILENT:
                    hold = 1
                elif cmd == CMD_RELEASE and hold != HOLD_SUPERVISOR_SILENT:
                    hold = 0
                elif cmd == CMD_RESYNC:
                    # A restarted stage missed step k: publish it again.
                    resync = True
            while (smp := torque_in.receive()) is not None:
                tq = smp.payload().contents
                if tq.step == k:
                    tau, rx = list(tq.tau[:n]), now_ns()
                del smp
            if tau is None and not stop and not resync:
                wait_ns = max(0, due - now_ns()) if realtime else 10_000_000
                torque_wake.timed_wait(iox2.Duration.from_nanos(min(wait_ns, 10_000_000)))
        if resync and tau is None and not realtime:
            continue
        if stop or k >= steps:
            break
        verdicts.drain()
        if realtime and verdicts.hold_if_silent(k):
            hold = HOLD_SUPERVISOR_SILENT
        # Lockstep: never more than 256 steps ahead of the newest verdict.
        while (not realtime and not stop and hold != HOLD_SUPERVISOR_SILENT
               and k > (verdicts.judged or 0) + LOCKSTEP_LEAD):
            if verdicts.hold_if_silent(k):
                hold = HOLD_SUPERVISOR_SILENT
                break
            if time.monotonic() - last_beat >= 0.05:
                link.hello(HELLO_ALIVE, k)
                last_beat = time.monotonic()
            while (cmd := link.command()) is not None:
                stop = stop or cmd == CMD_STOP
            # The status service has no wake-up: look again in 5 ms.
            time.sleep(0.005)
            verdicts.drain()
        if stop:
            break
        if tau is None:
            # A deadline miss: the torque applied before is held.
            link.deadline_misses += 1
        elif all(math.isfinite(u) for u in tau):
            applied = arm.saturate(tau)
        else:
            rejected += 1
        applied = arm.step(applied, hold)
        rx_prev = rx
        k += 1
    link.hello(HELLO_EXIT, k)
    return 0


if __name__ == "__main__":
    sys.exit(main())
