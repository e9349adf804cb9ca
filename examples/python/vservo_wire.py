"""What every Python stage of a vservo run shares (docs/wire.md is the
contract): the samples as ctypes structures, their layout fingerprints, the
iceoryx2 configuration of this account's runs, the services opened with the
run's settings, and the run's validated scenario.
"""

import ctypes
import glob
import os
import sys
import time
import tomllib

import iceoryx2 as iox2

PROTOCOL_VERSION = 7
ROLE_PLANT, ROLE_VISION, ROLE_CONTROLLER = 1, 2, 3
HELLO_READY, HELLO_ALIVE, HELLO_EXIT = 1, 2, 3
CMD_START, CMD_STOP, CMD_REFUSE = 1, 3, 6

u32, u64, f64 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


def run_folder(instance):
    """The newest run folder of `instance` in this account's folder
    (docs/wire.md, "Where a run's files are"), or None."""
    base = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"vservo-{os.getuid()}")
    found = glob.glob(os.path.join(base, f"run-{instance}-*", "scenario.toml"))
    return os.path.dirname(max(found, key=os.path.getmtime)) if found else None


def run_scenario_text(instance):
    """The run's validated scenario as the supervisor wrote it (its
    canonical TOML), or None where it cannot be read (a stage of another
    account, or a supervisor of another version)."""
    d = run_folder(instance)
    try:
        with open(os.path.join(d, "scenario.toml"), "rb") as f:
            return f.read()
    except (OSError, TypeError):
        return None


def wait_for_scenario(instance, timeout):
    """The run's validated scenario (text), waiting up to `timeout` seconds
    for the supervisor to write it when this stage started first; None
    when it did not."""
    t0 = time.monotonic()
    while (text := run_scenario_text(instance)) is None:
        if time.monotonic() - t0 > timeout:
            return None
        time.sleep(0.05)
    return text


def run_scenario(instance):
    """The run's validated scenario, parsed, or None (see
    `run_scenario_text`)."""
    text = run_scenario_text(instance)
    try:
        return tomllib.loads(text.decode()) if text is not None else None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


def fnv1a(data: bytes) -> int:
    """FNV-1a, 64-bit (docs/wire.md: the layout and scenario fingerprints)."""
    h = 0xCBF29CE484222325
    for b in data:
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def vservo_config():
    """The iceoryx2 configuration of this account's runs (docs/wire.md,
    "Where a run's files are"): the root folder in the account's own
    folder, and the account in the segments' prefix."""
    uid = os.geteuid()
    root = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"vservo-{uid}", "iceoryx2")
    c = iox2.config.default()
    c.global_cfg.root_path = iox2.Path.new(root + "/")
    c.global_cfg.prefix = iox2.FileName.new(f"iox2u{uid}_")
    return c


