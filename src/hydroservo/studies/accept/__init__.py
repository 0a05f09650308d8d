"""Accept a machine: the ISO 230-4 report of a measured circular test, its pass/fail,
ranked faults and the predicted fix (issue 24)."""
