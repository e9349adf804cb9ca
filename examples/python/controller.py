#!/usr/bin/env python3
"""A controller stage for vservo written in Python: Kelly's visual PD.

It takes the controller role of a run started with `vservo run --external
controller` (docs/wire.md is its contract) on the paper's two-link arm and
runs the simplest visual servo law there is, the transpose-Jacobian PD of
Kelly et al. (2000): u = J_Rᵀ K_p ξ̃ − K_v q̇ + ĝ(q), saturated at the
torque limit. Its gains, the camera and the arm come from the run's
validated scenario (the run folder of this account), and its hello declares
its law as `external`: the supervisor then watches the run without a
Lyapunov guarantee, on the raw feature error, and the report says so.

    vservo run --scenario certified --external controller --instance cell1 &
    python3 examples/python/controller.py --instance cell1
"""

import argparse
import math
import sys
import tomllib

import iceoryx2 as iox2

from vservo_wire import (
    ROLE_CONTROLLER, Command, Features, GroundTruth, Hello, Link, PlantState, Services, Torque,
    fnv1a, layout, now_ns, wait_for_scenario,
)

# What the hello's `scenario` fingerprint covers after the scenario's TOML:
# the law this stage runs, `external` for one that is not vservo's.
LAW_LINE = b'law = "external"\n'


