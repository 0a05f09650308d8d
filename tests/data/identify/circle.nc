(Held-out validation of the identification tests: a full circle of radius 0.05 in)
(clockwise at 24 in/min: both axes reverse twice)
G20 G17 G90
G0 X0.05 Y0
G2 X0.05 Y0 I-0.05 J0 F24
M2
