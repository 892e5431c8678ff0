"""The wire protocol: every Zenoh key expression and every message type, for both processes.

The backend (``python -m server``) and the console (``python -m app``) import this module and
nothing else to talk to each other; outside programs may rely on the names and meanings listed in
DESIGN.md ("Messages that outside programs rely on"). Payloads are JSON objects, SI units
(m, s, rad, N); vectors are JSON arrays; enums travel as their string values.

- ``magcap/state`` (published, several samples per control period): :class:`State`.
- ``magcap/events`` (published): one :class:`Event` per command decision.
- ``magcap/camera`` (published by the camera node, ``server/camera_node.py``): the payload is one
  JPEG frame, the attachment a :class:`CameraFrame` (JSON).
- ``magcap/coverage`` (published by the camera node): :class:`CoverageReport`. Both are relayed
  by the backend from the node's own keys (:data:`CAMERA_RELAY`).
- ``magcap/cmd/<name>`` (queryables; a command is a ``get`` whose reply is its acknowledgement),
  ``name`` one of :class:`CommandName`; the query payload is the command, the reply a
  :class:`Reply`.
- ``magcap/alive/sim`` (the backend's liveliness token), ``magcap/alive/starting`` (declared
  while the backend starts: compiling its kernels, long on the first run only) and
  ``magcap/alive/client/<client_id>`` (one per console).

Decoding is strict for commands: :func:`decode_command` returns a valid command or raises
:class:`ProtocolError` (and nothing else), whose ``code`` and ``reason`` go straight into the
rejection :class:`Reply`. Messages read by the console (state, replies, events) ignore unknown
fields, so that the backend may add fields freely.

Encoding (:func:`encode`) does not validate: build vectors with :func:`vec3` / :func:`vec6`, and
never put NaN or infinity in a message (msgspec writes them as ``null``, which no decoder here
accepts for a number).
"""

from __future__ import annotations

import base64
import json
import math
import re
from dataclasses import dataclass
from enum import StrEnum
from typing import Annotated, Any

import msgspec
import numpy as np

from sim.errors import InvalidInputError, MagcapError, NonFiniteError, ShapeError

# sim's own enums, carried on the wire as they are: one definition for both layers
from sim.estimation.localization import HEADING_NOISE_RANGE_RAD, LocalizationStatus
from sim.gate import JogFrame, JogKind, NoticeKind
from sim.plant.field_model import FieldModel
from sim.scenario.exam.phase import ExamPhase
from sim.scenario.presets import PresetState
from sim.scene import Scene
from sim.teleop import ANGULAR_SPEED_RANGE_RAD_S, LINEAR_SPEED_RANGE_M_S, LimitedBy
from sim.training.drills import DrillName
from sim.training.records import AttemptStatus

# --------------------------------------------------------------------------------------------
# Key expressions
# --------------------------------------------------------------------------------------------

KEY_PREFIX = "magcap"
"""Every key of the project lies under this."""
KEY_STATE = "magcap/state"
"""Published :class:`State` samples."""
KEY_EVENTS = "magcap/events"
"""Published :class:`Event` records, one per command decision."""
KEY_CAMERA = "magcap/camera"
"""Published camera frames: payload one JPEG, attachment a :class:`CameraFrame`."""
KEY_COVERAGE = "magcap/coverage"
"""Published :class:`CoverageReport` messages."""
KEY_CAMERA_NODE_CAMERA = "magcap/node/camera"
"""Where the camera node publishes its frames; the backend relays them on :data:`KEY_CAMERA`."""
KEY_CAMERA_NODE_COVERAGE = "magcap/node/coverage"
"""Where the camera node publishes coverage; the backend relays it on :data:`KEY_COVERAGE`."""
KEY_CAMERA_NODE_ALL = "magcap/node/*"
"""Matches both camera node keys (the backend's relay subscribes to it)."""
CAMERA_RELAY: dict[str, str] = {
    KEY_CAMERA_NODE_CAMERA: KEY_CAMERA,
    KEY_CAMERA_NODE_COVERAGE: KEY_COVERAGE,
}
"""The public key of each camera node key. Why a relay: Zenoh peers do not route for each
other, and consoles connect to the backend only, so what the camera node (another peer of the
backend) publishes reaches them through the backend."""
KEY_GATE_PREVIEW = "magcap/gate/preview"
"""Published :class:`GatePreview`: what the gate would answer to each jog button."""
KEY_TRAINING_ATTEMPTS = "magcap/training/attempts"
"""Queryable (the backend): a trainee's attempts from the records file, :class:`AttemptsQuery`
in, :class:`AttemptsReply` out. Not a command: it moves nothing and needs no lease."""
KEY_CMD_PREFIX = "magcap/cmd"
"""Command queryables are ``magcap/cmd/<name>``."""
KEY_CMD_ALL = "magcap/cmd/**"
"""Matches every command queryable."""
KEY_ALIVE_ALL = "magcap/alive/**"
"""Matches every liveliness token (backend and consoles)."""
KEY_ALIVE_SIM = "magcap/alive/sim"
"""The backend's liveliness token (declared once it serves commands and publishes state)."""
KEY_ALIVE_STARTING = "magcap/alive/starting"
"""Declared by a backend while it starts, before :data:`KEY_ALIVE_SIM`: it is building the
simulation and compiling its numba kernels, which takes tens of seconds on the first run on a
machine (later runs load them from numba's cache in about a second). Undeclared once the
backend serves."""
KEY_ALIVE_CLIENT_PREFIX = "magcap/alive/client"
"""Console liveliness tokens are ``magcap/alive/client/<client_id>``."""
KEY_ALIVE_CLIENTS = "magcap/alive/client/*"
"""Matches every console's liveliness token."""


class CommandName(StrEnum):
    """The commands; each is served by the queryable ``magcap/cmd/<value>``."""

    JOG = "jog"
    TARGET = "target"
    PRESET = "preset"
    ESTOP = "estop"
    RESET = "reset"
    CONFIG = "config"
    LEASE = "lease"
    PREVIEW = "preview"
    TWIST = "twist"
    DRILL = "drill"


CMD_KEYS: dict[CommandName, str] = {name: f"{KEY_CMD_PREFIX}/{name.value}" for name in CommandName}
"""The key expression of each command's queryable."""


def cmd_key(name: CommandName | str) -> str:
    """The key expression ``magcap/cmd/<name>`` of a command; raises :class:`ProtocolError`."""
    return CMD_KEYS[_command_name(name)]


def command_from_key(key_expr: str) -> CommandName:
    """The command ``magcap/cmd/<name>`` addresses; raises :class:`ProtocolError`."""
    prefix = KEY_CMD_PREFIX + "/"
    if not str(key_expr).startswith(prefix):
        raise ProtocolError(RejectCode.UNKNOWN_COMMAND, f"key {key_expr!r} is not under {prefix!r}")
    return _command_name(str(key_expr)[len(prefix) :])


CLIENT_ID_PATTERN = r"^[A-Za-z0-9._:@+-]+\Z"
"""Allowed client ids: 1 to 64 of these ASCII characters, so that an id is one key chunk."""
CLIENT_ID_MAX_LENGTH = 64
_CLIENT_ID_RE = re.compile(CLIENT_ID_PATTERN)


def alive_client_key(client_id: str) -> str:
    """The liveliness key ``magcap/alive/client/<client_id>`` of a console.

    Raises:
        InvalidInputError: ``client_id`` is not a valid client id (see :data:`CLIENT_ID_PATTERN`).
    """
    if not _is_client_id(client_id):
        raise InvalidInputError(
            "client_id", client_id, f"1 to {CLIENT_ID_MAX_LENGTH} characters of [A-Za-z0-9._:@+-]"
        )
    return f"{KEY_ALIVE_CLIENT_PREFIX}/{client_id}"


def client_from_alive_key(key_expr: str) -> str | None:
    """The client id in ``magcap/alive/client/<client_id>``, or None for any other key."""
    prefix = KEY_ALIVE_CLIENT_PREFIX + "/"
    key = str(key_expr)
    if key.startswith(prefix) and "/" not in key[len(prefix) :] and len(key) > len(prefix):
        return key[len(prefix) :]
    return None


# --------------------------------------------------------------------------------------------
# Limits and shared conventions
# --------------------------------------------------------------------------------------------

MAX_PAYLOAD_BYTES = 64 * 1024
"""Payloads longer than this [bytes] are rejected before parsing."""
HOLD_TIMEOUT_S = 0.25
"""A held jog stops when no refresh has arrived for this long [s] (the dead-man)."""
HOLD_REFRESH_S = 0.1
"""How often [s] a console should re-send a held jog (well inside :data:`HOLD_TIMEOUT_S`)."""
TWIST_TIMEOUT_S = HOLD_TIMEOUT_S
"""A twist is valid this long [s]: without a refresh the motion stops (the dead-man)."""
TWIST_REFRESH_S = 0.05
"""How often [s] a client re-sends a twist while it drives (20 Hz; at least every 0.1 s)."""
UNIT_TOLERANCE = 1e-3
"""A commanded unit vector must have a norm within this of 1."""

