(A slot: two passes 0.1 in apart joined by half circles - the path comes back near itself)
G20 G17 G90
G0 X0 Y0
G1 X0.3 F24
G3 X0.3 Y0.1 R0.05
G1 X0
G3 X0 Y0 R0.05
M2
