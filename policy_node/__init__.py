"""Learned policies: training environments, observation spec, training and the policy node."""
