"""GRBL 1.1 serial protocol: pure parsing of every message a controller sends.

Nothing here does I/O. :func:`parse_line` turns one received line into a message object:
``Ok``, ``Error(code)``, ``Alarm(code)``, ``Status``, ``Banner``, ``Feedback`` (``[MSG:..]``,
``[GC:..]``, ``[PRB:..]``...), ``Setting`` (``$n=v``), ``StartupLine`` (``>..:ok``) or
``Unknown`` for anything else (line noise included). Real-time command bytes are in
:data:`REALTIME`; they are single raw bytes and never get a newline.

References: the GRBL 1.1 "Interface" document (status report fields, push messages) and its
error/alarm code tables, reproduced in :data:`ERRORS` and :data:`ALARMS`.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

#: Real-time command bytes (they bypass the receive buffer; send as ``bytes([value])``).
REALTIME: dict[str, int] = {
    "status": 0x3F,          # ?
    "cycle_start": 0x7E,     # ~
    "feed_hold": 0x21,       # !
    "soft_reset": 0x18,      # ctrl-x
    "safety_door": 0x84,
    "jog_cancel": 0x85,
    "feed_ov_reset": 0x90,
    "feed_ov_plus10": 0x91,
    "feed_ov_minus10": 0x92,
    "feed_ov_plus1": 0x93,
    "feed_ov_minus1": 0x94,
    "rapid_ov_100": 0x95,
    "rapid_ov_50": 0x96,
    "rapid_ov_25": 0x97,
    "spindle_ov_reset": 0x99,
    "spindle_ov_plus10": 0x9A,
    "spindle_ov_minus10": 0x9B,
    "spindle_ov_plus1": 0x9C,
    "spindle_ov_minus1": 0x9D,
    "spindle_stop": 0x9E,
    "flood_toggle": 0xA0,
    "mist_toggle": 0xA1,
}
REALTIME_BYTES = frozenset(REALTIME.values())


def realtime(name: str) -> bytes:
    """The single raw byte of a real-time command, e.g. ``realtime("feed_hold") == b"!"``.

    Raises
    ------
    KeyError
        Unknown name; the message lists the valid ones.
    """
    try:
        return bytes([REALTIME[name]])
    except KeyError:
        raise KeyError(f"unknown real-time command {name!r}; valid: {', '.join(REALTIME)}") from None


#: error:N -> text (GRBL 1.1 error codes)
ERRORS: dict[int, str] = {
    1: "Expected command letter: G-code words consist of a letter and a value. Letter was not found.",
    2: "Bad number format: missing the expected G-code word value or numeric value format is not valid.",
    3: "Invalid statement: Grbl '$' system command was not recognized or supported.",
    4: "Value < 0: negative value received for an expected positive value.",
    5: "Setting disabled: homing cycle is not enabled via settings.",
    6: "Value < 3 usec: minimum step pulse time must be greater than 3 usec.",
    7: "EEPROM read fail: an EEPROM read failed; affected EEPROM restored to default values.",
    8: "Not idle: Grbl '$' command cannot be used unless Grbl is IDLE.",
    9: "G-code lock: G-code commands are locked out during alarm or jog state.",
    10: "Homing not enabled: soft limits cannot be enabled without homing also enabled.",
    11: "Line overflow: max characters per line exceeded; the line was not executed.",
    12: "Step rate > 30 kHz: a '$' setting value causes the step rate to exceed the maximum supported.",
    13: "Check door: safety door detected as opened and door state initiated.",
    14: "Line length exceeded: build info or startup line exceeded EEPROM line length limit; not stored.",
    15: "Travel exceeded: jog target exceeds machine travel; jog command ignored.",
    16: "Invalid jog command: jog command has no '=' or contains prohibited g-code.",
    17: "Setting disabled: laser mode requires PWM output.",
    20: "Unsupported command: unsupported or invalid g-code command found in block.",
    21: "Modal group violation: more than one g-code command from the same modal group in block.",
    22: "Undefined feed rate: feed rate has not yet been set or is undefined.",
    23: "G-code command in block requires an integer value.",
    24: "More than one g-code command that requires axis words found in block.",
    25: "Repeated g-code word found in block.",
    26: "No axis words found in block for g-code command or current modal state which requires them.",
    27: "Line number value is invalid.",
    28: "G-code command is missing a required value word.",
    29: "G59.x work coordinate systems are not supported.",
    30: "G53 only allowed with G0 and G1 motion modes.",
    31: "Axis words found in block when no command or current modal state uses them.",
    32: "G2 and G3 arcs require at least one in-plane axis word.",
    33: "Motion command target is invalid.",
    34: "Arc radius value is invalid.",
    35: "G2 and G3 arcs require at least one in-plane offset word.",
    36: "Unused value words found in block.",
    37: "G43.1 dynamic tool length offset is not assigned to configured tool length axis.",
    38: "Tool number greater than max supported value.",
}

#: ALARM:N -> text (GRBL 1.1 alarm codes)
ALARMS: dict[int, str] = {
    1: "Hard limit triggered. Machine position is likely lost; re-homing is highly recommended.",
    2: "G-code motion target exceeds machine travel. Machine position safely retained; may be unlocked.",
    3: "Reset while in motion. Position cannot be guaranteed; re-homing is highly recommended.",
    4: "Probe fail. The probe is not in the expected initial state before starting the probe cycle.",
    5: "Probe fail. Probe did not contact the workpiece within the programmed travel.",
    6: "Homing fail. Reset during active homing cycle.",
    7: "Homing fail. Safety door was opened during active homing cycle.",
    8: "Homing fail. Cycle failed to clear limit switch when pulling off.",
    9: "Homing fail. Could not find limit switch within search distance.",
}


def error_text(code: int) -> str:
    return ERRORS.get(code, f"unknown error code {code}")


def alarm_text(code: int) -> str:
    return ALARMS.get(code, f"unknown alarm code {code}")


# --------------------------------------------------------------------------- messages
@dataclass(frozen=True)
class Ok:
    """``ok``: the oldest outstanding line was accepted."""


@dataclass(frozen=True)
class Error:
    """``error:N``: the oldest outstanding line was rejected."""

    code: int

    @property
    def text(self) -> str:
        return error_text(self.code)


@dataclass(frozen=True)
class Alarm:
    """``ALARM:N`` push message (never a response to a line)."""

    code: int

    @property
    def text(self) -> str:
        return alarm_text(self.code)


@dataclass(frozen=True)
class Banner:
    """``Grbl 1.1h ['$' for help]``: printed at power-up and after every reset."""

    version: str
    raw: str


@dataclass(frozen=True)
class Feedback:
    """A bracketed push message: ``[MSG:..]``, ``[GC:..]``, ``[HLP:..]``, ``[PRB:..]``,
    ``[G54:..]``, ``[TLO:..]``, ``[VER:..]``, ``[OPT:..]``, ``[echo:..]``."""

    kind: str
    text: str


@dataclass(frozen=True)
class Setting:
    """``$n=value`` line of a ``$$`` report."""

    number: int
    value: str


@dataclass(frozen=True)
class StartupLine:
    """``>G54G20:ok`` (or ``:error:N``): a ``$N`` startup block ran."""

    line: str
    result: str


@dataclass(frozen=True)
class Unknown:
    """Anything that is not a GRBL message (e.g. line noise)."""

    raw: str


@dataclass(frozen=True)
class Status:
    """A real-time status report ``<State|field:..|...>``.

    Attributes
    ----------
    state : str
        ``Idle, Run, Hold, Jog, Alarm, Door, Check, Home, Sleep``.
    substate : int or None
        ``Hold:0`` (hold complete) / ``Hold:1`` (decelerating); ``Door:0..3``.
    mpos, wpos : tuple of float or None
        Machine / work position (report units); only one is sent, the other is derived
        when a work offset is known (``wpos = mpos - wco``).
    wco : tuple of float or None
        Work coordinate offset, sent now and then.
    buffer_blocks, buffer_bytes : int or None
        ``Bf:`` free planner blocks and free receive-buffer bytes.
    line_number : int or None
        ``Ln:`` line number of the executing block.
    feed, spindle : float or None
        ``F:`` or ``FS:`` current feed rate and spindle speed.
    overrides : tuple of int or None
        ``Ov:`` feed, rapid, spindle override percentages.
    pins : str
        ``Pn:`` active input pins, letters from ``XYZPDHRS`` (empty when none).
    accessories : str
        ``A:`` accessory state letters: ``S`` spindle CW, ``C`` CCW, ``F`` flood, ``M`` mist.
    extra : dict
        Fields not in GRBL 1.1 (grblHAL and forks add some), kept verbatim.
    """

    state: str
    substate: int | None = None
    mpos: tuple[float, ...] | None = None
    wpos: tuple[float, ...] | None = None
    wco: tuple[float, ...] | None = None
    buffer_blocks: int | None = None
    buffer_bytes: int | None = None
    line_number: int | None = None
    feed: float | None = None
    spindle: float | None = None
    overrides: tuple[int, int, int] | None = None
    pins: str = ""
    accessories: str = ""
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def full_state(self) -> str:
        """``Hold:0`` style state, as GRBL prints it."""
        return self.state if self.substate is None else f"{self.state}:{self.substate}"


Message = Ok | Error | Alarm | Banner | Feedback | Setting | StartupLine | Unknown | Status

STATES = ("Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep")
# "Grbl 1.1h ['$' for help]", "GrblHAL 1.1f ['$' or '$HELP' for help]",
# "Grbl 3.4 [FluidNC v3.4.2 (wifi) '$' for help]"; boot noise may precede it on the line
_BANNER_RE = re.compile(r"(?:^|[^A-Za-z])Grbl(?:HAL)?\s+(\d[\w.]*)")
_CODE_RE = re.compile(r"^(error|ALARM):(\d+)$")
_SETTING_RE = re.compile(r"^\$(\d+)=(.*)$")
_STARTUP_RE = re.compile(r"^>(.*):(ok|error:\d+)$")


class ProtocolError(ValueError):
    """A status report or message that claims a known form but is malformed."""


def _floats(text: str, what: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ProtocolError(f"bad numbers in {what}: {text!r}") from None


def parse_status(text: str) -> Status:
    """Parse ``<Idle|MPos:0.000,0.000,0.000|FS:0,0>`` (with or without the chevrons).

    Raises
    ------
    ProtocolError
        Unknown state word or malformed known field.
    """
    body = text.strip()
    if body.startswith("<") and body.endswith(">"):
        body = body[1:-1]
    parts = body.split("|")
    state, _, sub = parts[0].partition(":")
    if state not in STATES:
        raise ProtocolError(f"unknown machine state {parts[0]!r}")
    kw: dict = {"state": state, "extra": {}}
    if sub:
        try:
            kw["substate"] = int(sub)
        except ValueError:
            raise ProtocolError(f"bad substate in {parts[0]!r}") from None
    for part in parts[1:]:
        name, sep, value = part.partition(":")
        if not sep:
            kw["extra"][name] = ""
            continue
        if name == "MPos":
            kw["mpos"] = _floats(value, name)
        elif name == "WPos":
            kw["wpos"] = _floats(value, name)
        elif name == "WCO":
            kw["wco"] = _floats(value, name)
        elif name == "Bf":
            v = _floats(value, name)
            if len(v) != 2:
                raise ProtocolError(f"Bf needs blocks,bytes: {value!r}")
            kw["buffer_blocks"], kw["buffer_bytes"] = int(v[0]), int(v[1])
        elif name == "Ln":
            kw["line_number"] = int(_floats(value, name)[0])
        elif name == "F":
            kw["feed"] = _floats(value, name)[0]
        elif name == "FS":
            v = _floats(value, name)
            if len(v) != 2:
                raise ProtocolError(f"FS needs feed,speed: {value!r}")
            kw["feed"], kw["spindle"] = v
        elif name == "Ov":
            v = _floats(value, name)
            if len(v) != 3:
                raise ProtocolError(f"Ov needs feed,rapid,spindle: {value!r}")
            kw["overrides"] = tuple(int(x) for x in v)
        elif name == "Pn":
            if not set(value) <= set("XYZABCPDHRS"):
                raise ProtocolError(f"unknown pin letters in Pn:{value}")
            kw["pins"] = value
        elif name == "A":
            if not set(value) <= set("SCFMT"):
                raise ProtocolError(f"unknown accessory letters in A:{value}")
            kw["accessories"] = value
        else:
            kw["extra"][name] = value
    st = Status(**kw)
    return st


def with_work_position(status: Status, wco: tuple[float, ...] | None) -> Status:
    """Fill in whichever of MPos/WPos is missing from the last known work offset."""
    import dataclasses

    wco = status.wco or wco
    if wco is None:
        return status
    if status.mpos is not None and status.wpos is None:
        return dataclasses.replace(status, wpos=tuple(m - o for m, o in zip(status.mpos, wco)))
    if status.wpos is not None and status.mpos is None:
        return dataclasses.replace(status, mpos=tuple(w + o for w, o in zip(status.wpos, wco)))
    return status


def parse_line(raw: str | bytes) -> Message:
    """Classify one received line (newline already removed).

    Bytes are decoded as ASCII with non-printable characters dropped first, so leading
    line noise does not hide an ``ok``. Never raises: malformed input is :class:`Unknown`.
    """
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    text = "".join(c for c in raw if " " <= c <= "~").strip()
    if text == "ok":
        return Ok()
    m = _CODE_RE.match(text)
    if m:
        code = int(m.group(2))
        return Error(code) if m.group(1) == "error" else Alarm(code)
    if text.startswith("<") and text.endswith(">"):
        try:
            return parse_status(text)
        except ProtocolError:
            return Unknown(text)
    if text.startswith("[") and text.endswith("]"):
        kind, sep, rest = text[1:-1].partition(":")
        return Feedback(kind, rest) if sep else Feedback("", kind)
    m = _BANNER_RE.search(text)
    if m:
        return Banner(m.group(1), text)
    m = _SETTING_RE.match(text)
    if m:
        return Setting(int(m.group(1)), m.group(2))
    m = _STARTUP_RE.match(text)
    if m:
        return StartupLine(m.group(1), m.group(2))
    return Unknown(text)


def parse_settings(lines) -> dict[int, str]:
    """``$$`` report lines (str or parsed) -> {number: value string}."""
    out: dict[int, str] = {}
    for line in lines:
        msg = line if isinstance(line, Setting) else parse_line(line)
        if isinstance(msg, Setting):
            out[msg.number] = msg.value
    return out
