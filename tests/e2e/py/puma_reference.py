"""The robotics toolbox's Puma 560 at the states in the JSON file named by
the first argument:
M(q), C(q, qd) qd, g(q) and the flange pose, as JSON on stdout. An
independent implementation (Corke's roboticstoolbox-python) for vservo's
Newton-Euler dynamics and DH kinematics to be checked against."""
import json
import sys

import numpy as np
import roboticstoolbox as rtb

puma = rtb.models.DH.Puma560().nofriction(coulomb=True, viscous=True)
out = []
with open(sys.argv[1]) as f:
    states = json.load(f)
for s in states:
    q, qd = np.array(s["q"]), np.array(s["qd"])
    out.append({
        "m": puma.inertia(q).tolist(),
        "c": (puma.coriolis(q, qd) @ qd).tolist(),
        "g": puma.gravload(q).tolist(),
        "flange_pose": puma.fkine(q).A.tolist(),
    })
json.dump(out, sys.stdout)
