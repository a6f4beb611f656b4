"""Figures and experiment reports."""
