"""One run: :class:`~hydroservo.simulation.evaluate.Simulation` composes a machine, a design,
a contour and an index; the result objects (Trace, Evaluation), the time-step check, how a
run ended, and batches of runs over cores or a Dask cluster."""
