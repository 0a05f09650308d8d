(A full circle of radius 0.1 in, clockwise, 24 in/min: both axes reverse twice)
G20 G17 G90
G0 X0.1 Y0
G2 X0.1 Y0 I-0.1 J0 F24
M2
