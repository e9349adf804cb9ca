"""Pinocchio's M, c, g, tip placement and world Jacobian of a URDF arm at
random states within its limits: the reference `vservo model` is tested
against.

    python pinocchio_reference.py ROBOT.urdf TIP_LINK COUNT SEED

prints JSON: the chain's limits (lower, upper, velocity, effort), the
joints locked, and states, one entry per state: q, qd, m, c, g, tip (4 × 4)
and jacobian (6 × n, linear rows first, world axes at the tip's origin). Joints
off the chain from the root to TIP_LINK are locked at zero (the nearest
limit when zero is outside them), as vservo holds them.
"""

import json
import sys

import numpy as np
import pinocchio as pin


def main():
    path, tip, count, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    full = pin.buildModelFromUrdf(path)
    frame = full.getFrameId(tip)
    chain = set()
    j = full.frames[frame].parentJoint
    while j != 0:
        chain.add(j)
        j = full.parents[j]
    lock, q_lock = [], pin.neutral(full)
    for j in range(1, full.njoints):
        if j not in chain:
            lock.append(j)
            i = full.joints[j].idx_q
            q_lock[i] = min(max(0.0, full.lowerPositionLimit[i]), full.upperPositionLimit[i])
    model = pin.buildReducedModel(full, lock, q_lock) if lock else full
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    data = model.createData()
    frame = model.getFrameId(tip)
    rng = np.random.default_rng(seed)
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    out = []
    for _ in range(count):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1.5, 1.5, model.nv)
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        g = pin.computeGeneralizedGravity(model, data, q)
        c = pin.rnea(model, data, q, qd, np.zeros(model.nv)) - g
        pin.framesForwardKinematics(model, data, q)
        tip_pose = data.oMf[frame].homogeneous
        jac = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        out.append(
            {
                "q": q.tolist(),
                "qd": qd.tolist(),
                "m": m.tolist(),
                "c": c.tolist(),
                "g": g.tolist(),
                "tip": tip_pose.tolist(),
                "jacobian": jac.tolist(),
            }
        )
    limits = {
        "lower": model.lowerPositionLimit.tolist(),
        "upper": model.upperPositionLimit.tolist(),
        "velocity": model.velocityLimit.tolist(),
        "effort": model.effortLimit.tolist(),
    }
    locked = [full.names[j] for j in lock]
    print(json.dumps({"limits": limits, "locked": locked, "states": out}))


if __name__ == "__main__":
    main()