class Kelly:
    """u = J_Rᵀ K_p ξ̃ − K_v q̇ + ĝ(q) on the two-link arm, from the scenario."""

    def __init__(self, sc):
        arm, cam, ctl = sc["arm"], sc["camera"], sc["controller"]
        s_len, s_mass = ctl["model_length_scale"], ctl["model_mass_scale"]
        self.l1, self.l2 = (v * s_len for v in arm["lengths"])
        self.m1, self.m2 = (v * s_mass for v in arm["masses"])
        self.g = arm["gravity"]
        self.limit = arm["torque_limit"] if arm["torque_limit"] > 0 else math.inf
        self.alpha_lambda = cam["focal_length"] * cam["scale"]
        self.kp, self.kv = ctl["kelly_kp"], ctl["kelly_kv"]
        self.centroid = ctl["feature_set"] == "centroid"
        # ξ_d: the SLAVE pose equal to the MASTER's (docs/wire.md, the pixels).
        a = self.alpha_lambda / cam["plane_distance"] * 0.5 * sc["target"]["segment_length"]
        self.xi_d = [0.0, 0.0] if self.centroid else [a, 0.0, -a, 0.0]
        self.last = None  # the last usable (points, depth)
        self.tau = [0.0, 0.0]

    def jp(self, q1, q2):
        s1, c1 = math.sin(q1), math.cos(q1)
        s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
        return [[-self.l1 * s1 - self.l2 * s12, -self.l2 * s12],
                [self.l1 * c1 + self.l2 * c12, self.l2 * c12]]

    def gravity(self, q1, q2):
        lc1, lc2 = 0.5 * self.l1, 0.5 * self.l2
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        g2 = self.m2 * lc2 * self.g * c12
        return [(self.m1 * lc1 + self.m2 * self.l1) * self.g * c1 + g2, g2]

    def point_jr(self, x, y, k, phi, jp):
        """∂(x, y)/∂q of one image point (docs/wire.md's planar pixels)."""
        s, c = math.sin(phi), math.cos(phi)
        rx = [-k * (c * jp[0][j] + s * jp[1][j]) for j in range(2)]
        ry = [-k * (s * jp[0][j] - c * jp[1][j]) for j in range(2)]
        return [[-y + rx[0], -y + rx[1]], [x + ry[0], x + ry[1]]]

    def step(self, state, f):
        """Torque for PlantState k and Features k: (tau, saturated, held)."""
        pts = list(f.points[:4])
        if f.valid and f.depth > 0 and all(math.isfinite(v) for v in pts + [f.depth]):
            self.last = (pts, f.depth)
        if self.last is None:
            return self.tau, 0, 1
        (xp, yp, xm, ym), depth = self.last
        q1, q2 = state.q[0], state.q[1]
        k = self.alpha_lambda / depth
        jp = self.jp(q1, q2)
        jplus = self.point_jr(xp, yp, k, q1 + q2, jp)
        jminus = self.point_jr(xm, ym, k, q1 + q2, jp)
        if self.centroid:
            jr = [[0.5 * (jplus[r][j] + jminus[r][j]) for j in range(2)] for r in range(2)]
            xi = [0.5 * (xp + xm), 0.5 * (yp + ym)]
        else:
            jr = jplus + jminus
            xi = [xp, yp, xm, ym]
        err = [d - v for d, v in zip(self.xi_d, xi)]
        g = self.gravity(q1, q2)
        raw = [sum(jr[r][j] * err[r] for r in range(len(err))) * self.kp
               - state.qd[j] * self.kv + g[j] for j in range(2)]
        if not all(math.isfinite(u) for u in raw):
            return self.tau, 0, 1
        self.tau = [max(-self.limit, min(self.limit, u)) for u in raw]
        return self.tau, int(self.tau != raw), 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instance", required=True, help="the run's --instance")
    ap.add_argument("--ready-timeout", type=float, default=30.0, help="s to wait for the run")
    a = ap.parse_args()

    text = wait_for_scenario(a.instance, a.ready_timeout)
    if text is None:
        print(f"controller.py: no run of instance {a.instance} for this account", file=sys.stderr)
        return 1
    sc = tomllib.loads(text.decode())
    arm = sc.get("arm", {})
    why = ("links" in arm or "urdf" in arm) and (
        f"the run's scenario `{sc.get('name', '?')}` is a serial arm; this example runs the "
        "paper's two-link arm only")
    law = None if why else Kelly(sc)

    run = Services(a.instance)
    states_in = run.pubsub("plant/state", PlantState).subscriber_builder().buffer_size(16).create()
    features = run.pubsub("vision/features", Features)
    features_in = features.subscriber_builder().buffer_size(16).create()
    features_wake = run.event("vision/features").listener_builder().create()
    torque_out = run.pubsub("controller/torque", Torque).publisher_builder().create()
    torque_wake = run.event("controller/torque").notifier_builder().create()
    # The controller's samples (docs/wire.md, the layout fingerprint).
    fingerprints = layout(PlantState, GroundTruth, Features, Torque, Command, Hello)
    link = Link(run, ROLE_CONTROLLER, "controller.py", fingerprints, fnv1a(text + LAW_LINE))

    if not link.wait_start(a.ready_timeout):
        return 0
    if why:
        # Refused at the start, rather than sending torques the arm cannot use.
        print(f"controller.py: {why}", file=sys.stderr)
        return 2

    # PlantState k comes before Features k and wakes no one: it is taken
    # when Features k arrive, and kept by step until then.
    states, step, last_beat = {}, 0, 0.0
    while True:
        features_wake.timed_wait(iox2.Duration.from_millis(10))
        while (sample := features_in.receive()) is not None:
            rx = now_ns()
            f = sample.payload().contents
            while (s := states_in.receive()) is not None:
                st = s.payload().contents
                states[st.step] = PlantState.from_buffer_copy(st)
            state = states.pop(f.step, None)
            for old in [k for k in states if k < f.step]:
                del states[old]
            if state is None:
                continue
            tau, saturated, held = law.step(state, f)
            t = Torque(step=f.step, t_pub_ns=f.t_pub_ns, t_features_rx_ns=rx,
                       saturated=saturated, held=held, joints=2)
            t.tau[0], t.tau[1] = tau
            t.t_ctrl_ns = now_ns()
            torque_out.loan_uninit().write_payload(t).send()
            torque_wake.notify()
            link.published[0] += 1
            step = f.step
            del sample
        stopped, last_beat = link.beat_or_stop(step, last_beat)
        if stopped:
            return 0


if __name__ == "__main__":
    sys.exit(main())
