#!/usr/bin/env python3
"""Every frame that crosses one network interface, raw, into a file: what
someone on that wire would see. Binds an AF_PACKET socket to `--interface`
(root), prints "ready", and captures until stdin closes or `--seconds` pass.
"""

import argparse
import select
import socket
import sys
import time

ETH_P_ALL = 0x0003


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--interface", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seconds", type=float, default=120.0)
    a = ap.parse_args()
    s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
    s.bind((a.interface, 0))
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 24)
    frames, total = 0, 0
    t0 = time.monotonic()
    print("ready", flush=True)
    with open(a.out, "wb") as out:
        while time.monotonic() - t0 < a.seconds:
            r, _, _ = select.select([s, sys.stdin], [], [], 0.5)
            if sys.stdin in r and not sys.stdin.buffer.read1(1):
                break
            if s in r:
                b = s.recv(1 << 16)
                out.write(b)
                frames += 1
                total += len(b)
    print(f"frames {frames} bytes {total}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
