#!/usr/bin/env python3
"""A stray publisher on a live run, as a process of the run's own account
would be one: it opens the run's services with iceoryx2 from PyPI and
publishes what would move the arm or stop a stage. With `--torque` it
answers every PlantState it reads at once with tau = (50, -50), racing the
controller; with `--stop` it tries to send CMD_STOP on supervisor/command,
whose one publisher slot the live run's supervisor holds. It runs
until the run's state stops coming, or `--seconds` at most, and prints how
many samples it sent.
"""

import argparse
import ctypes
import os
import sys
import time

import iceoryx2 as iox2

u32, u64, f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double
MAX_JOINTS = 7
CMD_STOP = 3


class PlantState(ctypes.Structure):
    _fields_ = [
        ("step", u64), ("t_pub_ns", u64), ("sim_time", f64), ("tick_ns", u64),
        ("q", f64 * MAX_JOINTS), ("qd", f64 * MAX_JOINTS),
        ("applied_torque", f64 * MAX_JOINTS), ("torque_rx_ns", u64),
        ("hold", u32), ("last", u32), ("rejected_torques", u64),
        ("joints", u32), ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::PlantState::v2"


class Torque(ctypes.Structure):
    _fields_ = [
        ("step", u64), ("t_pub_ns", u64), ("t_features_rx_ns", u64), ("t_ctrl_ns", u64),
        ("tau", f64 * MAX_JOINTS), ("saturated", u32), ("held", u32),
        ("joints", u32), ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::Torque::v2"


class Command(ctypes.Structure):
    _fields_ = [("seq", u64), ("kind", u32), ("reason", u32)]

    @staticmethod
    def type_name() -> str:
        return "vservo::Command::v1"


def config():
    uid = os.geteuid()
    root = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"vservo-{uid}", "iceoryx2")
    c = iox2.config.default()
    c.global_cfg.root_path = iox2.Path.new(root + "/")
    c.global_cfg.prefix = iox2.FileName.new(f"iox2u{uid}_")
    return c


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--instance", required=True)
    ap.add_argument("--torque", action="store_true")
    ap.add_argument("--stop", action="store_true")
    ap.add_argument("--seconds", type=float, default=30.0)
    a = ap.parse_args()
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().config(config()).create(iox2.ServiceType.Ipc)
    name = lambda s: iox2.ServiceName.new(f"vservo/{a.instance}/{s}")  # noqa: E731

    def opened(builder):
        # The run makes its services as its stages start: until then, again.
        t0 = time.monotonic()
        while True:
            try:
                return builder.open()
            except Exception:
                if time.monotonic() - t0 > a.seconds:
                    raise
                time.sleep(0.01)

    def publishers(s):
        # The run's settings (docs/wire.md): a foreign process must match them.
        return 1 if s.startswith("supervisor/") else 6 if s == "hello" else 2

    def service(s, payload):
        b = node.service_builder(name(s)).publish_subscribe(payload)
        b = b.max_publishers(publishers(s)).max_subscribers(12).max_nodes(16)
        b = b.subscriber_max_buffer_size(1024).subscriber_max_borrowed_samples(2)
        return opened(b.history_size(0).enable_safe_overflow(True))

    def event(s):
        return opened(
            node.service_builder(name(s)).event().max_notifiers(publishers(s) + 2).max_listeners(12).max_nodes(16)
        )

    states = service("plant/state", PlantState).subscriber_builder().buffer_size(16).create()
    torque_out = service("controller/torque", Torque).publisher_builder().create()
    torque_wake = event("controller/torque").notifier_builder().create()
    command_out = None
    command_wake = event("supervisor/command").notifier_builder().create()
    sent, seq = 0, 1 << 40
    t0 = last_state = time.monotonic()
    print("ready", flush=True)
    while time.monotonic() - t0 < a.seconds and time.monotonic() - last_state < 2.0:
        got = False
        while (s := states.receive()) is not None:
            k = s.payload().contents.step
            s.delete()
            got = True
            if a.torque:
                t = Torque(step=k, joints=2)
                t.tau[0], t.tau[1] = 50.0, -50.0
                torque_out.loan_uninit().write_payload(t).send()
                torque_wake.notify()
                sent += 1
        if got and a.stop and command_out is None:
            # The run is live, so its supervisor holds the one publisher
            # slot of its command service: this one must be refused.
            try:
                command_out = service("supervisor/command", Command).publisher_builder().create()
            except Exception as e:
                print(f"no publisher on supervisor/command: {e}", flush=True)
                print(f"sent {sent}", flush=True)
                return 0
        if got:
            last_state = time.monotonic()
            if a.stop:
                seq += 1
                command_out.loan_uninit().write_payload(Command(seq=seq, kind=CMD_STOP, reason=0)).send()
                command_wake.notify()
                sent += 1
        time.sleep(0.001)
    print(f"sent {sent}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
