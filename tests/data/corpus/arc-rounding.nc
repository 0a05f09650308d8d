(profile of arcs whose centres and end points the CAM system rounded to 0.001 mm)
(written for hydroservo's tests in the form of CAMotics' botomata example: the radii)
(to an arc's start and end differ by up to 0.0008 mm, which LinuxCNC accepts)
G21 G90 G17
G0 Z5.
G0 X0. Y0.
G1 Z-1. F100.
G1 X20. F500.
G3X23.893 Y1.815 I0.000 J5.082
G2X27.558 Y2.797 I2.533 J-2.126
G3X35.126 Y4.475 I2.467 J6.778
G2X38.269 Y5.777 I3.143 J-3.143
G1 X38.269 Y10.777
G1 X0. Y20.
G1 X0. Y0.
G0 Z5.
M30
