"""Linear stability analysis with python-control (docs/model.md section 7): the
velocity and position loops of each axis (:mod:`~hydroservo.model.stability.loops`), their
gain and phase margins and the stability requirement
(:mod:`~hydroservo.model.stability.margins`), what each loop does closed
(:mod:`~hydroservo.model.stability.closed_loop`: bandwidth, error constants, resonance
peaks, disk margins), the margins of a machine and design together
(:mod:`~hydroservo.model.stability.result`), and the Bode plot
(:mod:`~hydroservo.model.stability.bode`).

The stability constraint of the optimizers uses the rigid-shaft loops' margins (cheap);
the closed-loop figures are computed on demand by :meth:`MarginsResult.closed_loop`.
"""
