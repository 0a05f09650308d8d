"""What the servo is told to do: contours of lines and arcs, part programs (the G-code
reader in :mod:`hydroservo.motion.gcode`), cutter compensation, the trajectory planner
and timed command tables; contours loaded by name or by a file's suffix.

Imports nothing above :mod:`hydroservo.io`; :mod:`hydroservo.model` is its sibling."""
