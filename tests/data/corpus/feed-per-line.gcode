G21
(written for hydroservo's tests in the form of CAMotics' wave example: a feed on its own line before each move in X and Z)
M3 S10000
M6 T3
G0 Z3
F437.5
G1 Z-0.625
F369.752387
G1 X4 Z-1.302476
F444.947516
G1 X8 Z-0.550525
F378.263338
G1 X12 Z-1.217367
F267.078002
G1 X16 Z-0.803051
F400
G1 Y2
G1 X0 Z-0.625
G0 Z3
M2
