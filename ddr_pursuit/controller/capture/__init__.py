"""Chapter 6: time-optimal capture of an omnidirectional evader by a DDR.

Public API: :class:`CaptureGame` (exact classifier, value, evader heading),
:class:`CaptureDecision`, :class:`CapturePolicyTable` (hot-path lookup table).
Modules: ``primary`` (UP, primary solution, TS, barrier), ``arcs`` (rotation arcs:
TS arcs and US tributaries), ``rotation`` (numeric straight-escape check), ``quadrant1``
(first-quadrant solution), ``symmetry`` (the other quadrants), ``game``, ``table``.
"""
from .game import CaptureDecision, CaptureGame
from .table import CapturePolicyTable

__all__ = ["CaptureGame", "CaptureDecision", "CapturePolicyTable"]
