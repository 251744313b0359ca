"""THOR multi-template tracking and the tracker node."""
