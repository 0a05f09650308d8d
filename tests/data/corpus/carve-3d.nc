(3-D raster finishing: words without spaces, modal moves without a G word, Z with X or Y)
(written for hydroservo's tests in the form of CAMotics' bear and flower_mold examples)
T1M6
G21
G17
G0Z20.000
G0X0.000Y0.000S15000M3
G0X0.001Y0.001Z10.000
G1Z-2.368F600.0
G1X0.161
X9.999
Y0.126
Y0.501
X9.839
X0.001
Y0.626
Y1.001
X0.161Z-2.411
X9.999Z-2.502
Y1.126
Y1.501Z-2.455
X9.839
X0.001Z-2.368
G0Z20.000
M5
M30
