(Rectangle 0.4 x 0.2 in with 0.05 in corner radii, counter-clockwise, 24 in/min)
G20 G17 G90
G0 X0.05 Y0
G1 X0.35 F24
G3 X0.4 Y0.05 I0 J0.05
G1 Y0.15
G3 X0.35 Y0.2 I-0.05 J0
G1 X0.05
G3 X0 Y0.15 I0 J-0.05
G1 Y0.05
G3 X0.05 Y0 I0.05 J0
M2
