( two copies of one board outline: the outline is a subprogram called twice )
( written for hydroservo's tests in the form of pcb2gcode's tiled Mach3 output )
G94 ( Inches per minute feed rate. )
G20 ( Units == INCHES. )
G90 ( Absolute coordinates. )
G00 S10000 ( RPM spindle speed. )
G64 P0.00050 ( set maximum deviation from commanded toolpath )
G01 F10.00000 ( Feedrate. )
M3 ( Spindle on clockwise. )
G04 P1.0

G00 X0 Y0
G92 X0 Y0 ( this tile's origin )
M98 P200
G00 Z0.1
G00 X1.5 Y0
G92 X0 Y0 ( the next tile's origin )
M98 P200
G92.1

G00 Z1.000000 ( retract )
M5 ( Spindle off. )
M9 ( Coolant off. )
M30 ( Program end. )

O200 ( Main subroutine )
G00 Z0.08000
G00 X0.10000 Y0.10000
G01 Z-0.06000 F5.00000
G01 F10.00000
G01 X1.10000 Y0.10000
G01 X1.10000 Y0.70000
G03 X0.90000 Y0.90000 I-0.20000 J0.00000
G01 X0.10000 Y0.90000
G01 X0.10000 Y0.10000
G00 Z0.08000
M99
