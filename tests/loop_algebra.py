"""The servo loops of docs/model.md section 7 written independently of the package, with
python-control's block algebra: the reference the linear analysis is tested against
(tests/model/test_stability.py, tests/studies/test_response.py)."""

import control


def loops_by_block_algebra(m, d):
    """docs/model.md section 7 written with python-control block algebra (independent of ours)."""
    s = control.tf("s")
    J = m.JM + m.JL
    c = m.V / m.B
    Gm = m.dm / (c * J * s**2 + (d.Lm * J + m.alpha * c) * s + m.dm**2 + m.alpha * d.Lm)
    F = d.K3 * (1 + d.T2 * s) / (1 + d.T1 * s) * m.K4 * m.KQ / (m.TV * s + 1)
    Lv = m.K5 * F * Gm
    Lp = d.K1 / (m.Trf * s + 1) * F * Gm / (1 + Lv) * m.KG / s
    return Lv, Lp


def spring_loops_by_block_algebra(m, d):
    """The loops with the shaft spring, written as two inertias joined by the spring and
    damper (KS, alphaB), with python-control block algebra (independent of ours): the
    tachometer reads the motor speed wM, the position is the load's."""
    s = control.tf("s")
    c = m.V / m.B
    Z = m.alphaB + m.KS / s  # shaft: torque per twist rate
    load = Z / (m.JL * s + Z)  # wL / wM
    Y = 1 / (m.JM * s + m.alpha + Z * (1 - load))  # wM / (dm P)
    wm_q = m.dm * Y / (c * s + d.Lm + m.dm**2 * Y)  # wM / q
    F = d.K3 * (1 + d.T2 * s) / (1 + d.T1 * s) * m.K4 * m.KQ / (m.TV * s + 1)
    Lv = m.K5 * F * wm_q
    Lp = d.K1 / (m.Trf * s + 1) * F * wm_q * load / (1 + Lv) * m.KG / s
    return Lv, Lp
