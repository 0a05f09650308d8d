( isolation milling with a probed height map, for Mach3 )
( written for hydroservo's tests in the form of pcb2gcode's autoleveller output for Mach3: G31 probes, #2002, M98 subprograms )
G94 ( Inches per minute feed rate. )
G20 ( Units == INCHES. )
G90 ( Absolute coordinates. )
G00 S10000 ( RPM spindle speed. )
(MSG, Attach the probe tool)
M0 ( Temporary machine stop. )
G0 Z0.080 ( Move Z to safe height )
#101 = 0 ( X iterator )
M98 P2 L2 ( probe two points along X )
G0 Z0.080
(MSG, Detach the probe tool)
M0
M3 ( Spindle on clockwise. )
G00 X0.05 Y0.05 ( rapid move to begin. )
G01 F10.0
#101 = 0.05
#102 = 0.05
M98 P1
#101 = 0.35
M98 P1
#102 = 0.25
M98 P1
G00 Z1.0 ( retract )
M5 ( Spindle off. )
M30 ( Program end. )

O1 ( G01 with the Z correction interpolated between the probes )
    #16 = [ #500 + [ #501 - #500 ] * #101 / 0.4 ]
    G01 X#101 Y#102 Z[-0.002 + #16]
M99

O2 ( X probe subroutine )
    G0 Z0.080 ( Move to probe height )
    X[#101 * 0.4] Y0 ( Move to the current probe point )
    G31 Z-0.1 F2.362205 ( Probe it )
    #[#101 + 500] = #2002 ( Save the probe in the correct parameter )
    #101 = [#101 + 1]
M99
