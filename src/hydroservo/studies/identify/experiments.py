"""Test motions to measure (``hydroservo experiment``): what each excites, as G-code and
as a command table.

Each kind is a short G-code program (G20, G90, G1 moves at their own feeds, G4 dwells,
or a G2 circle); its command table is that program's own command, so running the
G-code on the machine and logging the command and the slides gives the measurement that
``identify`` fits.

For an SI drive machine (``make_motion(..., machine=...)``, ``experiment --machine``)
the kinds suit its plant: a ball screw's chirp rises from a twentieth of its axial
resonance to 1.5 times it (the two-mass resonance shows), in chords of
``DRIVE_CHORD_S`` (at least 20 per period up to the 200 Hz a chirp may reach), its
amplitude small enough that the commanded acceleration at the top frequency asks at
most ``CHIRP_CURRENT_FRACTION`` of the current limit (so that even full acceleration
feedforward stays linear); the notes name the plant's values each kind identifies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import limits, options
from hydroservo.motion.command import CommandTable
from hydroservo.motion.contour import Contour

__all__ = [
    "KINDS",
    "NOTES",
    "EXCITES",
    "USES",
    "DRIVE_NOTES",
    "ExperimentMotion",
    "make_motion",
    "separating_experiment",
]

KINDS = ("step", "ramp", "chirp", "circle", "reversal")
MIN_FEED, MAX_FEED = options.TEST_FEED_IN_PER_MIN  # in/min
MAX_AMPLITUDE_IN, MAX_CYCLES = options.MAX_TEST_AMPLITUDE_IN, options.MAX_TEST_CYCLES
MIN_CHIRP_HZ = 0.05  # the lowest start of a chirp (its chords' feeds stay above 1e-3 in/min)
NOTES = {
    "step": "small fast moves with settles: the loop's dynamics (oil stiffness B/V, "
    "inertias JM and JL, shaft spring KS, valve and filter lags TV, Trf, flow gain K4; "
    "large steps reach the flow limit SQ)",
    "ramp": "moves at several constant feeds out and back: the friction law (Coulomb TF "
    "against viscous alpha, alphaB from the steady pressure at each speed), the leakage "
    "and the gear ratio KG",
    "chirp": "a circle at a frequency rising from low to high, each axis a swept sine: "
    "the resonances (JL against KS, JM and JL against the oil stiffness B/V) and the lags",
    "circle": "a full circle at one feed: both axes reverse twice (quadrant glitches of "
    "friction and backlash); the usual held-out validation",
    "reversal": "slow back-and-forth moves on each axis with settles: Coulomb friction TF "
    "and backlash thetaD (the lost motion and the stick at every reversal)",
}
# What each kind identifies on an SI drive (its plant's and controller's keys).
DRIVE_NOTES = {
    "step": "small fast moves with settles: the loops' dynamics and the mechanics "
    "(J_motor, mass, torque_constant; large steps reach the current limit current_max)",
    "ramp": "moves at several constant feeds out and back: the friction law "
    "(friction_coulomb against friction_viscous from the force at each speed)",
    "chirp": "a circle at a frequency rising up past the plant's resonance, each axis a "
    "swept sine: the mechanics (J_motor against mass through k_axial, c_axial; a "
    "cylinder's mass against its oil stiffness, bulk_modulus) and the loops' lags (Kp, "
    "Tn, Kv)",
    "circle": "a full circle at one feed: both axes reverse twice (quadrant glitches of "
    "friction and backlash); the usual held-out validation",
    "reversal": "slow back-and-forth moves on each axis with settles: Coulomb and "
    "Stribeck friction (friction_coulomb, friction_stribeck) and backlash at every "
    "reversal",
}
DRIVE_CHORD_S = 2e-4  # the chirp's chords on a drive, s
CHIRP_CURRENT_FRACTION = 0.5  # of current_max at the chirp's top frequency, rigid axis
DRIVE_CHIRP_AMPLITUDE_IN = 0.02 / 25.4  # the drive chirp's largest default, in (20 um)
# ... and each key of an SI drive's plant and controller.
DRIVE_EXCITES = {
    "mass": ("chirp", "step"),
    "J_motor": ("chirp", "step"),
    "k_axial": ("chirp",),
    "c_axial": ("chirp",),
    "lead": ("ramp",),
    "torque_constant": ("step", "chirp"),
    "force_constant": ("step", "chirp"),
    "current_max": ("step",),
    "current_bandwidth_hz": ("chirp", "step"),
    "friction_coulomb": ("reversal", "ramp"),
    "friction_stribeck": ("reversal",),
    "stribeck_velocity": ("reversal",),
    "friction_viscous": ("ramp", "chirp"),
    "backlash": ("reversal", "circle"),
    "cogging_force": ("ramp",),
    "cogging_pitch": ("ramp",),
    "Kv": ("step", "chirp"),
    "Kp": ("chirp", "step"),
    "Tn": ("chirp", "step"),
    # the cylinder's: the oil's stiffness against the mass rings at its natural frequency
    # (the chirp passes it); the valve's flow and the pressures set the speed per opening
    "bulk_modulus": ("chirp", "step"),
    "dead_volume_a": ("chirp",),
    "dead_volume_b": ("chirp",),
    "area_a": ("ramp", "chirp"),
    "area_b": ("ramp", "chirp"),
    "stroke": ("chirp",),
    "supply_pressure": ("ramp", "step"),
    "tank_pressure": ("ramp",),
    "valve_rated_flow": ("ramp", "step"),
    "valve_rated_drop": ("ramp", "step"),
    "valve_bandwidth_hz": ("chirp",),
    "valve_damping": ("chirp",),
    "leakage": ("ramp", "step"),
    "pressure_gain": ("chirp", "step"),
    "pressure_filter_s": ("chirp", "step"),
}
# Which kinds excite each machine key best (first is best).
EXCITES = {
    "TF": ("reversal", "ramp"),
    "thetaD": ("reversal", "circle"),
    "alpha": ("ramp",),
    "alphaB": ("ramp", "chirp"),
    "JL": ("chirp", "step"),
    "JM": ("chirp", "step"),
    "KS": ("chirp", "step"),
    "B": ("chirp", "step"),
    "V": ("chirp", "step"),
    "Trf": ("chirp", "step"),
    "TV": ("chirp", "step"),
    "K4": ("step", "ramp"),
    "KQ": ("step", "ramp"),
    "KH": ("step", "ramp"),
    "SQ": ("step",),
    "SH": ("step",),
    "K5": ("ramp", "chirp"),
    "KG": ("ramp",),
    "dm": ("ramp", "chirp"),
    **DRIVE_EXCITES,
}


def separating_experiment(key: str, other: str | None = None) -> str:
    """Which ``experiment --kind`` would determine ``key`` (or separate it from
    ``other``), as a sentence."""
    if {key, other} == {"B", "V"}:
        return "no experiment separates B from V (the model has only B/V): fit one"
    first = EXCITES.get(key, ("chirp",))
    notes = DRIVE_NOTES if key in DRIVE_EXCITES else NOTES
    if other is None:
        return (
            f"measure `hydroservo experiment --kind {first[0]}` and add it with --data "
            f"({notes[first[0]].split(':')[0]})"
        )
    second = EXCITES.get(other, ("chirp",))
    if first[0] != second[0]:
        return (
            f"add measurements of `experiment --kind {first[0]}` (for {key}) and "
            f"`--kind {second[0]}` (for {other}) with --data"
        )
    return (
        f"add a `experiment --kind {first[0]}` at a second amplitude or feed, or "
        f"`--kind {(first[1:] or second[1:] or ('step',))[0]}`, with --data"
    )


@dataclass(frozen=True)
class ExperimentMotion:
    """A test motion: the G-code program, its contour and command table, and its note.

    Attributes
    ----------
    kind : str
    gcode : str
        The program text (inches).
    contour : Contour
    command : CommandTable
        The program's command, s and in.
    note : str
        What it identifies.
    """

    kind: str
    gcode: str
    contour: Contour
    command: CommandTable
    note: str

    def __repr__(self) -> str:
        return (
            f"ExperimentMotion({self.kind}: {len(self.contour.segments)} segments, "
            f"{self.command.t[-1]:.3g} s)"
        )

    def to_dict(self) -> dict:
        """Kind, duration (s), segments and the note."""
        return {
            "kind": self.kind,
            "duration_s": float(self.contour.duration),
            "segments": len(self.contour.segments),
            "note": self.note,
        }


def _fmt(v: float) -> str:
    return f"{v:.6f}".rstrip("0").rstrip(".") if v != 0 else "0"


def _program(kind: str, moves: list[str], start: tuple[float, float], note: str) -> str:
    lines = [
        f"(hydroservo experiment --kind {kind}: {note})",
        "G20 G17 G90",
        f"G0 X{_fmt(start[0])} Y{_fmt(start[1])}",
        *moves,
        "M2",
    ]
    return "\n".join(lines) + "\n"


# The options each kind uses beyond --amplitude (any other given is refused: it would be
# ignored without a word).
USES = {
    "step": ("feed", "cycles"),
    "ramp": ("feed",),
    "chirp": ("frequencies", "duration"),
    "circle": ("feed",),
    "reversal": ("feed", "cycles"),
}


def make_motion(
    kind: str,
    amplitude: float | None = None,
    feed: float | None = None,
    cycles: int | None = None,
    frequencies: tuple[float, float] | None = None,
    duration: float | None = None,
    machine=None,
) -> ExperimentMotion:
    """Build a test motion of one kind.

    Parameters
    ----------
    kind : str
        One of ``KINDS``.
    amplitude : float, optional
        Size of the motion, in (default per kind: step 0.01, ramp 0.1, chirp 0.005,
        circle 0.1 radius, reversal 0.05).
    feed : float, optional
        Feed, in/min (default per kind: step 60, ramp 24 (and 6 and 1.5), circle 24,
        reversal 6).
    cycles : int, optional
        Repeats (steps, reversals; default 2).
    frequencies : (float, float), optional
        Chirp: start and end frequency, Hz (default 2 to 40; on a drive machine with a
        resonance, a twentieth of it to 1.5 times it).
    duration : float, optional
        Chirp: its length, s (default 2).
    machine : Machine, name or path, optional
        The machine it is for: on an SI drive the defaults and notes suit its plant
        (the module's description); the paper's machine (or none) as before.

    Returns
    -------
    ExperimentMotion

    Raises
    ------
    InputError
        For an unknown kind, a value out of its range, or an option the kind does not
        use (``USES``).
    """
    from hydroservo.motion.gcode.interpreter import parse_gcode

    if kind not in KINDS:
        raise InputError(f"--kind: unknown kind {kind!r} (known: {', '.join(KINDS)})")
    given = {"feed": feed, "cycles": cycles, "frequencies": frequencies, "duration": duration}
    for name, value in given.items():
        if value is not None and name not in USES[kind]:
            uses = ", ".join(f"--{u}" for u in USES[kind])
            raise InputError(
                f"--{name}: --kind {kind} does not use it (it uses --amplitude, {uses})"
            )
    if isinstance(machine, (str, Path)):
        from hydroservo.model.machine import load_machine

        machine = load_machine(machine)
    drive = machine is not None and machine.drive
    cycles = 2 if cycles is None else cycles
    if frequencies is None:
        frequencies = drive_chirp_band(machine) if drive else (2.0, 40.0)
    duration = 2.0 if duration is None else duration
    defaults = {"step": 0.01, "ramp": 0.1, "chirp": 0.005, "circle": 0.1, "reversal": 0.05}
    if drive:
        defaults["chirp"] = drive_chirp_amplitude(machine, frequencies[1])
    feeds = {"step": 60.0, "ramp": 24.0, "chirp": 0.0, "circle": 24.0, "reversal": 6.0}
    a = defaults[kind] if amplitude is None else float(amplitude)
    f = feeds[kind] if feed is None else float(feed)
    if not (0 < a <= MAX_AMPLITUDE_IN):
        raise InputError(f"--amplitude: must be > 0 and at most {MAX_AMPLITUDE_IN:g} in, got {a:g}")
    if kind != "chirp" and not (MIN_FEED <= f <= MAX_FEED):
        raise InputError(f"--feed: must be {MIN_FEED:g} to {MAX_FEED:g} in/min, got {f:g}")
    if not (isinstance(cycles, int) and 1 <= cycles <= MAX_CYCLES):
        raise InputError(f"--cycles: must be a whole number 1 .. {MAX_CYCLES}, got {cycles!r}")
    moves: list[str] = []
    start = (0.0, 0.0)
    if kind == "step":
        for _ in range(cycles):
            for axis in ("X", "Y"):
                moves += [f"G1 {axis}{_fmt(a)} F{_fmt(f)}", "G4 P0.25"]
                moves += [f"G1 {axis}0 F{_fmt(f)}", "G4 P0.25"]
    elif kind == "ramp":
        for speed in (f, f / 4, f / 16):
            moves += [f"G1 X{_fmt(a)} Y{_fmt(a / 2)} F{_fmt(speed)}", "G4 P0.1"]
            moves += [f"G1 X0 Y0 F{_fmt(speed)}", "G4 P0.1"]
    elif kind == "reversal":
        for _ in range(cycles):
            for axis in ("X", "Y"):
                moves += [f"G1 {axis}{_fmt(a)} F{_fmt(f)}", "G4 P0.1"]
                moves += [f"G1 {axis}{_fmt(-a)}", "G4 P0.1", f"G1 {axis}0"]
    elif kind == "circle":
        start = (a, 0.0)
        moves = [f"G2 X{_fmt(a)} Y0 I{_fmt(-a)} J0 F{_fmt(f)}"]
    else:  # chirp: a circle at a rising frequency, in chords of 2 ms (a drive's finer)
        moves = _chirp_moves(a, frequencies, duration, DRIVE_CHORD_S if drive else 0.002, drive)
    note = DRIVE_NOTES[kind] if drive else NOTES[kind]
    text = _program(kind, moves, start, note)
    contour = parse_gcode(text, f"experiment --kind {kind}")
    # a slow feed over a long way: refused before its command table is sampled
    limits.check_motion_time(
        contour.duration, f"experiment --kind {kind}", advice="a higher --feed"
    )
    # the program's own command up to its end (without the lead-out a run adds)
    ct, cx, cy = contour.command_table(contour.duration)
    keep = ct < contour.duration - 1e-12
    end = contour.segments[-1].end
    command = CommandTable(
        np.append(ct[keep], contour.duration),
        np.append(cx[keep], end[0]),
        np.append(cy[keep], end[1]),
    )
    return ExperimentMotion(kind, text, contour, command, note)


def _chirp_moves(
    a: float, frequencies: tuple[float, float], duration: float, chord: float, fine: bool
) -> list[str]:
    """The chirp's G1 chords: a circle of radius ``a`` (in) from (0, 0) whose frequency
    rises linearly over ``duration``, one chord every ``chord`` s (``fine``: positions
    and feeds with more digits, for a drive's micrometres)."""
    f0, f1 = frequencies
    if not (MIN_CHIRP_HZ <= f0 < f1 <= 200):
        raise InputError(
            f"--frequencies: need {MIN_CHIRP_HZ:g} <= start < end <= 200 Hz, got {f0}:{f1}"
        )
    low, high = options.CHIRP_SECONDS
    if not (low <= duration <= high):
        raise InputError(f"--duration: must be {low:g} .. {high:g} s, got {duration:g}")
    t = np.arange(0.0, duration + 1e-12, chord)
    phase = 2 * math.pi * (f0 * t + 0.5 * (f1 - f0) / duration * t**2)
    x, y = a * np.sin(phase), a * np.cos(phase) - a
    places, feed_places = (9, 7) if fine else (7, 4)
    moves = []
    for k in range(1, t.size):
        step = math.hypot(x[k] - x[k - 1], y[k] - y[k - 1])
        speed = 60.0 * step / (t[k] - t[k - 1])
        moves.append(f"G1 X{x[k]:.{places}f} Y{y[k]:.{places}f} F{speed:.{feed_places}f}")
    return moves


def drive_chirp_band(machine) -> tuple[float, float]:
    """A drive chirp's default frequencies, Hz: a twentieth of the plant's resonance to
    1.5 times it (at most 200 Hz), for a plant with one (a ball screw's two-mass
    resonance); else 2 to 40."""
    plant = machine.x.plant
    if not hasattr(plant, "resonance"):
        return (2.0, 40.0)
    f = max(plant.resonance()) / (2 * math.pi)
    return (max(MIN_CHIRP_HZ, float(f"{f / 20:.2g}")), min(200.0, float(f"{1.5 * f:.3g}")))


def drive_chirp_amplitude(machine, top_hz: float) -> float:
    """A drive chirp's default amplitude, in: ``DRIVE_CHIRP_AMPLITUDE_IN``, or less so
    that the commanded acceleration at ``top_hz`` asks ``CHIRP_CURRENT_FRACTION`` of the
    current limit of the rigid axis (of the slower axis), rounded down to 2 digits."""
    a = DRIVE_CHIRP_AMPLITUDE_IN
    for axis in machine.axes:
        plant = axis.plant
        limit = getattr(plant, "current_max", math.inf)
        per_accel = getattr(plant, "current_per_acceleration", 0.0)
        if math.isfinite(limit) and per_accel > 0:
            accel = CHIRP_CURRENT_FRACTION * limit / per_accel  # m/s^2
            a = min(a, accel / (2 * math.pi * top_hz) ** 2 / 0.0254)
    digits = 10.0 ** (math.floor(math.log10(a)) - 1)
    return math.floor(a / digits) * digits
