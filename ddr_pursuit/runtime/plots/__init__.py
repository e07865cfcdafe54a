"""Figures of the thesis drawn from the controller's closed forms (matplotlib, Agg)."""
