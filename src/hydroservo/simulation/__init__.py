"""One run: :class:`~hydroservo.simulation.run.Simulation` composes a machine, a design,
a contour and an index, set up once (:mod:`~hydroservo.simulation.prepared`) and run in
one piece (:mod:`~hydroservo.simulation.run`) or, for a long run, chunk by chunk
(:mod:`~hydroservo.simulation.stream`); :func:`~hydroservo.simulation.evaluate.evaluate`
does it in one call. The result objects (:mod:`~hydroservo.simulation.trace`,
:mod:`~hydroservo.simulation.evaluation`), the time-step check
(:mod:`~hydroservo.simulation.timestep`), how a run ended
(:mod:`~hydroservo.simulation.outcome`), the loop margins at a contour's feed
(:mod:`~hydroservo.simulation.margins`), and batches of runs over cores or a Dask cluster
(:mod:`~hydroservo.simulation.batch`)."""
