"""Figures and spectra of runs, from CSV or bags."""
