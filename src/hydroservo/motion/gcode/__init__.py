"""The G-code reader: a part program's words, expressions, control flow and modes read
into a contour (:func:`hydroservo.motion.gcode.interpreter.read_gcode`)."""
