"""Detector tools of the ground station: training, evaluation, the uncertainty ensemble, make-model."""
