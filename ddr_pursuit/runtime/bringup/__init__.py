"""Bench bring-up (``ddr-pursuit bringup``): check a robot's drives with the wheels in the air.

:mod:`.checks` the verdicts, the table and the step-response arithmetic (no I/O);
:mod:`.can_rig` the bus and drives opened as ``run`` opens them (or the emulators, with an
injected fault); :mod:`.can_steps` the CAN check sequence; :mod:`.drive_state` what each
drive profile said about itself; :mod:`.observers` who sees the wheels (the emulator, the
operator, nobody); :mod:`.mavlink_steps` the autopilot's check list; :mod:`.ages` how old each
source's samples arrive (the ``age.*`` and ``feedback.interval`` lines, the age a run may tell its law); :mod:`.session` one
bring-up from a robot file, with the stop on every ending.
"""
