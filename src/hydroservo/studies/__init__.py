"""Many runs toward an answer: optimization, anticipation (command shaping), identification,
calibration, the circular test, Monte Carlo, sensitivity, robust design, the comparison of
compensations, responses, and the paper's study (``reproduce``)."""
