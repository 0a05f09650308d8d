"""
Evaluate design A and plot its path error
=========================================

One simulation of the paper's servo along the paper's test contour: design A, the
paper-like classical start. The result is an :class:`~hydroservo.Evaluation`: the
performance index and its four terms, the six error peaks of Table 1, and the trace.

Run it by hand with a file name to write the figure too:
``python docs/examples/plot_evaluate_design_a.py docs/images/design-A.png`` draws the
front page's picture.
"""

import sys

import hydroservo as hs

ev = hs.evaluate("A")  # the shipped design A on the paper's machine and contour
print(f"index I = {ev.index:.5f} (terms {ev.terms}), t_f = {ev.t_f:.5f} s")

# %%
# The six peaks of the path error (time in s, error in inches; x 1e3 for mils):

for t, e_p in ev.peaks():
    print(f"t = {t:.4f} s   e_p = {e_p * 1e3:+.4f} mil")

# %%
# The path error against time (the paper's Fig. 9) and the contour with the error
# magnified. ``plot`` draws on a new figure (or on ``ax=``) and returns what it drew.

drawn = ev.plot()
if len(sys.argv) > 1:  # a file name given: write the figure there
    drawn.figure.savefig(sys.argv[1], dpi=90)
