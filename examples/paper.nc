(The paper's test contour, Fig. 2, in inches, at 24 in/min)
G20 G17 G90
G0 X-0.140255 Y0.045834          (rapid to point 1: positions the tool)
G1 X-0.100310 Y0.043741 F24      (1-2)
G1 X-0.072025 Y0.072025          (2-3)
G2 X0.072025 Y0.072025 I0.072025 J-0.072025   (3-4-5, clockwise over the top)
G1 Y0.012025                     (5-6)
G1 X0.092025                     (6-7)
M2
