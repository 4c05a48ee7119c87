"""Bayesian optimisation of the detector's augmentation parameters against landing success."""
