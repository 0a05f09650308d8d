"""
A short optimization from design A
==================================

The paper's study optimizes design A's five values by hill climbing, under the stability
constraint (gain margin >= 6 dB and phase margin >= 45 deg on both loops of each axis).
Here Nelder-Mead runs with a budget of 60 evaluations: enough to see the index fall.
``hydroservo reproduce`` runs the whole study.
"""

import hydroservo as hs

result = hs.optimize("A", method="nelder-mead", max_evals=60)
print(result)

# %%
# The best design found that meets the margins, against the start:

start = hs.load_design("A")
for name in ("K1", "T1", "T2", "K3", "Lm"):
    print(f"{name:3s} {getattr(start, name):10.5g} -> {getattr(result.design, name):10.5g}")
print(f"index {hs.evaluate(start).index:.4f} -> {result.fun:.4f}")

# %%
# The objective's history: every evaluation, and the best so far.

history = result.plot()

# %%
# The optimum's path error beside the start's.

drawn = hs.evaluate(result.design).plot()
