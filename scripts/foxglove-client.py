#!/usr/bin/env python3
"""A minimal Foxglove WebSocket client (subprotocol foxglove.sdk.v1, the Foxglove SDK's form of foxglove.websocket.v1), to
check `vservo run --foxglove`: it subscribes to every advertised channel and
prints one JSON line {topic: messages received} after SECONDS, or as soon as
every topic in --need has a message. With --stall it subscribes and then
never reads: a viewer that has stopped.

Usage: foxglove-client.py ws://HOST:PORT [--seconds S] [--need T1,T2,...] [--stall]"""

import argparse
import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--need", default="")
    ap.add_argument("--stall", action="store_true")
    # Read until the server closes the connection, and say how it did.
    ap.add_argument("--until-close", action="store_true")
    a = ap.parse_args()
    need = set(t for t in a.need.split(",") if t)
    counts, topics, subscribed, closed = {}, {}, False, None
    deadline = time.monotonic() + a.seconds
    with connect(a.url, subprotocols=["foxglove.sdk.v1"], open_timeout=10,
                 max_size=None) as ws:
        while time.monotonic() < deadline:
            try:
                msg = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
            except TimeoutError:
                break
            except ConnectionClosed as e:
                # The run ended and its server with it: 1006 (abnormal)
                # when no close frame came.
                closed = {"code": e.rcvd.code if e.rcvd else 1006,
                          "reason": e.rcvd.reason if e.rcvd else ""}
                break
            if isinstance(msg, str):
                m = json.loads(msg)
                if m.get("op") == "advertise":
                    subs = []
                    for c in m["channels"]:
                        sid = len(topics) + 1
                        topics[sid] = c["topic"]
                        subs.append({"id": sid, "channelId": c["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    subscribed = True
                    if a.stall:
                        # A viewer that stopped reading: the server must not wait for it.
                        time.sleep(max(0.0, deadline - time.monotonic()))
                        break
                continue
            if msg[0] == 0x01:
                sid, _ts = struct.unpack_from("<IQ", msg, 1)
                t = topics.get(sid, "?")
                counts[t] = counts.get(t, 0) + 1
                if need and all(counts.get(n, 0) > 0 for n in need) and not a.until_close:
                    break
    print(json.dumps({"subscribed": subscribed, "advertised": sorted(topics.values()), "counts": counts,
                      "closed": closed}))
    if need and not all(counts.get(n, 0) > 0 for n in need):
        sys.exit(1)


if __name__ == "__main__":
    main()
