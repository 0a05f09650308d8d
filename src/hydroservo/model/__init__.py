"""The servo and its loops: the fixed machine, the adjustable design, the compiled kernel
that integrates both axes, and their linearised loops (margins, Bode, stability).

Imports nothing above :mod:`hydroservo.io`; :mod:`hydroservo.motion` is its sibling."""