Vec3 = tuple[float, float, float]
"""A 3-vector (JSON array of 3 numbers); the unit is given where it is used."""
Quat = tuple[float, float, float, float]
"""A unit quaternion (w, x, y, z) (JSON array of 4 numbers), world from body."""
Vec6 = tuple[float, float, float, float, float, float]
"""A 6-vector (JSON array of 6 numbers)."""
MIN_JOINTS, MAX_JOINTS = 4, 16
"""The step needs more joints than its three force rows; 16 bounds a payload."""
Joints = Annotated[tuple[float, ...], msgspec.Meta(min_length=MIN_JOINTS, max_length=MAX_JOINTS)]
"""One number per joint of the arm, base first (JSON array; 6 for the UR5, 7 for the Panda):
joint angles [rad], their limits, or the weights of W. ``State.joint_names`` names them; a
command's list must have as many (the backend checks it against its arm)."""

ClientId = Annotated[
    str, msgspec.Meta(min_length=1, max_length=CLIENT_ID_MAX_LENGTH, pattern=CLIENT_ID_PATTERN)
]
"""A client id (see :data:`CLIENT_ID_PATTERN`), validated on decoding."""
SEQ_MAX = 2**63 - 1
"""Largest sequence number."""
Seq = int
"""A sequence number: 0 <= seq <= :data:`SEQ_MAX` (checked by :func:`decode_command`)."""

TOKEN_BYTES = 24
"""Random bytes in a lease token (192 bits), URL-safe base64 on the wire."""
TOKEN_PATTERN = r"^[A-Za-z0-9_-]+\Z"
Token = Annotated[str, msgspec.Meta(min_length=1, max_length=128, pattern=TOKEN_PATTERN)]
"""A lease token as it travels (the backend alone decides whether it is the valid one)."""


