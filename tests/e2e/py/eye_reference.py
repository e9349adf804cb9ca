"""The robotics toolbox's Puma 560 with an eye-in-hand pinhole camera, for a
vservo scenario file (first argument) at the states in a JSON file (second
argument): M(q), C(q, qd) qd, g(q), the flange and camera poses, the image
features of the scenario's target points, J_R and J_T, as JSON on stdout.

The arm is the toolbox's own model (not the scenario's DH table); the camera
is written here from the textbook formulas: u = f X/Z + c_u, v = f Y/Z + c_v,
the interaction matrix of a point times the toolbox's Jacobian in the camera
frame (jacobe, with the hand-eye transform as the tool)."""
import json
import sys
import tomllib

import numpy as np
import roboticstoolbox as rtb
from spatialmath import SE3


def pose(p):
    """[x, y, z, roll, pitch, yaw] (m, deg) as R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return SE3.Trans(p[0], p[1], p[2]) * SE3.RPY(p[3:], unit="deg", order="zyx")


with open(sys.argv[1], "rb") as f:
    sc = tomllib.load(f)
with open(sys.argv[2]) as f:
    states = json.load(f)

cam = sc["camera"]
focal = cam["focal_length"] * cam["scale"]
hand_eye = pose(cam.get("hand_eye", [0.0] * 6))
target = pose(sc["target"].get("pose", [0.0] * 6))
points = [target * np.array(p) for p in sc["target"]["points"]]

puma = rtb.models.DH.Puma560().nofriction(coulomb=True, viscous=True)
puma.tool = hand_eye
out = []
for s in states:
    q, qd = np.array(s["q"]), np.array(s["qd"])
    t_wc = puma.fkine(q)  # the tool is the camera
    r_cw = t_wc.R.T
    # The camera frame's velocity (v, w) in the camera frame per joint rate.
    j_cam = puma.jacobe(q)
    feats, j_r, j_t = [], [], []
    for p in points:
        x_c = (t_wc.inv() * p).flatten()
        X, Y, Z = x_c
        x, y = X / Z, Y / Z
        feats += [focal * x, focal * y]  # pixels from the principal point
        lmat = focal * np.array([
            [-1 / Z, 0, x / Z, x * y, -(1 + x * x), y],
            [0, -1 / Z, y / Z, 1 + y * y, -x * y, -x],
        ])
        j_r += (lmat @ j_cam).tolist()
        j_t.append(focal / Z * np.array([[1, 0, -x], [0, 1, -y]]) @ r_cw)
    np_ = len(points)
    jt_full = np.zeros((2 * np_, 3 * np_))
    for i, b in enumerate(j_t):
        jt_full[2 * i:2 * i + 2, 3 * i:3 * i + 3] = b
    puma.tool = SE3()
    out.append({
        "m": puma.inertia(q).tolist(),
        "c": (puma.coriolis(q, qd) @ qd).tolist(),
        "g": puma.gravload(q).tolist(),
        "flange_pose": puma.fkine(q).A.tolist(),
        "camera_pose": t_wc.A.tolist(),
        "features": feats,
        "j_r": j_r,
        "j_t": jt_full.tolist(),
    })
    puma.tool = hand_eye
json.dump(out, sys.stdout)
