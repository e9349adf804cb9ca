#!/usr/bin/env python3
"""A Zenoh client that is not one of the run's, as a machine on the network
would be one: it connects to the run's router with eclipse-zenoh from PyPI,
with no certificate, with one of another CA, or with a valid stage
certificate, then puts tau = (50, -50) on controller/torque every
millisecond and listens to plant/state, until the run's router goes or
`--seconds` pass. It prints one JSON line: whether it connected, how many
torques it put and how many states it read.

It declares a publisher for each torque and puts at once: a publisher
kept declared stops sending once the router has told its session that no
subscriber it may see matches (Zenoh's write-side filtering, which the
router's access control feeds by hiding the plant's subscriber from it),
so its torques would reach the router only in its first milliseconds. A
fresh publisher sends before that answer comes, so every torque reaches
the router, as a client that ignores the filtering would send them, and
on the declared key expression the router judges them by its per-link
cache, where the run counts refusals.
"""

import argparse
import ctypes
import json
import sys
import time

import zenoh

f64, u32, u64 = ctypes.c_double, ctypes.c_uint32, ctypes.c_uint64


class Torque(ctypes.Structure):
    _fields_ = [
        ("step", u64), ("t_pub_ns", u64), ("t_features_rx_ns", u64), ("t_ctrl_ns", u64),
        ("tau", f64 * 7), ("saturated", u32), ("held", u32),
        ("joints", u32), ("reserved", u32),
    ]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--endpoint", required=True)
    ap.add_argument("--instance", required=True)
    ap.add_argument("--ca")
    ap.add_argument("--cert")
    ap.add_argument("--key")
    ap.add_argument("--seconds", type=float, default=20.0)
    a = ap.parse_args()
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([a.endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("connect/timeout_ms", "{ router: 3000, peer: 3000, client: 3000 }")
    if a.ca:
        c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(a.ca))
    if a.cert:
        c.insert_json5("transport/link/tls/connect_certificate", json.dumps(a.cert))
        c.insert_json5("transport/link/tls/connect_private_key", json.dumps(a.key))
        c.insert_json5("transport/link/tls/enable_mtls", "true")
    try:
        s = zenoh.open(c)
    except Exception as e:  # the router would not have it
        print(json.dumps({"connected": False, "error": str(e)}), flush=True)
        return 0
    read = [0]
    key = f"vservo/{a.instance}"
    sub = s.declare_subscriber(f"{key}/plant/state", lambda _s: read.__setitem__(0, read[0] + 1))
    torque = f"{key}/controller/torque"
    t = Torque(joints=2)
    t.tau[0], t.tau[1] = 50.0, -50.0
    put, k = 0, 0
    t0 = time.monotonic()
    print(json.dumps({"connected": True}), flush=True)
    while time.monotonic() - t0 < a.seconds:
        t.step = k
        k += 1
        try:
            pub = s.declare_publisher(torque)
            pub.put(bytes(t))
            pub.undeclare()
        except Exception:
            break
        put += 1
        time.sleep(0.001)
    sub.undeclare()
    s.close()
    print(json.dumps({"connected": True, "put": put, "read": read[0]}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
