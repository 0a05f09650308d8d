"""The SI drive axes of issue 22 as its tests run them: each plant under each of its
controllers (the ball screw and the linear motor, under the cascade and LinuxCNC's PID).

The cascade runs on the shipped machines' own start values; the PID on gains that give it
a stable loop with some 20 deg of phase margin or more at a 250 us servo period (the ball
screw's read at the motor, as LinuxCNC's encoder feedback)."""

import hydroservo as hs
from hydroservo.model.machine import Machine

PLANTS = ("ballscrew", "linear_motor")
CONTROLLERS = ("cascade", "pid")
COMBINATIONS = tuple((p, c) for p in PLANTS for c in CONTROLLERS)
PID_PERIOD_S = 2.5e-4
PID = {
    "linear_motor": {"P": 23000.0, "I": 3e5, "D": 250.0, "FF1": 150.0, "FF2": 1.5},
    "ballscrew": {"P": 4000.0, "I": 2e4, "D": 160.0, "position_feedback": "motor"},
}


def drive_machine(plant: str, controller: str, linear: bool = False) -> Machine:
    """The shipped ``plant`` machine under ``controller`` (its linear limit if ``linear``),
    the controller's start values in the machine."""
    machine = hs.load_machine(plant)
    if controller == "pid":
        values = {"controller": "pid", "servo_period": PID_PERIOD_S, **PID[plant]}
        machine = Machine.from_mapping(values, source=f"{plant}_pid.toml", base=machine)
        machine = machine.model_copy(update={"name": f"{plant}_pid"})
    return machine.linear_limit() if linear else machine


def machine_file(tmp_path, plant: str, controller: str) -> str:
    """A machine file of ``plant`` under ``controller`` (for the command line)."""
    if controller == "cascade":
        return plant
    lines = [f'base = "{plant}"', 'controller = "pid"', f"servo_period = {PID_PERIOD_S}"]
    for key, value in PID[plant].items():
        lines.append(f"{key} = {value!r}" if not isinstance(value, str) else f'{key} = "{value}"')
    path = tmp_path / f"{plant}_pid.toml"
    path.write_text("\n".join(lines) + "\n")
    return str(path)
