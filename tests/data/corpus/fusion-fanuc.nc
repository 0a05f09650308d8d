%
O1001 (BRACKET)
(written for hydroservo's tests in the form of a Fanuc post-processor's output from a CAM system such as Fusion 360)
(T1 D=6. CR=0. - ZMIN=-3. - FLAT END MILL)
G90 G94 G17
G21

(2D CONTOUR1)
T1 M6
S8000 M3
G54
M8
G0 X-2.5 Y-6.
G43 Z15. H1
G0 Z5.
G1 Z1. F300.
G1 Z-3.
G1 Y-4. F1000.
G1 X42.5
G3 X44. Y-2.5 I0. J1.5
G1 Y22.5
G3 X42.5 Y24. I-1.5 J0.
G1 X12.5
G2 X10. Y26.5 I0. J2.5
G1 Y32.5
G3 X8.5 Y34. I-1.5 J0.
G1 X-2.5
G3 X-4. Y32.5 I0. J-1.5
G1 Y-2.5
G3 X-2.5 Y-4. I1.5 J0.
G0 Z15.
M9
M5
G28 G91 Z0.
G90
G28 G91 X0. Y0.
G90
M30
%