class PlantState(ctypes.Structure):
    """The arm's state at step k (plant → controller, supervisor)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("sim_time", f64),
        ("tick_ns", u64),
        ("q", f64 * 7),
        ("qd", f64 * 7),
        ("applied_torque", f64 * 7),
        ("torque_rx_ns", u64),
        ("hold", u32),
        ("last", u32),
        ("rejected_torques", u64),
        ("joints", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::PlantState::v2"


class GroundTruth(ctypes.Structure):
    """What only a simulation knows at step k (plant → supervisor, oracle)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("master_q", f64 * 7),
        ("master_qd", f64 * 7),
        ("master_tip", f64 * 3),
        ("master_tip_dot", f64 * 3),
        ("master_tip_ddot", f64 * 3),
        ("pi", f64 * 24),
        ("pi_dot", f64 * 24),
        ("pi_ddot", f64 * 24),
        ("slave_tip", f64 * 3),
        ("frame_dropped", u64),
        ("pi_len", u32),
        ("points", u32),
        ("master_joints", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::GroundTruth::v2"


class Torque(ctypes.Structure):
    """The controller's answer to step k (controller → plant, supervisor)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("t_features_rx_ns", u64),
        ("t_ctrl_ns", u64),
        ("tau", f64 * 7),
        ("saturated", u32),
        ("held", u32),
        ("joints", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::Torque::v2"


class FrameHeader(ctypes.Structure):
    """The camera frame's header (user header of camera/frame)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("capture_step", u64),
        ("width", u32),
        ("height", u32),
        ("dropped", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::CameraFrame::v3"


class Features(ctypes.Structure):
    """Image features of step k (vision → controller, supervisor)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("t_frame_rx_ns", u64),
        ("t_vision_ns", u64),
        # Two entries per point, for up to 8 points.
        ("points", f64 * 16),
        ("depth", f64),
        ("valid", u32),
        ("blobs", u32),
        ("count", u32),
        ("reserved", u32),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::Features::v3"


class Command(ctypes.Structure):
    """Supervisor commands."""

    _fields_ = [("seq", u64), ("kind", u32), ("reason", u32)]

    @staticmethod
    def type_name() -> str:
        return "vservo::Command::v1"


class SupervisorStatus(ctypes.Structure):
    """The monitor's state and bounds at step k (supervisor → stages)."""

    _fields_ = [
        ("step", u64),
        ("t_pub_ns", u64),
        ("state", u32),
        ("reason", u32),
        ("psi", f64),
        ("r1", f64),
        ("r2", f64),
        ("feature_error", f64),
        ("tip_error", f64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::SupervisorStatus::v1"


class Hello(ctypes.Structure):
    """Readiness and liveness of a stage."""

    _fields_ = [
        ("role", u32),
        ("pid", u32),
        ("protocol", u32),
        ("state", u32),
        ("step", u64),
        ("t_ns", u64),
        ("deadline_misses", u64),
        ("cpu_ns", u64),
        ("published", u64 * 4),
        ("layout", u64 * 8),
        # The scenario's fingerprint; 0: this stage does not read scenarios.
        ("scenario", u64),
    ]

    @staticmethod
    def type_name() -> str:
        return "vservo::Hello::v3"


def fingerprint(cls) -> int:
    """FNV-1a over `name:offset:size;` of each field of a ctypes structure,
    from its own declaration (docs/wire.md, the layout fingerprint)."""
    text = "".join(f"{n}:{getattr(cls, n).offset}:{getattr(cls, n).size};" for n, _ in cls._fields_)
    return fnv1a(text.encode())


def layout(*used) -> list:
    """The fingerprints of the samples in `used`, in the wire's order
    (PlantState, GroundTruth, FrameHeader, Features, Torque, Command,
    SupervisorStatus, Hello); 0 for those a stage does not use."""
    order = [PlantState, GroundTruth, FrameHeader, Features, Torque, Command, None, Hello]
    return [fingerprint(c) if c in used else 0 for c in order]


def now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


class Services:
    """The run's services of `instance`, opened with the settings the run
    creates them with (docs/wire.md, "Service settings"), so that a stage
    may start before the supervisor."""

    def __init__(self, instance):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.node = iox2.NodeBuilder.new().config(vservo_config()).create(iox2.ServiceType.Ipc)
        self.instance = instance

    def _name(self, s):
        return iox2.ServiceName.new(f"vservo/{self.instance}/{s}")

    @staticmethod
    def publishers(s):
        # Only the publishers the loop needs: the supervisor's services
        # one, hello six, the others two.
        return 1 if s.startswith("supervisor/") else 6 if s == "hello" else 2

    def pubsub(self, s, payload, header=None, depth=1024):
        b = self.node.service_builder(self._name(s)).publish_subscribe(payload)
        if header is not None:
            b = b.user_header(header)
        # Frame services have room for fewer subscribers than the others.
        return (
            b.max_publishers(self.publishers(s))
            .max_subscribers(6 if header is not None else 12)
            .max_nodes(16)
            .subscriber_max_buffer_size(depth)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(True)
            .open_or_create()
        )

    def event(self, s):
        return (
            self.node.service_builder(self._name(s))
            .event()
            .max_notifiers(self.publishers(s) + 2)
            .max_listeners(12)
            .max_nodes(16)
            .open_or_create()
        )



class Link:
    """A stage's side of the handshake (docs/wire.md): its hellos on `hello`
    and the supervisor's commands. `published` is sent with every hello."""

    def __init__(self, run, role, name, fingerprints, scenario=0):
        self.role, self.name, self.fingerprints, self.scenario = role, name, fingerprints, scenario
        self.hello_out = run.pubsub("hello", Hello).publisher_builder().create()
        self.hello_wake = run.event("hello").notifier_builder().create()
        self.commands = run.pubsub("supervisor/command", Command).subscriber_builder().buffer_size(16).create()
        self.command_wake = run.event("supervisor/command").listener_builder().create()
        self.published = [0, 0, 0, 0]
        # A plant in realtime counts the torques that missed their tick.
        self.deadline_misses = 0

    def hello(self, state, step):
        h = Hello(role=self.role, pid=os.getpid(), protocol=PROTOCOL_VERSION, state=state,
                  step=step, t_ns=now_ns(), cpu_ns=time.process_time_ns(), scenario=self.scenario,
                  deadline_misses=self.deadline_misses)
        h.published[:] = self.published
        h.layout[:] = self.fingerprints
        self.hello_out.loan_uninit().write_payload(h).send()
        self.hello_wake.notify()

    def command(self):
        """The next command's kind, or None; a refusal of this stage ends
        the process with exit 1, saying so."""
        s = self.commands.receive()
        if s is None:
            return None
        c = s.payload().contents
        if c.kind == CMD_REFUSE and c.reason == os.getpid():
            print(f"{self.name}: refused by the supervisor: another scenario or sample layout "
                  f"than the run's, or the run has a stage of this role already", file=sys.stderr)
            sys.exit(1)
        return c.kind

    def wait_start(self, timeout):
        """Ready, repeated every 100 ms until the supervisor says start:
        True; False when told to stop instead. No start within `timeout`
        seconds ends the process with exit 1."""
        t0, last_ready = time.monotonic(), 0.0
        while True:
            if time.monotonic() - last_ready >= 0.1:
                self.hello(HELLO_READY, 0)
                last_ready = time.monotonic()
            self.command_wake.timed_wait(iox2.Duration.from_millis(20))
            while (k := self.command()) is not None:
                if k == CMD_START:
                    return True
                if k == CMD_STOP:
                    return False
            if time.monotonic() - t0 > timeout:
                print(f"{self.name}: no start from the supervisor", file=sys.stderr)
                sys.exit(1)

    def beat_or_stop(self, step, last_beat):
        """The alive hello every 50 ms and the commands of a running stage:
        (stopped, the time of the last beat). A stop sends the exit hello."""
        if time.monotonic() - last_beat >= 0.05:
            self.hello(HELLO_ALIVE, step)
            last_beat = time.monotonic()
        while (k := self.command()) is not None:
            if k == CMD_STOP:
                self.hello(HELLO_EXIT, step)
                return True, last_beat
        return False, last_beat
