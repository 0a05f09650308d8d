"""Compiled kernels of the sampled drive axes (:mod:`~hydroservo.model.kernels.drive`)."""
