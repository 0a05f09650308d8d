; engraving of a letter L and a circle, Grbl-style program
; written for hydroservo's tests in the form of a Grbl sender's CAM output (semicolon comments)
G21 G90 ; millimetres, absolute
G17 ; XY plane
M3 S12000 ; spindle on
G0 Z3.000
G0 X5.000 Y5.000
G1 Z-0.300 F120 ; plunge
G1 X5.000 Y25.000 F800
G1 X5.000 Y5.000
G1 X17.000 Y5.000
G0 Z3.000
G0 X40.000 Y15.000
G1 Z-0.300 F120
G2 X40.000 Y15.000 I-8.000 J0.000 F800 ; full circle
G0 Z3.000
M5
M2
