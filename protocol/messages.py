"""Wire messages: frozen, versioned records encoded as msgpack maps.

Every message is a msgpack map with ``"v"`` (schema version, int, currently 1),
``"k"`` (message kind, str) and the fields below. Schema evolution follows msgspec's
rules: a decoder ignores fields it does not know, fields added later always have a
default, a field is never renamed or retyped, and an unknown ``v`` is rejected.
Floats are IEEE-754 doubles and must be finite; ints are msgpack ints (never bools).

A robot written in another language joins a swarm by speaking these records on the
keys of ``protocol.keys``.

RobotState ("state", world -> agent, key state/<id>): the robot's own odometry at a tick.
    robot_id int, tick int, t_s float [s] simulated time, x_m float [m], y_m float [m],
    theta_rad float [rad, wrapped to (-pi, pi]], v_mps float [m/s], omega_radps float [rad/s],
    final bool (default false): the run ended at this tick; the robot answers with its
    final Report and no command; lost list[int] the robots the world has declared lost (stopped: obstacles now) and
    lost_xy_m list[float] their positions, x and y interleaved [m]; near list[int] and
    near_xy_m list[float] the other robots within the robot's sensing radius and where
    they are (its range sensor, simulated by the world: how a robot learns who is near
    without subscribing to everyone).
Pose ("pose", agent -> neighbours, key pose/<id>): a robot's broadcast of its own pose;
    same fields as RobotState, plus stamp_ns int (publisher's wall clock, ns since the
    epoch; 0 when not stamped).
Command ("cmd", agent -> world, key cmd/<id>): actuation only, every tick.
    robot_id int, tick int, alpha_mps2 float [m/s^2] translational acceleration,
    beta_radps2 float [rad/s^2] angular acceleration, scenario_fp str the robot's scenario
    fingerprint ("" = not checked): a world refuses a run whose robots disagree with it.
    (Until this version the command also carried the law's diagnostics and the link
    counters every tick; a decoder ignores those fields if an older robot sends them.)
Report ("report", agent -> world, key report/<id>): what the robot's law and links did,
    every ``runtime.flush_every_ticks`` ticks (at most 100) and once more at the end of a
    run (``final``, the answer to a final state). robot_id int, tick int (the last tick it
    covers), final bool;
    diag_ticks bytes (int64 little-endian, one per decided tick of this report) and
    diag bytes (float64 little-endian, 9 per decided tick, in the order of DIAG_COLUMNS:
    force_x, force_y [m/s^2] the resultant force F_i, phi_rad the desired heading,
    phi_dot_radps its rate, e_rad the orientation error wrap(theta - phi), active 1.0
    when |F_i| is above the dead band (e_rad is meaningful) else 0.0, weight the blend
    weight of the potential law (0..1), lyapunov_share this robot's share of W of eq.
    (12), mode the index into ``modes`` of the law's mode ("potential", "lphi", ...));
    modes list[str];
    per incoming link, in the order of link_from list[int] (the sending robots), counted
    over the poses of ticks before the report's tick (all of them in a final report):
    link_sent, link_delivered, link_dropped, link_duplicated list[int] and
    link_delay_ms_sum list[float] [ms] (emulated delay of the delivered poses), the age of
    the pose used at each tick over the run so far, link_age_ms_p50 / link_age_ms_p99
    list[float] [ms], and (realtime; 0 in lockstep) the transport's own latency (arrival
    minus the publisher's stamp) link_transit_ms_p50 / link_transit_ms_p99 list[float] [ms];
    link_series bytes (float64, rows of (tick, sender, mean age ms, dropped so far), one
    per link every LINK_SERIES_EVERY ticks: the replay's link series);
    rejected_keys list[str] and rejected_counts list[int]: the messages this robot has
    rejected so far, per key (at most 32 keys); cpu_s float [s] the robot process's CPU
    time since it took its first state; trace bytes (int64, rows of TRACE_COLUMNS: tick,
    then CLOCK_MONOTONIC ns when the robot had the state, its law began, ended, and it put
    the command; only with ``runtime.trace``).
Event ("event", world -> anyone, key events): something that happened in the run.
    kind str ("collision", "arrival", "robot-lost", "rejected", ...), tick int, t_s float,
    robots list[int], obstacle int (index from 0, or -1 for none), text str.
Status ("status", world -> anyone, key status): progress, every few ticks.
    state str ("waiting" | "running" | "done"), tick int, t_s float,
    distance_to_target_m float, result str ("" while running, else the summary status).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import msgpack

VERSION = 1
MAX_MESSAGE_BYTES = 16384
MAX_REPORT_BYTES = 131072
_UNPACK_LIMITS = dict(max_str_len=1024, max_bin_len=1024, max_array_len=256, max_map_len=64,
                      max_ext_len=0)
_REPORT_LIMITS = dict(_UNPACK_LIMITS, max_bin_len=MAX_REPORT_BYTES)
DIAG_COLUMNS = ("force_x", "force_y", "phi_rad", "phi_dot_radps", "e_rad", "active", "weight",
                "lyapunov_share", "mode")
LINK_SERIES_EVERY = 10
TRACE_COLUMNS = ("tick", "state_ns", "law_start_ns", "law_end_ns", "cmd_put_ns")


class ProtocolError(ValueError):
    """Raised for any bytes that are not a valid message of the expected kind."""


@dataclass(frozen=True)
class RobotState:
    KIND = "state"
    robot_id: int
    tick: int
    t_s: float
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    lost: tuple = field(default=())
    lost_xy_m: tuple = field(default=())
    near: tuple = field(default=())
    near_xy_m: tuple = field(default=())
    scenario_fp: str = ""
    final: bool = False


@dataclass(frozen=True)
class Pose:
    KIND = "pose"
    robot_id: int
    tick: int
    t_s: float
    x_m: float
    y_m: float
    theta_rad: float
    v_mps: float
    omega_radps: float
    stamp_ns: int = 0


@dataclass(frozen=True)
class Command:
    KIND = "cmd"
    robot_id: int
    tick: int
    alpha_mps2: float
    beta_radps2: float
    scenario_fp: str = ""


@dataclass(frozen=True)
class Report:
    KIND = "report"
    robot_id: int
    tick: int
    final: bool = False
    diag_ticks: bytes = b""
    diag: bytes = b""
    modes: tuple = field(default=())
    link_from: tuple = field(default=())
    link_sent: tuple = field(default=())
    link_delivered: tuple = field(default=())
    link_dropped: tuple = field(default=())
    link_duplicated: tuple = field(default=())
    link_delay_ms_sum: tuple = field(default=())
    link_age_ms_p50: tuple = field(default=())
    link_age_ms_p99: tuple = field(default=())
    link_transit_ms_p50: tuple = field(default=())
    link_transit_ms_p99: tuple = field(default=())
    link_series: bytes = b""
    rejected_keys: tuple = field(default=())
    rejected_counts: tuple = field(default=())
    cpu_s: float = 0.0
    trace: bytes = b""

    def diag_rows(self):
        """(ticks int64 array, rows x 9 float64 array in DIAG_COLUMNS order)."""
        import numpy as np
        ticks = np.frombuffer(self.diag_ticks, dtype="<i8")
        return ticks, np.frombuffer(self.diag, dtype="<f8").reshape(len(ticks), len(DIAG_COLUMNS))

    def series_rows(self):
        """rows x (tick, sender, mean age ms, dropped so far) float64 array."""
        import numpy as np
        return np.frombuffer(self.link_series, dtype="<f8").reshape(-1, 4)

    def trace_rows(self):
        """rows x TRACE_COLUMNS int64 array."""
        import numpy as np
        return np.frombuffer(self.trace, dtype="<i8").reshape(-1, len(TRACE_COLUMNS))


@dataclass(frozen=True)
class Event:
    KIND = "event"
    kind: str
    tick: int
    t_s: float
    robots: tuple = field(default=())
    obstacle: int = -1
    text: str = ""


@dataclass(frozen=True)
class Status:
    KIND = "status"
    state: str
    tick: int
    t_s: float
    distance_to_target_m: float = 0.0
    result: str = ""


_STR_TUPLES = ("rejected_keys", "modes")
_FLOAT_TUPLES = ("lost_xy_m", "near_xy_m", "link_delay_ms_sum", "link_age_ms_p50",
                 "link_age_ms_p99", "link_transit_ms_p50", "link_transit_ms_p99")
_INT64_BYTES = ("diag_ticks", "trace")
MESSAGE_TYPES = (RobotState, Pose, Command, Report, Event, Status)


# --- field checkers: one per field type, chosen once per field (the hot path of every
# message: a run decodes a few hundred thousand of them) ----------------------------------
def _bad(cls, name, what, value):
    return ProtocolError(f"{cls.KIND}.{name}: expected {what}, got {value!r:.40}")


def _float(cls, name, value):
    if type(value) is int:
        value = float(value)
    if type(value) is not float or value - value != 0.0:       # x - x is 0 only if finite
        raise _bad(cls, name, "a finite float", value)
    return value


def _int(cls, name, value):
    if type(value) is not int or not -(2**62) < value < 2**62:
        raise _bad(cls, name, "an int", value)
    return value


def _bool(cls, name, value):
    if type(value) is not bool:
        raise _bad(cls, name, "a bool", value)
    return value


def _str(cls, name, value):
    if type(value) is not str:
        raise _bad(cls, name, "a str", value)
    return value


_NUMBER_TYPES = {int, float}
_INT_TYPE = {int}


def _floats(cls, name, value):
    if isinstance(value, (list, tuple)):
        kinds = set(map(type, value))
        if kinds <= _NUMBER_TYPES:
            total = sum(value)              # finite only if every element is (or overflow)
            if (total - total == 0.0) or all(math.isfinite(v) for v in value):
                return tuple(value) if int not in kinds else tuple(map(float, value))
    raise _bad(cls, name, "a list of finite floats", value)


def _strs(cls, name, value):
    if not isinstance(value, (list, tuple)) or not all(type(v) is str and len(v) <= 200 for v in value):
        raise _bad(cls, name, "a list of short strings", value)
    return tuple(value)


def _ints(cls, name, value):
    if not isinstance(value, (list, tuple)) or not set(map(type, value)) <= _INT_TYPE:
        raise _bad(cls, name, "a list of ints", value)
    return tuple(value)


def _f64s(cls, name, value):
    """float64 little-endian bytes, all finite (int64 for the tick columns)."""
    if type(value) is not bytes or len(value) % 8:
        raise _bad(cls, name, "bytes of 8-byte numbers", value)
    if name not in _INT64_BYTES and value:
        import numpy as np
        if not np.isfinite(np.frombuffer(value, dtype="<f8")).all():
            raise _bad(cls, name, "finite float64 values", "non-finite values")
    return value


def _checker(name, typ):
    if typ in ("bytes", bytes):
        return _f64s
    if typ in ("float", float):
        return _float
    if typ in ("int", int):
        return _int
    if typ in ("bool", bool):
        return _bool
    if typ in ("str", str):
        return _str
    if name in _FLOAT_TUPLES:
        return _floats
    if name in _STR_TUPLES:
        return _strs
    if typ in ("tuple", tuple):
        return _ints
    raise TypeError(f"unsupported field type {typ!r} of {name!r}")


_SPECS = {cls: tuple((f.name, _checker(f.name, f.type), f.default is dataclasses.MISSING
                      and f.default_factory is dataclasses.MISSING)
                     for f in dataclasses.fields(cls)) for cls in MESSAGE_TYPES}
_MISSING = object()


def encode(msg) -> bytes:
    """Pack a message record; fields are checked on the way out as on the way in."""
    cls = type(msg)
    spec = _SPECS.get(cls)
    if spec is None:
        raise ProtocolError(f"not a message record: {cls.__name__}")
    body = {"v": VERSION, "k": cls.KIND}
    fields = msg.__dict__
    for name, check, _ in spec:
        body[name] = check(cls, name, fields[name])
    return msgpack.packb(body, use_bin_type=True)


def decode(data: bytes, cls):
    """Unpack bytes into a ``cls`` record or raise ProtocolError (and nothing else)."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"{cls.KIND}: payload must be bytes, got {type(data).__name__}")
    cap = MAX_REPORT_BYTES if cls is Report else MAX_MESSAGE_BYTES
    if len(data) > cap:
        raise ProtocolError(f"{cls.KIND}: message of {len(data)} bytes exceeds {cap}")
    try:
        body = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=True,
                               **(_REPORT_LIMITS if cls is Report else _UNPACK_LIMITS))
    except Exception as exc:  # msgpack raises ValueError subclasses, but be total
        raise ProtocolError(f"{cls.KIND}: undecodable msgpack ({type(exc).__name__})") from None
    if not isinstance(body, dict):
        raise ProtocolError(f"{cls.KIND}: expected a map, got {type(body).__name__}")
    version = body.get("v")
    if type(version) is not int or version != VERSION:
        raise ProtocolError(f"{cls.KIND}: unsupported version {version!r} (expected {VERSION})")
    if body.get("k") != cls.KIND:
        raise ProtocolError(f"{cls.KIND}: wrong message kind {body.get('k')!r}")
    values = {}
    for name, check, required in _SPECS[cls]:
        value = body.get(name, _MISSING)
        if value is _MISSING:
            if required:
                raise ProtocolError(f"{cls.KIND}: missing field {name!r}")
            continue
        values[name] = check(cls, name, value)
    return cls(**values)