@dataclass(frozen=True)
class SettingRange:
    """The documented range of a ``config`` setting: ``lo <= value <= hi`` (``unit``).

    The controller is tested to keep running for every value inside (``tests/server``'s
    property test); values outside are refused with the range in the reason.
    """

    lo: float
    hi: float
    unit: str

    def contains(self, value: float) -> bool:
        return self.lo <= value <= self.hi

    def text(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"[{self.lo:g}, {self.hi:g}]{unit}"


CONFIG_RANGES: dict[str, SettingRange] = {
    "w_threshold": SettingRange(0.0, math.inf, ""),
    "localization_hz": SettingRange(1.0, 500.0, "Hz"),
    "noise_std_m": SettingRange(0.0, 0.01, "m"),
    "weights": SettingRange(1e-3, 1e3, "(each)"),
    "r": SettingRange(math.radians(1.0), math.radians(180.0), "rad/s"),
    "heading_damping": SettingRange(0.0, 10.0, ""),
    "heading_noise_std_rad": SettingRange(*HEADING_NOISE_RANGE_RAD, "rad"),
    "max_linear_speed": SettingRange(*LINEAR_SPEED_RANGE_M_S, "m/s"),
    "max_angular_speed": SettingRange(*ANGULAR_SPEED_RANGE_RAD_S, "rad/s"),
}
"""Range of each numeric ``config`` setting. ``w_threshold`` is further held between the
backend's floor (``--w-threshold-min``) and ceiling (the home pose's w with a margin), both
published in :class:`State`. r: 1–180 °/s; localization 1–500 Hz; noise <= 10 mm;
heading noise 0–30°; twist speed limits 0.5–50 mm/s and 1–90 °/s (defaults 10 mm/s, 30 °/s)."""


def vec3(values: Any) -> Vec3:
    """A :data:`Vec3` of finite Python floats from any 3-sequence (numpy array, list).

    Raises:
        ShapeError: Not 3 numbers.
        NonFiniteError: NaN or infinity (which JSON cannot carry).
    """
    return _vector(values, 3)  # type: ignore[return-value]


def quat(values: Any) -> Quat:
    """A :data:`Quat` of finite floats from any 4-sequence, normalised; raises like :func:`vec3`
    (and :class:`NonFiniteError` for a zero quaternion)."""
    q = _vector(values, 4)
    n = math.sqrt(sum(x * x for x in q))
    if not n > 1e-9:
        raise NonFiniteError("values", values, "a nonzero quaternion")
    return tuple(x / n for x in q)  # type: ignore[return-value]


def vec6(values: Any) -> Vec6:
    """A :data:`Vec6` of finite Python floats from any 6-sequence; raises like :func:`vec3`."""
    return _vector(values, 6)  # type: ignore[return-value]


def joints(values: Any, n: int) -> Joints:
    """:data:`Joints` of finite Python floats from any ``n``-sequence; raises like :func:`vec3`."""
    return _vector(values, n)


def _vector(values: Any, n: int) -> tuple[float, ...]:
    try:
        items = values.tolist() if hasattr(values, "tolist") else values
        out = tuple(map(float, items))
    except (TypeError, ValueError):
        raise ShapeError("values", values, f"{n} numbers") from None
    if len(out) != n:
        raise ShapeError("values", values, f"{n} numbers")
    if not all(map(math.isfinite, out)):
        raise NonFiniteError("values", values, "finite numbers")
    return out


# --------------------------------------------------------------------------------------------
# Enums
# --------------------------------------------------------------------------------------------


class PresetAction(StrEnum):
    """What to do with a preset maneuver."""

    START = "start"
    PAUSE = "pause"
    RESUME = "resume"
    STOP = "stop"


class DrillAction(StrEnum):
    """Start or abort a training drill (``magcap/cmd/drill``)."""

    START = "start"
    ABORT = "abort"


class LeaseAction(StrEnum):
    """Take or release operator control (the lease)."""

    TAKE = "take"
    RELEASE = "release"


class RejectCode(StrEnum):
    """Why a command was rejected (``Reply.code``)."""

    MALFORMED = "malformed"
    """Not JSON, not UTF-8, wrong type, missing or unknown field, bad enum value or length."""
    PAYLOAD_TOO_LARGE = "payload_too_large"
    """The payload exceeds :data:`MAX_PAYLOAD_BYTES`."""
    NON_FINITE = "non_finite"
    """A number is NaN, infinite or too large for a 64-bit float."""
    OUT_OF_RANGE = "out_of_range"
    """A number lies outside its valid range (negative rate, non-unit heading, ...)."""
    UNKNOWN_COMMAND = "unknown_command"
    """The key expression names no command."""
    NOT_LEASE_HOLDER = "not_lease_holder"
    """The sender does not hold the lease."""
    LEASE_HELD = "lease_held"
    """Another client holds the lease."""
    GATE = "gate"
    """The singularity gate: w would fall below its threshold."""
    OUT_OF_TANK = "out_of_tank"
    """The commanded capsule pose lies outside the stomach / tank."""
    JOINT_LIMIT = "joint_limit"
    """The arm would have to leave its joint limits."""
    TOO_CLOSE = "too_close"
    """The magnet would come too close to the capsule or the patient."""
    UNREACHABLE = "unreachable"
    """No arm configuration holds the commanded pose."""
    OVERSIZED = "oversized"
    """A jog delta is larger than the backend allows in one step."""
    UNKNOWN_PRESET = "unknown_preset"
    """No preset maneuver has that name."""
    PRESET_ACTIVE = "preset_active"
    """A running preset excludes this command."""
    ESTOP_ACTIVE = "estop_active"
    """The e-stop is engaged; only reset (and lease, config) are accepted."""
    LOCALIZATION_LOST = "localization_lost"
    """Localization is lost; motion commands are refused."""
    RATE_LIMITED = "rate_limited"
    """Too many commands from this client (flood)."""
    NO_PRESET = "no_preset"
    """Pause or resume with no preset in a state it applies to."""
    REPLAYING = "replaying"
    """The backend is replaying a recorded session (``--replay``): it takes no commands."""
    INTERNAL = "internal"
    """The backend failed to handle the command (a bug); see ``reason``."""
    GATE_VIOLATION = "gate_violation"
    """The realized w is below the threshold: only motions that raise w (and reset) pass."""
    STALE = "stale"
    """A twist whose ``seq`` is not newer than the one driving (late, or replayed): ignored."""
    UNKNOWN_DRILL = "unknown_drill"
    """No training drill has that name (:class:`sim.training.drills.DrillName`)."""
    INVALID_TRAINEE = "invalid_trainee"
    """A trainee id that is not 1–128 printable characters
    (:func:`sim.training.records.check_trainee`)."""
    WRONG_SCENE = "wrong_scene"
    """The drill runs in another scene than this backend's (``python -m server --scene``)."""
    DRILL_ACTIVE = "drill_active"
    """A drill's attempt is running: abort it first."""
    NO_DRILL = "no_drill"
    """Abort with no attempt running."""
    RECORDS_UNAVAILABLE = "records_unavailable"
    """The trainee records file (``--training-db``) cannot be opened or read."""


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------

MAX_REASON_CHARS = 300
"""Longest human-readable reason carried by a :class:`ProtocolError` [characters]."""


class ProtocolError(MagcapError, ValueError):
    """A payload or key is not a valid message: the only error the wire decoders raise.

    Attributes:
        code: The rejection code to reply with.
        reason: Human-readable explanation naming the bad field (also ``str(error)``).
        field: Path of the offending field (``"delta[2]"``), or None when not one field.
        seq: The command's ``seq`` when it could still be read from the payload, else None.
        client: The command's ``client`` when it could still be read, else None.
    """

    def __init__(
        self,
        code: RejectCode,
        reason: str,
        *,
        field: str | None = None,
        seq: int | None = None,
        client: str | None = None,
    ) -> None:
        self.code = code
        self.reason = _clip(reason, MAX_REASON_CHARS)
        self.field = None if field is None else _clip(field, 100)
        self.seq = seq
        self.client = client
        super().__init__(self.reason)


def _clip(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --------------------------------------------------------------------------------------------
# Commands (console -> backend, query payloads on magcap/cmd/<name>)
# --------------------------------------------------------------------------------------------


class _Command(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Fields every command carries."""

    client: ClientId
    """Sender's client id (the same id as in its liveliness token)."""


class _Sequenced(_Command, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Fields every command but the lease carries."""

    seq: Seq
    """Sender's sequence number, echoed in the reply (0 <= seq < 2**63)."""


class _Leased(_Sequenced, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A lease-gated command: only the lease holder, proving it with its token, may send it."""

    token: Token | None = None
    """The lease token the ``take`` reply carried. A command without it, or with another one,
    is refused ``not_lease_holder`` whatever its ``client`` says (the id is public)."""


class JogCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Move the target pose by a small delta (``magcap/cmd/jog``).

    With ``hold`` the backend repeats the delta at each control step for as long as the console
    keeps refreshing it: re-sending it, each time with a new ``seq``, every
    :data:`HOLD_REFRESH_S`. The repetition stops within :data:`HOLD_TIMEOUT_S` of the last
    refresh (the dead-man). The heading component of a rotation vector along the capsule's axis
    (roll) has no effect: the capsule's roll is not controlled.
    """

    kind: JogKind
    """Whether ``delta`` moves the position or the heading."""
    frame: JogFrame
    """The axes ``delta`` is expressed in."""
    delta: Vec3
    """Position delta [m], or heading delta as a rotation vector [rad] (axis times angle)."""
    hold: bool = False
    """True: a held jog, repeated until its refreshes stop."""


class TargetCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Set the target pose outright (``magcap/cmd/target``)."""

    position: Vec3
    """Target capsule position [m], world frame."""
    heading: Vec3
    """Target capsule heading, world frame: unit vector (norm 1 ± :data:`UNIT_TOLERANCE`)."""


class PresetCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Start, pause, resume or stop a named preset maneuver (``magcap/cmd/preset``)."""

    action: PresetAction
    """What to do."""
    name: str | None = None
    """The preset's name: required to start, ignored otherwise."""


class EstopCommand(_Sequenced, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Engage the emergency stop: the arm holds still until reset (``magcap/cmd/estop``)."""


class ResetCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Clear the e-stop and return to the home pose (``magcap/cmd/reset``)."""


class ConfigCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Change settings (``magcap/cmd/config``): null leaves one unchanged; one at least is set."""

    w_threshold: float | None = None
    """The gate's threshold, on the scale of ``State.w``, between ``State.w_threshold_min``
    and ``State.w_threshold_max``."""
    localization_hz: float | None = None
    """Localization rate [Hz], 1 to 500."""
    noise_std_m: float | None = None
    """Localization noise, standard deviation per axis [m], 0 to 0.01."""
    field_model: FieldModel | None = None
    """Field model used as the simulation's truth."""
    weights: Joints | None = None
    """Diagonal of the weight matrix W of the step's objective (one number per joint, as
    many as ``State.q`` has, each 1e-3 to 1e3)."""
    r: float | None = None
    """Bound r of eq. (22) as a rate [rad/s], 1 to 180 °/s: each control tick allows
    ‖W δq‖ ≤ r / control rate."""
    heading_damping: float | None = None
    """λ of the damped heading cost ‖A v − b‖² + λ ‖v‖², 0 to 10 (0 = the paper's exact
    minimization)."""
    heading_sensing: bool | None = None
    """True: the localizer also measures the capsule's heading (a 5-DOF localizer) and the
    controller closes the heading loop on its filtered estimate; false: the paper's open-loop
    heading (position-only localization)."""
    heading_noise_std_rad: float | None = None
    """Heading measurement noise, σ per tangent axis [rad], 0 to 0.5236 (30°); 0 = exact."""
    max_linear_speed: float | None = None
    """Largest speed a twist drives the target's position at [m/s], 0.0005 to 0.05
    (default 0.01); faster twists are scaled down to it."""
    max_angular_speed: float | None = None
    """Largest rate a twist turns the target's heading at [rad/s], 0.01745 to 1.571 (1–90 °/s,
    default 30 °/s); faster twists are scaled down to it."""


CONFIG_SETTINGS = (
    "w_threshold",
    "localization_hz",
    "noise_std_m",
    "field_model",
    "weights",
    "r",
    "heading_damping",
    "heading_sensing",
    "heading_noise_std_rad",
    "max_linear_speed",
    "max_angular_speed",
)
"""The settings a :class:`ConfigCommand` may carry."""


class LeaseCommand(_Command, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Take or release operator control (``magcap/cmd/lease``); only the holder may move things.

    A granted ``take`` answers with a fresh random token (:data:`TOKEN_BYTES` bytes) in
    ``Reply.token``; ``release`` needs that token while the lease is held.
    """

    action: LeaseAction
    """Take or release."""
    seq: Seq | None = None
    """Optional sequence number, echoed in the reply (DESIGN.md's lease has none)."""
    token: Token | None = None
    """The holder's token: required to release (and to take again what one holds)."""


class PreviewCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Choose what the gate preview evaluates (``magcap/cmd/preview``): the console's jog
    frame and step sizes. The backend then publishes, on ``magcap/gate/preview``, its verdict
    on each of the 12 jog buttons at these steps (:class:`GatePreview`)."""

    frame: JogFrame
    """The jog frame of the buttons."""
    position_step: float
    """The position jog step [m], (0, max jog]."""
    heading_step: float
    """The heading jog step [rad], (0, max jog]."""


class TwistCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Drive the target at a velocity (``magcap/cmd/twist``): rate control for a joystick.

    Valid :data:`TWIST_TIMEOUT_S`: a client re-sends it every :data:`TWIST_REFRESH_S` while the
    operator drives, each time with a new ``seq``; without a refresh the motion stops (the
    dead-man). A zero twist stops at once. Every control period the backend integrates it into
    the target through the gate's fixture (:mod:`sim.teleop`): where the whole increment would
    cross the gate or the workspace it applies the part along the boundary, and ``State.teleop``
    says what was applied and why. Speeds above ``max_linear_speed`` / ``max_angular_speed`` are
    scaled down to them; above the top of their settable ranges the twist is refused.
    """

    frame: JogFrame
    """``world``: both vectors in world axes. ``capsule``: the driver's frame seen from the
    capsule's camera with a level horizon (:func:`sim.teleop.driver_axes`): ``linear`` as
    (forward, right, up), ``angular`` as (roll, pitch, yaw) rates, pitch > 0 tips the heading
    up, yaw > 0 turns it right, roll is ignored."""
    linear: Vec3
    """Velocity of the target's position [m/s]."""
    angular: Vec3
    """Angular velocity of the target's heading [rad/s] (world: a rotation-vector rate; its
    component along the heading, roll, moves nothing)."""


DRILL_SEED_MAX = 2**32 - 1
"""Largest drill seed (numpy's seeds are non-negative)."""


class DrillCommand(_Leased, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Start or abort a training drill at run time (``magcap/cmd/drill``): the console's
    *Training* tab, or any client; ``python -m server --drill NAME --trainee ID`` starts one at
    launch instead.

    ``start`` is judged like a preset's start and a reset together: refused while the e-stop
    is engaged, a preset runs or localization is lost, and while another attempt runs; the
    drill must be of the backend's scene (``wrong_scene``), the trainee id valid
    (``invalid_trainee``). The capsule then goes home on reset's gated way (refused, with the
    gate's reason, when no way home passes the gate): every drill starts from the home hover.
    Its clock starts once the way home has ended (the attempt is then in the records file).
    ``abort`` ends the running attempt as ``aborted`` (the capsule stays where it is)."""

    action: DrillAction
    """Start a drill or abort the running one."""
    name: str | None = None
    """The drill (``compass``, ``numbers``, ``landmarks``): required to start; an unknown
    name is refused ``unknown_drill``."""
    trainee: str | None = None
    """The trainee's id, stored verbatim: required to start."""
    seed: int = 0
    """The drill's seed, 0 to :data:`DRILL_SEED_MAX`: the compass's order, the markers'
    places."""


Command = (
    JogCommand
    | TargetCommand
    | PresetCommand
    | EstopCommand
    | ResetCommand
    | ConfigCommand
    | LeaseCommand
    | PreviewCommand
    | TwistCommand
    | DrillCommand
)
"""Any command."""

COMMAND_TYPES: dict[CommandName, type[Any]] = {
    CommandName.JOG: JogCommand,
    CommandName.TARGET: TargetCommand,
    CommandName.PRESET: PresetCommand,
    CommandName.ESTOP: EstopCommand,
    CommandName.RESET: ResetCommand,
    CommandName.CONFIG: ConfigCommand,
    CommandName.LEASE: LeaseCommand,
    CommandName.PREVIEW: PreviewCommand,
    CommandName.TWIST: TwistCommand,
    CommandName.DRILL: DrillCommand,
}
"""The message type of each command."""

COMMAND_NAMES: dict[type[Any], CommandName] = {cls: name for name, cls in COMMAND_TYPES.items()}
"""The command name of each command type (to pick the key to send a command to)."""


# --------------------------------------------------------------------------------------------
# Replies and events (backend -> console)
# --------------------------------------------------------------------------------------------


class Reply(msgspec.Struct, frozen=True, kw_only=True):
    """The acknowledgement of a command (the reply to its query)."""

    seq: int | None
    """The command's ``seq``, echoed; null when it had none or could not be read."""
    accepted: bool
    """Whether the command was accepted."""
    reason: str | None
    """Why not (human-readable), null when accepted."""
    w_now: float | None
    """The gate's w at the current configuration (scale of ``State.w``); jog/target, else null."""
    w_predicted: float | None
    """w once the arm holds the commanded target (scale of ``State.w``); jog/target, else null."""
    code: RejectCode | None = None
    """Machine-readable reason, null when accepted."""
    w_hold: float | None = None
    """The predicted w of the current target's holding configuration: the basis the gate
    compares ``w_predicted`` with (gated commands; else null). ``w_now`` is the realized w,
    for display only."""
    token: str | None = None
    """The lease token, in the reply to a granted ``take`` only (never in state or events)."""
    w_along: float | None = None
    """The smallest predicted w on the way to the commanded target (the gate refuses a way
    that passes below the threshold, too); gated commands, else null."""

    @classmethod
    def accept(
        cls,
        seq: int | None,
        *,
        w_now: float | None = None,
        w_predicted: float | None = None,
        w_hold: float | None = None,
        w_along: float | None = None,
        token: str | None = None,
    ) -> Reply:
        """An acceptance."""
        return cls(
            seq=seq,
            accepted=True,
            reason=None,
            w_now=w_now,
            w_predicted=w_predicted,
            w_hold=w_hold,
            w_along=w_along,
            token=token,
        )

    @classmethod
    def reject(
        cls,
        seq: int | None,
        code: RejectCode,
        reason: str,
        *,
        w_now: float | None = None,
        w_predicted: float | None = None,
        w_hold: float | None = None,
        w_along: float | None = None,
    ) -> Reply:
        """A rejection with its code and human-readable reason."""
        return cls(
            seq=seq,
            accepted=False,
            reason=reason,
            w_now=w_now,
            w_predicted=w_predicted,
            code=code,
            w_hold=w_hold,
            w_along=w_along,
        )

    @classmethod
    def from_error(cls, error: ProtocolError) -> Reply:
        """The rejection of a payload that failed to decode."""
        return cls.reject(error.seq, error.code, error.reason)


class Event(msgspec.Struct, frozen=True, kw_only=True):
    """The record of one command decision, published on ``magcap/events``."""

    t: float
    """Simulation time of the decision [s] (the clock of ``State.t``)."""
    client: str | None
    """The sender's client id, null when it could not be read."""
    command: CommandName | None
    """The command's name, null when the key named no command."""
    seq: int | None
    """The command's ``seq``, null when it had none or could not be read."""
    accepted: bool
    """Whether the command was accepted."""
    reason: str | None
    """Why not, null when accepted."""
    code: RejectCode | None
    """Machine-readable reason, null when accepted."""
    w_now: float | None
    """As in :class:`Reply`."""
    w_predicted: float | None
    """As in :class:`Reply`."""
    w_hold: float | None = None
    """As in :class:`Reply`."""
    w_along: float | None = None
    """As in :class:`Reply`."""
    notice: NoticeKind | None = None
    """Null for a command decision; else the decision the gate took by itself (a violation,
    its clearing, a preset paused, reset's way home abandoned), explained in ``reason``."""

    @classmethod
    def of(
        cls,
        t: float,
        command: CommandName | None,
        client: str | None,
        reply: Reply,
        notice: NoticeKind | None = None,
    ) -> Event:
        """The event recording ``reply`` to a ``command`` from ``client`` at time ``t`` [s].

        The reply's lease token is never copied: events are public.
        """
        return cls(
            t=t,
            client=client,
            command=command,
            seq=reply.seq,
            accepted=reply.accepted,
            reason=reply.reason,
            code=reply.code,
            w_now=reply.w_now,
            w_predicted=reply.w_predicted,
            w_hold=reply.w_hold,
            w_along=reply.w_along,
            notice=notice,
        )


class PreviewCode(StrEnum):
    """The gate preview's verdict on one jog button."""

    ALLOWED = "ok"
    """Accepted, with w comfortably above the threshold."""
    NEAR = "near"
    """Accepted, but w would end (or pass) within :data:`PREVIEW_NEAR_RATIO` of the threshold."""
    REFUSED = "refused"
    """The gate would refuse it (``reject`` says why)."""


@dataclass(frozen=True)
class JogButtonSpec:
    """One of the console's jog buttons: its label and the unit delta it commands."""

    label: str
    kind: JogKind
    axis: int
    """Axis (0, 1, 2) of the jog frame."""
    sign: int
    """+1 or −1."""

    def delta(self, position_step: float, heading_step: float) -> Vec3:
        """The button's delta for these steps [m or rad]."""
        out = [0.0, 0.0, 0.0]
        out[self.axis] = self.sign * (
            position_step if self.kind is JogKind.POSITION else heading_step
        )
        return (out[0], out[1], out[2])


JOG_BUTTONS = (
    JogButtonSpec("+X", JogKind.POSITION, 0, +1),
    JogButtonSpec("-X", JogKind.POSITION, 0, -1),
    JogButtonSpec("+Y", JogKind.POSITION, 1, +1),
    JogButtonSpec("-Y", JogKind.POSITION, 1, -1),
    JogButtonSpec("+Z", JogKind.POSITION, 2, +1),
    JogButtonSpec("-Z", JogKind.POSITION, 2, -1),
    JogButtonSpec("Pitch +", JogKind.HEADING, 0, +1),
    JogButtonSpec("Pitch -", JogKind.HEADING, 0, -1),
    JogButtonSpec("Yaw +", JogKind.HEADING, 1, +1),
    JogButtonSpec("Yaw -", JogKind.HEADING, 1, -1),
    JogButtonSpec("Turn +", JogKind.HEADING, 2, +1),
    JogButtonSpec("Turn -", JogKind.HEADING, 2, -1),
)
"""The 12 jog buttons, in the console's order; the gate preview evaluates each of them. The
heading buttons rotate the heading about the frame's x (pitch), y (yaw) and z (turn) axes; a
turn moves a tilted heading about the world's vertical, and nothing in the capsule frame
(whose z is the heading: the capsule's roll is not controlled)."""

PREVIEW_DEFAULT_STEPS = (0.001, math.radians(5.0))
"""Position [m] and heading [rad] steps the preview uses until the holder says its own."""

PREVIEW_NEAR_RATIO = 1.2
"""A previewed jog whose predicted w is below this multiple of the threshold is "near"."""


class PreviewButton(msgspec.Struct, frozen=True, kw_only=True):
    """What the gate would answer to one jog button."""

    label: str
    """The button's label (``+X`` ... ``-Z``, ``Pitch +`` ... ``Yaw -``)."""
    kind: JogKind
    """Position or heading."""
    delta: Vec3
    """The jog's delta in the preview's frame [m or rad]."""
    accepted: bool
    """Whether the gate would accept it now."""
    w_predicted: float | None
    """The smallest predicted w on the way to and at the holding configuration, null when
    the gate refused before predicting."""
    code: PreviewCode
    """Allowed, near the gate, or refused."""
    reject: RejectCode | None = None
    """The rejection code the jog would get, null when accepted."""


class GatePreview(msgspec.Struct, frozen=True, kw_only=True):
    """The gate's verdicts on the 12 jog buttons (``magcap/gate/preview``, >= 2 Hz)."""

    t: float
    """Simulation time of the evaluation [s]."""
    frame: JogFrame
    """The jog frame the buttons use."""
    position_step: float
    """Position step [m]."""
    heading_step: float
    """Heading step [rad]."""
    w_hold: float | None
    """The basis of the evaluation: the predicted w of the current target."""
    w_threshold: float
    """The threshold used."""
    compute_ms: float
    """Wall time the 12 predictions took [ms]."""
    buttons: tuple[PreviewButton, ...]
    """One verdict per jog button."""


# --------------------------------------------------------------------------------------------
# State (backend -> console, published on magcap/state)
# --------------------------------------------------------------------------------------------


class Localization(msgspec.Struct, frozen=True, kw_only=True):
    """The capsule localization's settings and health."""

    rate_hz: float
    """Measurement rate [Hz]."""
    noise_std_m: float
    """Measurement noise, standard deviation per axis [m]."""
    status: LocalizationStatus
    """Whether measurements are arriving."""
    age_s: float
    """Time since the last measurement [s]."""
    heading_sensing: bool = False
    """True when the localizer also measures heading (closed-loop heading)."""
    heading_noise_std_rad: float | None = None
    """Heading measurement noise, σ per tangent axis [rad] (the setting, also when off)."""


class ExamStatus(msgspec.Struct, frozen=True, kw_only=True):
    """The auto-exam's progress (``State.exam``), while an exam exists."""

    phase: ExamPhase
    """Where the exam is: ``touring``, ``paused`` (operator, take-over, off path, localization
    lost), ``replan`` (a plan of what is unseen is being made), ``done``."""
    progress: float
    """0..1: mean over the total and the landmarks of each one's coverage relative to its goal
    (capped at 1): 1 when every goal is met."""
    total: float
    """Seen area fraction of the mucosa, 0..1 (the exam's own count, the camera's rule)."""
    landmarks_complete: dict[str, bool]
    """Each landmark complete (≥ 90 % of its area seen)?"""
    plans: int
    """Plans made so far (the first, and re-plans after pauses, detours and unseen leftovers)."""
    paused_why: str | None = None
    """Why the exam is paused (``"operator"``, ``"operator took over"``, ``"off path"``,
    ``"localization lost"``, ``"going home to plan again"``: no tour left the pose where the
    last one stopped, the capsule goes home on reset's gated way), null otherwise."""
    gate_refusals: int = 0
    """Tour samples the gate refused (a refused tour is never played)."""


class Teleop(msgspec.Struct, frozen=True, kw_only=True):
    """Rate control in the latest control period (``State.teleop``). World frame, SI units;
    angular velocities are rotation-vector rates of the heading."""

    active: bool
    """A twist is driving (refreshed within :data:`TWIST_TIMEOUT_S`)."""
    commanded_linear: Vec3
    """The twist's linear velocity as the operator commanded it [m/s]."""
    commanded_angular: Vec3
    """The twist's angular velocity, roll removed [rad/s]."""
    applied_linear: Vec3
    """What the target's position moved at this period [m/s]."""
    applied_angular: Vec3
    """What the target's heading turned at this period [rad/s]."""
    limited_by: LimitedBy | None
    """Why applied differs from commanded: ``gate`` (w), ``workspace`` (the walls), ``speed``
    (the speed limits); null when applied as commanded."""
    normal: Vec3 | None
    """The limiting boundary's unit normal in position space, pointing into the forbidden side
    (toward the wall, or toward lower w); null when none, or a pure heading limit."""
    w_predicted: float | None = None
    """The predicted w (scale of ``State.w``) of the holding configuration of the target this
    period's increment made: the gate's judgement of the applied increment (of the refused
    whole increment when nothing was applied; null when nothing was judged, e.g. a zero
    increment)."""
    w_along: float | None = None
    """The smallest predicted w on the way there (as ``Reply.w_along``); with ``w_predicted``
    the gate's figure, which stays at or above the threshold unless the increment raised w."""
    w_hold: float | None = None
    """The predicted w of the target before this period's increment: what "raised w" compares
    ``w_predicted`` with (as ``Reply.w_hold``)."""


class DrillStatus(msgspec.Struct, frozen=True, kw_only=True):
    """The training drill of this backend (``State.drill``; ``python -m server --drill``).
    Times are simulated seconds; the drill's rules are :mod:`sim.training.drills`'."""

    name: DrillName
    """The drill: ``compass`` (tank), ``numbers`` or ``landmarks`` (stomach)."""
    trainee: str
    """The trainee's id (``--trainee``), as given."""
    seed: int
    """The drill's seed (``--seed``): the compass's order, the markers' places."""
    elapsed_s: float
    """Time since the drill started [s]: it starts when a client first takes the lease, and
    stops when the drill is done."""
    limit_s: float
    """The time allowed [s] (60, 240, 600)."""
    found: int
    """Targets found so far: compass points reached, numbers found, landmarks complete."""
    total: int
    """Targets to find (4, 8, 6)."""
    target_position: Vec3 | None
    """Where the current target is [m]: the compass point, the next number's marker on the
    wall, the first incomplete landmark's centroid; null once done."""
    done: bool
    """Every target found, or the limit reached."""
    passed: bool | None
    """Null while the drill runs; then whether every target was found within the limit."""
    started: bool = False
    """The clock runs (a client took the lease); the attempt is in the records from then."""
    found_at_s: list[float] = []
    """Elapsed time at which each target was found [s], in order."""
    attempt: int | None = None
    """The attempt's id in the records file (``--training-db``), null before it starts."""
    records_error: str | None = None
    """Why the attempt could not be written to the records file (the drill runs on); null
    when it was."""
    target_label: str | None = None
    """What the current target is called: the compass point (``N``, ``E``, ``S``, ``W``), the
    number (``"1"`` … ``"8"``), the landmark (``fundus``, …); null once done."""
    target_normal: Vec3 | None = None
    """The numbers drill: the wall's unit normal at the current marker, pointing into the
    lumen (toward where the marker is seen from); null for the other drills and once done."""
    aborted: bool = False
    """The attempt was aborted (``magcap/cmd/drill`` abort): it ended without a verdict."""
    waiting_for: str | None = None
    """Why the clock has not started yet: ``"lease"`` (no client holds it) or ``"home"``
    (the capsule is on its way to the home hover the drill starts from); null once started."""


ATTEMPTS_LIMIT_MAX = 1000
"""The most attempts one :class:`AttemptsQuery` returns."""


class AttemptsQuery(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A trainee's attempts (the query payload on ``magcap/training/attempts``): the backend
    reads its records file (``--training-db``), so that a console on another machine lists
    them. Rate-limited per client like the commands; no lease needed (it moves nothing)."""

    client: ClientId
    """The asker's client id."""
    trainee: str
    """The trainee's id, as stored (:func:`sim.training.records.check_trainee`)."""
    drill: DrillName | None = None
    """Only this drill's attempts; null for every drill."""
    limit: int = 200
    """The latest this many (1 to :data:`ATTEMPTS_LIMIT_MAX`), returned oldest first."""


class AttemptRecord(msgspec.Struct, frozen=True, kw_only=True):
    """One attempt, as the records file has it (:class:`sim.training.records.Attempt`,
    without its settings and detailed metrics)."""

    id: int
    """The attempt's number in the records file."""
    drill: DrillName
    """The drill."""
    seed: int
    """Its seed."""
    status: AttemptStatus
    """``started`` (running, or its backend was killed), ``passed``, ``failed``, ``aborted``."""
    completed: bool
    """Every target found."""
    time_s: float | None
    """The drill's elapsed time [s] (simulated), null until it ends."""
    score: float | None
    """The overall score (0–100, :mod:`sim.training.scores`), null until it ends."""
    found: int | None
    """Targets found, null until it ends."""
    total: int | None
    """Targets to find, null until it ends."""
    started_at: str
    """When it started, UTC ISO 8601."""
    ended_at: str | None
    """When it ended, null until then."""


class AttemptsReply(msgspec.Struct, frozen=True, kw_only=True):
    """The answer to an :class:`AttemptsQuery`."""

    accepted: bool
    """Whether the query was answered (false: ``code`` and ``reason`` say why)."""
    trainee: str | None
    """The trainee asked about (null when the query could not be read)."""
    attempts: list[AttemptRecord] = []
    """The latest attempts, oldest first (empty when none, or refused)."""
    total: int = 0
    """How many attempts match in all (more than ``attempts`` holds beyond the limit)."""
    reason: str | None = None
    """Why not, null when answered."""
    code: RejectCode | None = None
    """Machine-readable reason, null when answered."""


class State(msgspec.Struct, frozen=True, kw_only=True, gc=False):
    """One sample of the simulation, published on ``magcap/state``. World frame, SI units.

    Every message is a new sample: the true capsule pose, joints, magnet pose and forces are
    those at ``t``, taken several times per control period (see ``server.loop``); the estimate
    is the filter's latest (as of ``estimate_t``), ``w`` and ``heading_sacrificed`` the latest
    control step's. No sample is published twice.
    """

    seq: int
    """Sample number, increasing by one per published sample."""
    t: float
    """Simulation time of the sample [s]."""
    sim_speed: float
    """Simulated seconds per wall-clock second (1 = real time, 0 = paused)."""
    q: Joints
    """Arm joint angles [rad], one per joint (named by ``joint_names``)."""
    magnet_position: Vec3
    """Centre of the actuator magnet [m]."""
    magnet_dipole: Vec3
    """Direction of the actuator magnet's dipole m̂_a (unit vector)."""
    capsule_position: Vec3
    """True capsule (magnet centre) position [m]."""
    capsule_heading: Vec3
    """True capsule heading (unit vector): body z of ``capsule_orientation``."""
    capsule_orientation: Quat
    """True capsule orientation, world from body, wxyz; body z is the heading, and the rotation
    about it (roll, integrated by the plant) is the camera image's roll: image right = body x,
    image down = body y."""
    capsule_position_estimate: Vec3
    """Estimated capsule position [m] (the filter's)."""
    capsule_velocity_estimate: Vec3
    """Estimated capsule velocity [m/s]."""
    capsule_heading_estimate: Vec3
    """Estimated heading (unit vector): the heading filter's with heading sensing, else the
    modelled field direction at the estimated position (eq. 7)."""
    target_position: Vec3
    """Commanded capsule position [m]."""
    target_heading: Vec3
    """Commanded capsule heading (unit vector)."""
    tracking_error_m: float
    """Distance from the true capsule position to the target [m]."""
    w: float
    """The singularity metric w = sqrt(det(B Bᵀ)) (nondimensional) at the current configuration."""
    w_threshold: float
    """The gate's threshold on ``w``."""
    heading_sacrificed: bool
    """True when the controller is giving up heading to keep force control."""
    force_magnetic: Vec3
    """Magnetic force on the capsule [N]."""
    force_weight: Vec3
    """Apparent weight (weight minus buoyancy) of the capsule [N]."""
    force_total: Vec3
    """Net force on the capsule [N]."""
    preset: str | None
    """Name of the active preset maneuver, null when none."""
    preset_state: PresetState
    """Where the preset maneuver is."""
    preset_progress: float
    """Fraction of the preset maneuver done, 0 to 1."""
    exam: ExamStatus | None = None
    """The auto-exam's status while one exists (started and not stopped), else null."""
    localization: Localization
    """Localization settings and health."""
    field_model: FieldModel
    """Field model used as the simulation's truth."""
    scene: Scene = Scene.TANK
    """Where the capsule swims: ``"stomach"`` (the phantom, for rehearsal) or ``"tank"`` (the
    paper's experiments); fixed for the backend's life (``python -m server --scene``)."""
    estop: bool
    """True while the e-stop is engaged."""
    lease: str | None
    """Client id holding the lease (operator control), null when free."""
    joint_names: tuple[str, ...] = ()
    """The arm's joints (their URDF names, base first), one per entry of ``q``."""
    arm: str | None = None
    """The arm (``python -m server --arm NAME``, or the stem of ``--arm-urdf``)."""
    arm_base: Vec3 | None = None
    """Where the arm's base frame's origin is in the world [m] (placed over the patient by
    :mod:`sim.arm.placement`; not rotated): the console draws the arm there."""
    q_lower: Joints | None = None
    """Lower joint limits [rad], null when not sent."""
    q_upper: Joints | None = None
    """Upper joint limits [rad], null when not sent."""
    weights: Joints | None = None
    """Current diagonal of the weight matrix W, null when not sent."""
    r: float | None = None
    """Current bound r of eq. (22) as a rate [rad/s], null when not sent."""
    heading_damping: float | None = None
    """Current λ of the damped heading cost, null when not sent."""
    estimate_t: float | None = None
    """Simulation time [s] of the estimate's latest update (≤ ``t``), null when not sent."""

    gate_violation: bool = False
    """True while the realized w has stayed below the threshold for more than the watchdog's
    delay: the target is frozen and only motions that raise the predicted w (and reset) pass."""
    w_hold: float | None = None
    """The predicted w of the current target's holding configuration (the gate's basis)."""
    w_threshold_min: float | None = None
    """The lowest threshold ``config`` accepts (``--w-threshold-min``; 0 with
    ``--allow-gate-off``)."""
    w_threshold_max: float | None = None
    """The highest threshold ``config`` accepts (the home pose's w with a margin)."""
    control_rate_hz: float | None = None
    """The backend's control rate [Hz] (a held jog's delta repeats once per control period)."""
    preset_reason: str | None = None
    """Why the preset paused by itself (its next reference step would cross the gate)."""
    teleop: Teleop | None = None
    """Rate control (``magcap/cmd/twist``): commanded against applied motion; null when no
    twist has driven since the last one stopped."""
    max_linear_speed: float | None = None
    """The twist's speed limit for position [m/s] (``config``)."""
    max_angular_speed: float | None = None
    """The twist's speed limit for heading [rad/s] (``config``)."""
    drill: DrillStatus | None = None
    """The training drill (``python -m server --drill NAME --trainee ID``); null when none."""


def is_new_content(previous: State | None, state: State) -> bool:
    """Whether ``state`` carries new content: its capsule position or joints differ from
    ``previous``'s (always, for the first). The one definition of a state rate: the bench,
    the tests and the console count samples for which this holds, not messages."""
    return (
        previous is None
        or state.capsule_position != previous.capsule_position
        or state.q != previous.q
    )


# --------------------------------------------------------------------------------------------
# Camera and coverage (camera node -> console, magcap/camera and magcap/coverage)
# --------------------------------------------------------------------------------------------


class CameraFrame(msgspec.Struct, frozen=True, kw_only=True):
    """What a ``magcap/camera`` frame shows: the Zenoh attachment of its JPEG payload."""

    t: float
    """Simulation time of the state sample the frame was rendered from [s]."""
    position: Vec3
    """Capsule centre it was rendered from [m] (``State.capsule_position``)."""
    orientation: Quat
    """Capsule orientation it was rendered from, wxyz (``State.capsule_orientation``)."""
    fov_deg: float
    """Field of view across the image circle [deg] (equidistant fisheye)."""
    width: int
    """Image width [px]."""
    height: int
    """Image height [px]."""
    seq: int = 0
    """Frame number since the camera node started."""
    lens_position: Vec3 | None = None
    """The lens centre [m] (ahead of the capsule's centre along the heading)."""
    heading_sacrificed: bool = False
    """``State.heading_sacrificed`` of the sample rendered from."""
    w: float | None = None
    """``State.w`` of the sample rendered from."""
    w_threshold: float | None = None
    """``State.w_threshold`` of the sample rendered from."""


class CoverageReport(msgspec.Struct, frozen=True, kw_only=True):
    """Mucosal coverage of the current exam (``magcap/coverage``), area-weighted fractions."""

    t: float
    """Simulation time of the last frame counted [s]."""
    total: float
    """Seen area over the whole mucosa, 0..1."""
    landmarks: dict[str, float]
    """Seen area fraction of each landmark (``cardia``, ``fundus``, ``body``, ``angulus``,
    ``antrum``, ``pylorus``), 0..1; empty for a scene without landmarks (the tank)."""
    complete: dict[str, bool] = {}
    """Whether each landmark reached the checklist's threshold (90 % of its area)."""
    exam_started_t: float = 0.0
    """Simulation time at which this exam's coverage began (the last reset) [s]."""
    scene: Scene | None = None
    """The scene whose mesh the coverage counts."""
    faces: int = 0
    """Number of faces of the mesh the coverage counts (to match ``seen`` to a mesh)."""
    seen: str = ""
    """The seen faces: :func:`pack_face_mask` of a bool per face (base64 of the bits)."""
    working_distance_m: float | None = None
    """A face counts when its centroid is at most this far from the lens [m]."""
    max_incidence_deg: float | None = None
    """... and the ray meets it at most this far from its normal [deg]."""


def pack_face_mask(mask: Any) -> str:
    """A bool per face as text: base64 of the bits, most significant first (``np.packbits``)."""
    return base64.b64encode(np.packbits(np.asarray(mask, dtype=bool)).tobytes()).decode("ascii")


def unpack_face_mask(text: str, faces: int) -> np.ndarray:
    """The (faces,) bool mask of :func:`pack_face_mask`; raises :class:`ProtocolError`."""
    try:
        bits = np.frombuffer(base64.b64decode(text, validate=True), dtype=np.uint8)
    except ValueError:
        raise ProtocolError(RejectCode.MALFORMED, "coverage: `seen` is not base64") from None
    if len(bits) != (faces + 7) // 8:
        raise ProtocolError(
            RejectCode.MALFORMED, f"coverage: `seen` holds {len(bits) * 8} bits for {faces} faces"
        )
    return np.unpackbits(bits)[:faces].astype(bool)


# --------------------------------------------------------------------------------------------
# Encoding and decoding
# --------------------------------------------------------------------------------------------

_ENCODER = msgspec.json.Encoder()
_COMMAND_DECODERS = {name: msgspec.json.Decoder(cls) for name, cls in COMMAND_TYPES.items()}
_STATE_DECODER = msgspec.json.Decoder(State)
_REPLY_DECODER = msgspec.json.Decoder(Reply)
_EVENT_DECODER = msgspec.json.Decoder(Event)
_CAMERA_DECODER = msgspec.json.Decoder(CameraFrame)
_COVERAGE_DECODER = msgspec.json.Decoder(CoverageReport)
_PREVIEW_DECODER = msgspec.json.Decoder(GatePreview)
_ATTEMPTS_REPLY_DECODER = msgspec.json.Decoder(AttemptsReply)


def encode(msg: msgspec.Struct) -> bytes:
    """The JSON bytes of a message (no validation: see the module's docstring)."""
    return _ENCODER.encode(msg)


def decode_command(name: CommandName | str, payload: Any) -> Command:
    """Decode and validate the payload of a query on ``magcap/cmd/<name>``.

    Three stages, each deciding its own rejection code (no code is read from an error text):
    JSON syntax, UTF-8 and duplicate keys (``malformed``); types, missing and unknown fields
    (msgspec's conversion: ``malformed``); then numbers (:func:`_validate_command`:
    ``non_finite``, ``out_of_range``) and combinations.

    Args:
        name: The command's name (or :class:`CommandName`).
        payload: The query's payload: ``zenoh.ZBytes``, ``bytes``, ``bytearray`` or
            ``memoryview`` (None when the query had none).

    Raises:
        ProtocolError: For anything but a valid command (and nothing else): unknown command,
            oversized payload, bad bytes or JSON, duplicate keys, wrong types, missing or
            unknown fields, bad enum values or vector lengths, non-finite or out-of-range
            numbers. Its ``seq`` and ``client`` are filled in when they could still be read.
    """
    cmd = _command_name(name)
    label = cmd.value
    data = _as_bytes(label, payload)
    try:
        obj = _json_object(label, data)
        envelope = _envelope(obj)
        _widen_huge_ints(label, obj)
        msg = msgspec.convert(obj, COMMAND_TYPES[cmd])
    except msgspec.ValidationError as exc:
        field, text = _explain(str(exc))
        error = ProtocolError(RejectCode.MALFORMED, f"{label}: {text}", field=field)
    except ProtocolError as exc:
        error = exc
        envelope = (error.seq, error.client) if error.seq is not None else peek(data)
    else:
        _validate_command(label, msg)
        return msg
    error.seq, error.client = envelope
    try:
        raise error
    finally:
        del error  # no frame <-> traceback cycle: it would keep the caller's zenoh.Query alive


class _DuplicateKeyError(Exception):
    def __init__(self, key: str) -> None:
        self.key = key


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKeyError(key)
            seen.add(key)
    return out


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not JSON")


_JSON = json.JSONDecoder(object_pairs_hook=_unique_keys, parse_constant=_no_constant)


def _json_object(label: str, data: bytes | bytearray | memoryview) -> dict[str, Any]:
    """The payload as a JSON object whose keys are all distinct; raises ``malformed``."""
    try:
        text = bytes(data).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProtocolError(
            RejectCode.MALFORMED,
            f"{label}: payload is not valid JSON (not UTF-8 at byte {exc.start})",
        ) from None
    problem = None
    try:
        obj, end = _JSON.raw_decode(text, _skip_space(text, 0))
        if _skip_space(text, end) != len(text):
            problem = f"payload is not valid JSON (trailing characters at {end})"
    except _DuplicateKeyError as exc:
        key = exc.key[:100]
        raise ProtocolError(
            RejectCode.MALFORMED,
            f"{label}: duplicate key `{key}` (each key at most once)",
            field=key,
        ) from None
    except json.JSONDecodeError as exc:
        problem = f"payload is not valid JSON ({exc.msg} at {exc.pos})"
    except ValueError as exc:  # NaN / Infinity literals
        problem = f"payload is not valid JSON ({exc})"
    except RecursionError:
        problem = "payload is nested too deeply"
    if problem is not None:
        raise ProtocolError(RejectCode.MALFORMED, f"{label}: {problem}")
    if not isinstance(obj, dict):
        raise ProtocolError(
            RejectCode.MALFORMED, f"{label}: expected a JSON object, got {type(obj).__name__}"
        )
    return obj


def _skip_space(text: str, i: int) -> int:
    n = len(text)
    while i < n and text[i] in " \t\n\r":
        i += 1
    return i


def _widen_huge_ints(label: str, obj: dict[str, Any]) -> None:
    """Integers beyond 64 bits: ``seq`` is out of range; elsewhere they count as floats
    (so that a 400-digit number is ``non_finite``, as its float would be)."""
    for key, value in obj.items():
        if type(value) is int and not -(2**63) <= value <= SEQ_MAX:
            if key == "seq":
                raise ProtocolError(
                    RejectCode.OUT_OF_RANGE,
                    f"{label}: field `seq`: must be in [0, {SEQ_MAX}]",
                    field="seq",
                )
            obj[key] = _as_float(value)
        elif type(value) is list:
            for i, x in enumerate(value):
                if type(x) is int and not -(2**63) <= x <= SEQ_MAX:
                    value[i] = _as_float(x)


def _as_float(value: int) -> float:
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def decode_state(payload: Any) -> State:
    """Decode a ``magcap/state`` sample; raises :class:`ProtocolError` only."""
    return _decode(_STATE_DECODER, "state", _as_bytes("state", payload))


def decode_reply(payload: Any) -> Reply:
    """Decode a command's reply; raises :class:`ProtocolError` only."""
    return _decode(_REPLY_DECODER, "reply", _as_bytes("reply", payload))


def decode_event(payload: Any) -> Event:
    """Decode a ``magcap/events`` record; raises :class:`ProtocolError` only."""
    return _decode(_EVENT_DECODER, "event", _as_bytes("event", payload))


def decode_camera_frame(attachment: Any) -> CameraFrame:
    """Decode a ``magcap/camera`` sample's attachment; raises :class:`ProtocolError` only."""
    return _decode(_CAMERA_DECODER, "camera", _as_bytes("camera", attachment))


def decode_coverage(payload: Any) -> CoverageReport:
    """Decode a ``magcap/coverage`` report; raises :class:`ProtocolError` only."""
    return _decode(_COVERAGE_DECODER, "coverage", _as_bytes("coverage", payload))


def decode_preview(payload: Any) -> GatePreview:
    """Decode a ``magcap/gate/preview`` sample; raises :class:`ProtocolError` only."""
    return _decode(_PREVIEW_DECODER, "preview", _as_bytes("preview", payload))


def decode_attempts_reply(payload: Any) -> AttemptsReply:
    """Decode the answer of ``magcap/training/attempts``; raises :class:`ProtocolError` only."""
    return _decode(_ATTEMPTS_REPLY_DECODER, "attempts", _as_bytes("attempts", payload))


def decode_attempts_query(payload: Any) -> AttemptsQuery:
    """Decode and validate an :class:`AttemptsQuery` strictly (as commands are); raises
    :class:`ProtocolError` only, with the asker's ``client`` when it could be read."""
    label = "attempts"
    data = _as_bytes(label, payload)
    client = None
    try:
        obj = _json_object(label, data)
        client = obj.get("client") if _is_client_id(obj.get("client")) else None
        msg = msgspec.convert(obj, AttemptsQuery)
    except msgspec.ValidationError as exc:
        field, text = _explain(str(exc))
        error = ProtocolError(RejectCode.MALFORMED, f"{label}: {text}", field=field, client=client)
    except ProtocolError as exc:
        error = exc
    else:
        if not 1 <= msg.limit <= ATTEMPTS_LIMIT_MAX:
            text = f"field `limit`: must be in [1, {ATTEMPTS_LIMIT_MAX}]"
            raise ProtocolError(RejectCode.OUT_OF_RANGE, f"{label}: {text}", field="limit",
                                client=msg.client)  # fmt: skip
        return msg
    try:
        raise error
    finally:
        del error


def _command_name(name: CommandName | str) -> CommandName:
    try:
        return CommandName(name)
    except (ValueError, TypeError):
        known = ", ".join(n.value for n in CommandName)
        raise ProtocolError(
            RejectCode.UNKNOWN_COMMAND, f"unknown command {name!r} (known: {known})"
        ) from None


def _as_bytes(label: str, payload: Any) -> bytes | bytearray | memoryview:
    if payload is None:
        raise ProtocolError(
            RejectCode.MALFORMED, f"{label}: empty payload (expected a JSON object)"
        )
    if type(payload).__name__ == "ZBytes":  # zenoh's payload type, without importing zenoh
        payload = payload.to_bytes()
    if not isinstance(payload, bytes | bytearray | memoryview):
        raise ProtocolError(
            RejectCode.MALFORMED, f"{label}: payload must be bytes, got {type(payload).__name__}"
        )
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ProtocolError(
            RejectCode.PAYLOAD_TOO_LARGE,
            f"{label}: payload of {len(payload)} bytes exceeds the limit of {MAX_PAYLOAD_BYTES}",
        )
    return payload


def _decode(decoder: msgspec.json.Decoder, label: str, data: Any) -> Any:
    """Decode a message the console reads (state, reply, event, preview); lenient on fields."""
    try:
        return decoder.decode(data)
    except msgspec.ValidationError as exc:
        field, text = _explain(str(exc))
        error = ProtocolError(RejectCode.MALFORMED, f"{label}: {text}", field=field)
    except msgspec.DecodeError as exc:
        error = ProtocolError(RejectCode.MALFORMED, f"{label}: payload is not valid JSON ({exc})")
    except RecursionError:
        error = ProtocolError(RejectCode.MALFORMED, f"{label}: payload is nested too deeply")
    try:
        raise error
    finally:
        del error


_AT_PATH = re.compile(r"^(?P<msg>.*) - at `\$(?P<path>[^`]*)`$", re.DOTALL)
_NAMED_FIELD = re.compile(r"field `(?P<field>[^`]*)`")


def _explain(message: str) -> tuple[str | None, str]:
    """Field path and reason text of a msgspec conversion error, for the human reading it.

    Only the text comes from here; the code of such an error is always ``malformed``.
    """
    path = None
    if match := _AT_PATH.match(message):
        message, path = match["msg"], match["path"].lstrip(".") or None
    named = _NAMED_FIELD.search(message)  # "Object missing required field `kind`"
    field = ".".join(f for f in (path, named and named["field"]) if f) or None
    text = message[:1].lower() + message[1:]
    return field, f"field `{path}`: {text}" if path else text


class _Envelope(msgspec.Struct):
    """Just enough of a command to address a rejection (unknown fields ignored)."""

    client: Any = None
    seq: Any = None


_ENVELOPE_DECODER = msgspec.json.Decoder(_Envelope)


def _envelope(obj: dict[str, Any]) -> tuple[int | None, str | None]:
    seq, client = obj.get("seq"), obj.get("client")
    seq = seq if type(seq) is int and 0 <= seq <= SEQ_MAX else None
    return seq, client if _is_client_id(client) else None


def peek(payload: Any) -> tuple[int | None, str | None]:
    """Best-effort ``(seq, client)`` of any payload (ZBytes or bytes), to address a rejection
    of a query that names no command; Nones when unreadable."""
    try:
        data = payload.to_bytes() if type(payload).__name__ == "ZBytes" else payload
        if not isinstance(data, bytes | bytearray | memoryview) or len(data) > MAX_PAYLOAD_BYTES:
            return None, None
        env = _ENVELOPE_DECODER.decode(data)
    except (msgspec.DecodeError, RecursionError):
        return None, None
    seq = env.seq if type(env.seq) is int and 0 <= env.seq <= SEQ_MAX else None
    return seq, env.client if _is_client_id(env.client) else None


def _is_client_id(value: Any) -> bool:
    return (
        isinstance(value, str)
        and len(value) <= CLIENT_ID_MAX_LENGTH
        and _CLIENT_ID_RE.match(value) is not None
    )


def _reject(code: RejectCode, label: str, field: str | None, text: str, msg: Any) -> ProtocolError:
    where = f"field `{field}`: " if field else ""
    seq = msg.seq if type(msg.seq) is int and 0 <= msg.seq <= SEQ_MAX else None
    return ProtocolError(code, f"{label}: {where}{text}", field=field, seq=seq, client=msg.client)


def _validate_command(label: str, msg: Any) -> None:
    """Numbers and combinations msgspec's types do not express: sequence range, finiteness,
    documented setting ranges, unit norms, required fields."""
    seq = getattr(msg, "seq", None)
    if seq is not None and not 0 <= seq <= SEQ_MAX:
        raise _reject(RejectCode.OUT_OF_RANGE, label, "seq", f"must be in [0, {SEQ_MAX}]", msg)
    for field in msg.__struct_fields__:
        value = getattr(msg, field)
        if type(value) is float and not math.isfinite(value):
            raise _reject(RejectCode.NON_FINITE, label, field, f"{value} is not finite", msg)
        if type(value) is tuple:
            for i, x in enumerate(value):
                if type(x) is float and not math.isfinite(x):
                    raise _reject(
                        RejectCode.NON_FINITE, label, f"{field}[{i}]", f"{x} is not finite", msg
                    )
    if isinstance(msg, TargetCommand):
        norm = math.sqrt(sum(x * x for x in msg.heading))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            text = f"must be a unit vector (norm 1 ± {UNIT_TOLERANCE}), got norm {norm:.6g}"
            raise _reject(RejectCode.OUT_OF_RANGE, label, "heading", text, msg)
    elif isinstance(msg, PresetCommand):
        if msg.action is PresetAction.START and not msg.name:
            raise _reject(
                RejectCode.MALFORMED, label, "name", "a preset name is required to start", msg
            )
    elif isinstance(msg, ConfigCommand):
        if all(getattr(msg, s) is None for s in CONFIG_SETTINGS):
            text = f"at least one setting is required ({', '.join(CONFIG_SETTINGS)})"
            raise _reject(RejectCode.MALFORMED, label, None, text, msg)
        for name, rng in CONFIG_RANGES.items():
            value = getattr(msg, name)
            items = [] if value is None else list(value) if type(value) is tuple else [value]
            for i, x in enumerate(items):
                if not rng.contains(x):
                    where = f"{name}[{i}]" if type(value) is tuple else name
                    text = f"{x:g} is outside the documented range {rng.text()}"
                    raise _reject(RejectCode.OUT_OF_RANGE, label, where, text, msg)
    elif isinstance(msg, DrillCommand):
        if not 0 <= msg.seed <= DRILL_SEED_MAX:
            text = f"must be in [0, {DRILL_SEED_MAX}]"
            raise _reject(RejectCode.OUT_OF_RANGE, label, "seed", text, msg)
        if msg.action is DrillAction.START:
            for name in ("name", "trainee"):
                if getattr(msg, name) is None:
                    text = f"a drill's {name} is required to start"
                    raise _reject(RejectCode.MALFORMED, label, name, text, msg)
    elif isinstance(msg, PreviewCommand):
        for name in ("position_step", "heading_step"):
            if not getattr(msg, name) > 0.0:
                raise _reject(RejectCode.OUT_OF_RANGE, label, name, "must be > 0", msg)
    elif isinstance(msg, TwistCommand):
        for name, (_, top), unit in (
            ("linear", LINEAR_SPEED_RANGE_M_S, "m/s"),
            ("angular", ANGULAR_SPEED_RANGE_RAD_S, "rad/s"),
        ):
            speed = math.sqrt(sum(x * x for x in getattr(msg, name)))
            if speed > top:
                text = (
                    f"speed {speed:.4g} {unit} exceeds {top:.4g} {unit}, the top of the settable "
                    "speed limit"
                )
                raise _reject(RejectCode.OUT_OF_RANGE, label, name, text, msg)


__all__ = [
    "ATTEMPTS_LIMIT_MAX",
    "AttemptRecord",
    "AttemptStatus",
    "AttemptsQuery",
    "AttemptsReply",
    "DRILL_SEED_MAX",
    "DrillAction",
    "DrillCommand",
    "DrillName",
    "DrillStatus",
    "KEY_TRAINING_ATTEMPTS",
    "decode_attempts_query",
    "decode_attempts_reply",
    "CLIENT_ID_MAX_LENGTH",
    "CLIENT_ID_PATTERN",
    "TWIST_REFRESH_S",
    "TWIST_TIMEOUT_S",
    "Teleop",
    "TwistCommand",
    "LimitedBy",
    "CMD_KEYS",
    "COMMAND_NAMES",
    "COMMAND_TYPES",
    "CONFIG_RANGES",
    "CONFIG_SETTINGS",
    "HEADING_NOISE_RANGE_RAD",
    "HOLD_REFRESH_S",
    "HOLD_TIMEOUT_S",
    "KEY_ALIVE_ALL",
    "KEY_ALIVE_CLIENTS",
    "KEY_ALIVE_CLIENT_PREFIX",
    "KEY_ALIVE_SIM",
    "KEY_ALIVE_STARTING",
    "CAMERA_RELAY",
    "KEY_CAMERA",
    "KEY_CAMERA_NODE_ALL",
    "KEY_CAMERA_NODE_CAMERA",
    "KEY_CAMERA_NODE_COVERAGE",
    "KEY_CMD_ALL",
    "KEY_CMD_PREFIX",
    "KEY_COVERAGE",
    "KEY_EVENTS",
    "KEY_GATE_PREVIEW",
    "KEY_PREFIX",
    "KEY_STATE",
    "MAX_PAYLOAD_BYTES",
    "MAX_REASON_CHARS",
    "UNIT_TOLERANCE",
    "CameraFrame",
    "ClientId",
    "Command",
    "CommandName",
    "ConfigCommand",
    "CoverageReport",
    "EstopCommand",
    "Event",
    "FieldModel",
    "GatePreview",
    "JogCommand",
    "JOG_BUTTONS",
    "JogButtonSpec",
    "JogFrame",
    "JogKind",
    "NoticeKind",
    "LeaseAction",
    "LeaseCommand",
    "Localization",
    "LocalizationStatus",
    "ExamPhase",
    "ExamStatus",
    "PresetAction",
    "PresetCommand",
    "PresetState",
    "PREVIEW_DEFAULT_STEPS",
    "PREVIEW_NEAR_RATIO",
    "PreviewButton",
    "PreviewCode",
    "PreviewCommand",
    "ProtocolError",
    "Quat",
    "RejectCode",
    "SEQ_MAX",
    "Scene",
    "SettingRange",
    "TOKEN_BYTES",
    "Token",
    "Reply",
    "ResetCommand",
    "State",
    "TargetCommand",
    "Vec3",
    "Vec6",
    "Joints",
    "alive_client_key",
    "client_from_alive_key",
    "cmd_key",
    "command_from_key",
    "decode_camera_frame",
    "decode_command",
    "decode_coverage",
    "decode_event",
    "decode_preview",
    "decode_reply",
    "decode_state",
    "encode",
    "is_new_content",
    "pack_face_mask",
    "peek",
    "quat",
    "unpack_face_mask",
    "vec3",
    "vec6",
    "joints",
]
