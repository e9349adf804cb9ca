#!/usr/bin/env python3
"""MuJoCo's M, c and g beside vservo's, at the same states:
`mujoco_dynamics.py ARM.xml STATES.json`, with ARM.xml from
`vservo model --scenario S --mjcf` and STATES.json a list of
`vservo model --scenario S --q … --qd … --json` outputs. For each state
MuJoCo gives M (`mj_fullM`, armature included), g (`qfrc_bias` at q̇ = 0)
and c = C q̇ (`qfrc_bias` at q̇ less g); the camera site's pose is compared
with vservo's `camera_pose` where there is one. Prints one JSON line: the
largest difference of each, relative to the largest entry of vservo's."""

import json
import sys

import mujoco
import numpy as np


def main() -> int:
    model = mujoco.MjModel.from_xml_path(sys.argv[1])
    data = mujoco.MjData(model)
    states = json.load(open(sys.argv[2]))
    worst = {"m": 0.0, "c": 0.0, "g": 0.0, "camera_pose": 0.0}
    scale = {k: 0.0 for k in worst}
    for s in states:
        q, qd = np.array(s["q"]), np.array(s["qd"])
        n = len(q)
        data.qpos[:n] = q
        data.qvel[:n] = 0.0
        mujoco.mj_forward(model, data)
        g = data.qfrc_bias[:n].copy()
        m = np.zeros((model.nv, model.nv))
        try:  # MuJoCo 4: (model, data, dst); 3: (model, dst, data.qM)
            mujoco.mj_fullM(model, data, m)
        except TypeError:
            mujoco.mj_fullM(model, m, data.qM)
        data.qvel[:n] = qd
        mujoco.mj_forward(model, data)
        c = data.qfrc_bias[:n] - g
        ours = {"m": np.array(s["m"]), "c": np.array(s["c"]), "g": np.array(s["g"])}
        theirs = {"m": m[:n, :n], "c": c, "g": g}
        if "camera_pose" in s and model.nsite > 0:
            sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "camera")
            if sid >= 0:
                t = np.eye(4)
                t[:3, :3] = data.site_xmat[sid].reshape(3, 3)
                t[:3, 3] = data.site_xpos[sid]
                ours["camera_pose"] = np.array(s["camera_pose"])
                theirs["camera_pose"] = t
        for k in ours:
            worst[k] = max(worst[k], float(np.max(np.abs(ours[k] - theirs[k]))))
            scale[k] = max(scale[k], float(np.max(np.abs(ours[k]))))
    out = {"states": len(states), "nq": model.nq, "mujoco": mujoco.__version__}
    for k in worst:
        out[k] = worst[k] / scale[k] if scale[k] > 0 else worst[k]
        out[k + "_abs"] = worst[k]
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
