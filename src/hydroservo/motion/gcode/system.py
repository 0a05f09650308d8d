"""The read-only parameters a G-code program reads from its controller.

LinuxCNC's (``#<_x>``... the current point, the modes ``#<_imperial>``, ``#<_absolute>``...,
``#5420``-``#5422``, HAL pins ``#<_hal[pin]>`` from the reader's ``hal`` option) and, in
a Fanuc macro program, Fanuc's system variables (``#4001``-``#4015`` the modal G codes,
``#4109`` F, ``#4119`` S, ``#5001``... the current point). Both are functions of the
reader's state (:class:`hydroservo.motion.gcode.state.ReaderState`); the interpreter gives
:func:`system_parameter` to the state's :class:`~hydroservo.motion.gcode.expressions.Parameters`
as their ``system``.
"""

from __future__ import annotations

from hydroservo.motion.gcode.expressions import ExprError
from hydroservo.motion.gcode.moves import offset_z, program_point
from hydroservo.motion.gcode.state import CANNED_CYCLES, ReaderState

__all__ = ["system_parameter", "fanuc_system_variable"]


def system_parameter(reader: ReaderState, ref: int | str) -> float | None:
    """LinuxCNC's read-only parameters: ``#<_x>``... the current point, the modes
    (``#<_imperial>``, ``#<_absolute>``, ...), ``#5420``-``#5422`` the current point,
    ``#<_hal[pin]>`` from the ``hal`` option; in a Fanuc macro program Fanuc's modal
    and position variables (``#4003``, ``#5001``...: :func:`fanuc_system_variable`); None
    for any other."""
    state = reader.state
    if isinstance(ref, int):
        if 5420 <= ref <= 5421:
            return program_point(reader)[ref - 5420]
        if ref == 5422:
            return (state.z - offset_z(reader)) / state.units
        return fanuc_system_variable(reader, ref) if reader.fanuc_program else None
    if ref.startswith("_hal["):
        pin = ref[5:].rstrip("]")
        if pin in reader.hal:
            return reader.hal[pin]
        raise ExprError(
            f"the program reads HAL pin '{pin}', which the controller reads at run time: "
            f"give its value (hydroservo --hal {pin}=VALUE COMMAND ..., or the reader "
            f"option hal={{'{pin}': VALUE}})"
        )
    if ref.startswith("_ini["):
        raise ExprError(
            f"the program reads the INI setting {ref[4:]}, which comes from the "
            f"machine's configuration at run time (hydroservo has none)"
        )
    x, y = program_point(reader)
    values = {
        "_x": x,
        "_y": y,
        "_z": (state.z - offset_z(reader)) / state.units,
        "_imperial": float(state.units == 1.0),
        "_metric": float(state.units != 1.0),
        "_absolute": float(state.absolute),
        "_incremental": float(not state.absolute),
        "_feed": (state.feed or 0.0) * 60.0 / state.units,
        "_rpm": state.spindle,
        "_motion_mode": float((state.motion or 80) * 10),
        "_plane": float(state.plane * 10),
        "_coord_system": float(530 + 10 * state.coordinate_system),
        "_ccomp": 400.0
        if reader.comp is None
        else (410.0 if reader.comp.side == "left" else 420.0),
        "_units_per_minute": float(state.feed_mode == 94),
        "_units_per_rev": float(state.feed_mode == 95),
        "_inverse_time": float(state.feed_mode == 93),
        "_spindle_rpm_mode": float(not state.css),
        "_spindle_css_mode": float(state.css),
        "_lathe_diameter_mode": float(state.diameter_mode),
        "_lathe_radius_mode": float(not state.diameter_mode),
        "_call_level": float(len(reader.frames or [None]) - 1),  # 0 before the run
        "_remap_level": 0.0,
        "_task": 1.0,  # the program runs (not a preview)
        "_vmajor": 2.0,
        "_vminor": 9.0,
        "_value": 0.0,
        "_value_returned": 0.0,
    }
    return values.get(ref)


def fanuc_system_variable(reader: ReaderState, ref: int) -> float | None:
    """Fanuc's read-only system variables that a macro reads to save and restore the
    modes or to start from the current point: #4001-#4015 the modal G codes (group
    01 motion, 02 plane, 03 G90/G91, 05 feed mode, 06 units, 07 cutter compensation,
    09 canned cycle, 10 return level, 13 spindle mode, 14 work offset, 15 path
    mode), #4109 F, #4119 S, #5001-#5003 and #5041-#5043 the current point in work
    coordinates (program units; the command has no lag). None for any other."""
    state = reader.state
    if ref in (5001, 5002, 5041, 5042):
        return program_point(reader)[(ref - 1) % 10]
    if ref in (5003, 5043):
        return (state.z - offset_z(reader)) / state.units
    if ref == 4001:
        if state.motion not in (0, 1, 2, 3):
            raise ExprError(
                "#4001 (the group 01 motion code) is not known here (a canned cycle, "
                "a spline or no motion mode is in effect)"
            )
        return float(state.motion)
    if ref == 4014 and state.coordinate_system > 6:
        raise ExprError("#4014: G59.1-G59.3 have no Fanuc group 14 code")
    comp = 40 if reader.comp is None else (41 if reader.comp.side == "left" else 42)
    values = {
        4002: state.plane,
        4003: 90 if state.absolute else 91,
        4005: state.feed_mode,
        4006: 20 if state.units == 1.0 else 21,
        4007: comp,
        4009: state.motion if state.motion in CANNED_CYCLES else 80,
        4010: 99 if state.retract_to_r else 98,
        4013: 96 if state.css else 97,
        4014: 53 + state.coordinate_system,
        4015: 61 if state.exact_stop else 64,
        4109: (state.feed or 0.0) * 60.0 / state.units,
        4119: state.spindle,
    }
    value = values.get(ref)
    return None if value is None else float(value)
