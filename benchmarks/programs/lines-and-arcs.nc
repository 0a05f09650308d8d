(issue 25's lines-and-arcs program: 2 in and 1 in lines, two R 0.5 in arcs, F120 = 2 in/s)
G20 G17 G90
G0 X0 Y0
G1 X2 Y0 F120
G3 X2 Y1 I0 J0.5
G1 X1 Y1
G3 X0 Y1 I-0.5 J0
G1 X0 Y0
M2
