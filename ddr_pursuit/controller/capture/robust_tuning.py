"""Tuning constants of the robust capture law (:mod:`controller.capture.robust`, whose module doc
numbers the mechanisms the comments below point to): each with why it has its value, measured where
it says so (docs/benchmarks.md). Read as ``robust.NAME`` too (robust.py re-exports every one)."""
#: rough bound on the evader's acceleration [m/s^2] used for the filter's tracking index
_EVADER_ACCEL = 2.0
#: boundary-layer width in units of the prediction's uncertainty [-] (measured, see docs/benchmarks.md)
LAYER = 2.0
#: evader speeds [x Ve] for which region I is tabulated; the seen speed picks the next above
SPEED_LEVELS = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6)
#: radial bins of the region-I half-width tables [-]
HW_BINS = 256
#: time constants of the evader's seen speed [s], rising and falling (a faster evader
#: than assumed must be believed at once: next to the circle a capture takes under a second)
SPEED_RISE = 0.05
SPEED_TC = 0.3
#: the braking curve's angular acceleration is ``accel_max r / (BRAKE b)`` [rad/s^2] (both wheels
#: counter-accelerating: BRAKE = 1; measured better than 2 or 4, docs/benchmarks.md)
BRAKE = 1.0
#: the sampled loop's gain limit ``SAMPLED_K / dt`` [1/s]: 1 is dead-beat; 0.3 keeps the heading
#: loop damped with up to three periods of delay nobody told the policy about (measured: 1 lost
#: every run with a pose one period old; 0.5 cost +5 % with odometry; 0.2 cost +2.6 % ideal)
SAMPLED_K = 0.3
LAG_K = 2.0
#: straight-on wedge below y_c [periods of full-rate rotation]
APEX_PERIODS = 1.0
#: ... and up to this fraction above y_c [-] (also where the axis zone switches from the US layer to
#: the apex wedge): the evader flipping sides at the US's end (the dispersal line) held a singular
#: arc tried here 1-2 mm above y_c for ever (B, Ve/Vp = 0.9)
APEX_MARGIN = 0.01
#: above this Ve/Vp [-] the ideal robot plays the exact law everywhere (see ``_exact_everywhere``)
EXACT_EVERYWHERE_RATIO = 0.5
#: half-width of the axis zone below y_c [rad] (region I's apex; module doc, 4)
APEX_ZONE = 0.2
#: ... where the exact law's in-place rotation there (one period each time an evader running across the
#: heading line leaves the forward wedge: a wheel reversed and back) is left to the continuous law aimed at
#: the evader, on an arc (measured, B told nothing, juke evader: 2.48 -> 1.16 reversals/s ideal, 2.13 ->
#: 1.17 with 50 ms, mean 0.701 -> 0.699 / 0.782 -> 0.756 x the value); not where the exact law plays
#: everywhere (the ideal robot above Ve/Vp 0.5: +0.1 % of the value there, B0.7)
APEX_ARC = True
#: gain of the pursuit near the axis for a real robot ``ZONE_K / dt`` [1/s], not the lag's limit; the
#: braking curve stays (without it: +6 % at b = 0.25, Ve/Vp = 0.8, 4 rad/s^2; -11 % at 0.9) (measured, 6 starts: 0.3 / 0.4 / 0.5 / 1.0 -> b = 0.25 at Ve/Vp = 0.9 with a
#: 50 ms lag 1.35 / 1.24 / 1.21 / lost, at 0.8 1.14 / 1.15 / 1.17 / 2 of 6; pure pursuit 1.24 / 1.15)
ZONE_K = 0.4
#: in the axis zone, where the US barely closes at y_c (below FF_CLOSING Vp [-] for the declared Ve), FF_SHARE [-] of
#: the turn rate that holds the evader's bearing is fed forward (``_bearing_ff``) and the evader is held FF_BIAS [rad]
#: off the axis on the side it keeps (``_biased``). Without it the law's steady offset (the turn rate it needs over its
#: gain) held the evader 1.7 deg off the axis at 1.1 l, outside region I's apex, for ever (B at Ve/Vp = 0.9, told
#: 50 ms + 4 rad/s^2: 0 of 11 captured); with the whole rate and no bias the evader crossed the axis at each correction
#: and its heading on the US flipped with it (none captured). Measured at B0.9, 11 starts, told / told nothing:
#: 50 ms + 4 rad/s^2 0 / 9 -> 11 / 11 (1.38 / 1.44 x the value); 50 ms lag 1.24 / 1.34 -> 1.22 / 1.31; share 0.8-0.9 with
#: a bias of 0.009-0.012 all capture both rows; a share of 1 or a bias of 0.006-0.007 lose the lag row. At B0.8 and A0.7
#: (closing 0.14-0.15 Vp) a share of 0.4 without bias cost 1-3 %: off there
FF_SHARE = 0.85
FF_CLOSING = 0.1
FF_BIAS = 0.01
#: ... where the US's closing speed at y_c, ``Vp - Ve sqrt(1 + b^2 / y_c^2)``, is below this share of Vp [-]
ZONE_CLOSING = 0.2
#: longest sub-step of the wheel model [s]
MODEL_SUBSTEP = 0.002
#: a prediction window's edge within this of a period's [s] is that period's (the running sums' rounding)
WINDOW_TOL = 1e-9
#: what the law assumes for a key the robot file leaves out: an acceleration bound [rad/s^2] that keeps
#: braking in time on a 4 rad/s^2 drive (it costs +0.3 % (A) and +3 % (B) in the ideal model, measured,
#: docs/benchmarks.md); no delay, lag or noise (measured instead; the progress monitor carries the rest)
UNDECLARED = {"delay": 0.0, "accel_max": 6.0, "tau": 0.0, "noise": 0.0}
#: the evader position noise is measured from the filter's residuals [m] (time constant NOISE_TC [s],
#: applied every NOISE_EVERY [s] once NOISE_MIN_N samples are in): the declaration is only its start
NOISE_TC = 1.0
NOISE_EVERY = 0.1
NOISE_MIN_N = 6
NOISE_JUMP = 0.1
#: an undeclared robot is played as ideal (the exact law near the axis) until it shows it is not: a
#: stall, a measured noise above NOISE_IDEAL [m], or more than REV_LATCH wheel reversals within about
#: REV_TC [s] (a leaky count; the ideal robot makes 0.2 per second, an unknown 30 ms delay 3; 5 let the
#: exact law chatter 0.5 s on an undeclared 50 ms: B, lookahead evader, 2.05 reversals/s against 1.34)
NOISE_IDEAL = 0.003
REV_LATCH = 2.5
REV_TC = 1.0
#: progress monitor (module doc, 5): over each window of MON_WINDOW [s] the predicted time to capture
#: must fall by MON_PROGRESS of the window [-] (optimal play: by all of it), else the pursuit takes over
MON_WINDOW = 1.0
MON_PROGRESS = 0.5
#: the observation's age is measured (module doc, 6): the observed heading's increments against the
#: model's, on a grid of about DELAY_ID_GRID [s], for ages up to DELAY_ID_MAX [s], each squared
#: mismatch averaged over DELAY_ID_TC [s]; the best age is believed once it beats the mean mismatch by
#: DELAY_ID_CONTRAST [-] while the robot turns (mean square increment above DELAY_ID_POWER [rad^2])
DELAY_ID_GRID = 0.01
DELAY_ID_MAX = 0.15
DELAY_ID_TC = 0.5
DELAY_ID_CONTRAST = 0.5
DELAY_ID_POWER = 1e-7
#: ... and once DELAY_ID_MIN_S [s] of samples follow the history's DELAY_ID_MAX (measured, b = 0.25 with an
#: undeclared 50 ms and 4 rad/s^2 at Ve/Vp 0.6/0.7/0.8: 0.3 s believed the age at 0.49 s, 1.62 / 1.62 / 1.61 x
#: the value; 0.05 s at 0.2-0.3 s, 1.45 / 1.46 / 1.47; the first 0.3 s at a zero age overshot the axis. 0 was
#: 1.40 but lowered a declared 4x-too-loose bound twice, below what the robot showed)
DELAY_ID_MIN_S = 0.05
DELAY_ID_EVERY = 3
#: the first turn from rest (module doc, 6): once the wheel model turned START_TURN [rad], an observed turn
#: below START_SHARE [-] of it says the robot is not the ideal one (an unseen age or a slower drive: 50 ms
#: shows none of the model's first 0.05 rad; one period of pose latency shows about half). Measured, b = 0.25,
#: undeclared 50 ms + 4 rad/s^2 at Ve/Vp 0.6/0.7/0.8: 1.45 / 1.46 / 1.47 -> 1.34 / 1.38 / 1.40 x the value
#: (the exact law's full-rate rotation ran 0.2 s on the late heading and overshot the axis); ideal rows unchanged
START_TURN = 0.05
START_SHARE = 0.25
#: ... and until an age is measured, an undeclared one is START_AGE [s] from then on, not 0 (a heading that
#: showed under a quarter of the turn is at least half the turn's 0.07 s late; 0.08 s is what 50 ms reads
#: against the default 6 rad/s^2 model on a 4 rad/s^2 drive, 0.07-0.10 s). Measured on the row above:
#: 0 / 0.03 / 0.05 / 0.08 s -> 1.34 / 1.30 / 1.30 / 1.30 at 0.6, 1.38 / 1.35 / 1.34 / 1.32 at 0.7,
#: 1.40 / 1.37 / 1.35 / 1.33 at 0.8; at 0.9 8 / 8 / 8 / 9 of 11 captured
START_AGE = 0.08
#: ... and already once the model turned START_DEAD [rad] (3 periods of a start on the default bound at b = 0.25 m, 6 at 1 m),
#: a heading that shows under START_DEAD_SHARE [-] of it is as late: a dead time no ideal robot has. (Ideal wheels
#: beat the default model, so the share test passed 50 ms nobody declared and the exact law overshot the axis
#: three times before the reversals showed it: measured, B told nothing, minimax evader, 50 ms: 0.925 -> 0.886 x
#: the value. Measured, best-response, 11 starts: it says so on 7 of 11 B runs with 50 ms, 4 of 11 B runs on a
#: 4 rad/s^2 drive (no ideal robot either: 0.977 -> 0.974 x the tuned pure pursuit, capture-optimal), 1 of 11 A
#: runs with 30 ms; on none with the ideal robot, 20 ms, a 50 ms lag or 5 cm of noise)
START_DEAD = 0.01
START_DEAD_SHARE = 0.1
#: ... and the first move from rest likewise, once the wheel model travelled START_MOVE [m] (a start straight on turns
#: too little to judge by the turn: :meth:`RobustCapturePolicy._start_move`)
START_MOVE = 0.01
#: the wheel response compared with the model's (module doc, 6): over RESP_WINDOW [s] the largest turn-rate
#: change per grid step the observed heading shows against the model's; where the model's reached RESP_MIN
#: of its bound and the robot's stays below RESP_SLOW of the model's, a declared acceleration bound is
#: lowered to what was seen (at most 4x); where the robot's beats the model's by RESP_FAST and the model
#: is lag-limited, a declared lag is shortened in the ratio of the two (at most 4x)
RESP_WINDOW = 0.2
RESP_MIN = 0.5
RESP_SLOW = 0.75
RESP_FAST = 1.5
#: ... and the first window ends once the robot visibly turned for RESP_FIRST [s] (:meth:`RobustCapturePolicy._first_window`)
RESP_FIRST = 0.05
#: the first turn-rate sample after rest spans 1.5 steps of a ramp: its change counts 2/3 of its rate (1 - FIRST_REST)
FIRST_REST = 1.0 / 3.0
#: ... and an undeclared robot is not the ideal one when the model's change reached RESP_IDEAL of the default's
RESP_IDEAL = 0.9
#: an undeclared bound the robot beats by half brakes as seen (module doc, 6) only while every observed heading
#: increment was the commanded one within PROMPT_TOL [-] of the full turn rate over the step (ideal wheels, no
#: age: measured, told nothing, B on ideal wheels 1.031 (max 1.116) -> 1.003 (max 1.029) of the value, A 1.002 ->
#: 0.999; raised on any robot that beat it, an unseen 50 ms went from 0.975 to 0.999 of the tuned pure pursuit, B)
PROMPT_TOL = 0.05
#: ... up to PROMPT_MAX [-] times the assumed bound's braking (measured, B told nothing, ideal robot: uncapped
#: (about 17x) / 4x / 3x / 2x -> 1.003 / 1.003 / 1.004 / 1.008 of the value, juke evader 1.83 / 1.58 / 1.47 /
#: 1.49 reversals/s, 1.16 with the default's braking)
PROMPT_MAX = 4.0
#: a first command from rest that the assumed bound's braking held under the full rate, at least FIRST_ANSWER [-] of it,
#: and that the next pose shows followed within PROMPT_TOL (``_first_answer``, a sample before the prompt judgement) is
#: the ideal robot's: no braking until that first turn is over (measured, B told nothing, ideal, capture-optimal, from
#: (-0.8, -0.9) l: three ticks braked by the default bound cost 2 %, 1.029 x the value, against 1.009 told)
FIRST_ANSWER = 0.5
#: ... and in that first turn, once the noise is measured under NOISE_IDEAL, the sampled loop's gain is PROMPT_K / dt [1/s],
#: not SAMPLED_K / dt: no age to damp (measured there, 0.3 / 0.5 / 1.0: 1.015 / 1.009 / 1.007 x the value; 1.0 cost the
#: juke evader +4.6 % at that start, 0.5 +2.1 %; B juke cell unchanged at 0.5)
PROMPT_K = 0.5
#: the monitor runs up to this Ve/Vp [-] (beyond it a pure pursuit loses where the law wins)
MON_MAX_RATIO = 0.8
#: ... over MON_NEAR_WINDOWS windows [-] within MON_NEAR l [-] of the robot
MON_NEAR = 1.15
MON_NEAR_WINDOWS = 3.0
#: the pursuit holds at least FALLBACK_HOLD [s], doubled at each hand-over that follows a return
#: within FALLBACK_FORGET [s] (up to FALLBACK_HOLD_MAX [s]): the hysteresis between the two laws
FALLBACK_HOLD = 1.0
FALLBACK_HOLD_MAX = 8.0
FALLBACK_FORGET = 4.0
#: heading gain of the reversing pursuit [1/s] (told nothing, it is the law that always closes in)
PP_GAIN = 5.0
#: on the US an evader seen faster than the assumed Ve is aimed at the middle of the US layer, not at its edge: one
#: that plays another game drifts off the axis there, and the law's steady turn after it cost speed
FASTER_ON_US = True
#: ... at this share of the layer's half-width (0: on the axis cost the best-response evader +0.2 %, inside
#: the layer it runs straight; measured A at +20 %: 0 -> 0.992, 0.5 -> 0.997 x the tuned pure pursuit)
FASTER_US_SHARE = 0.5
#: the pursuit changes ends (front / back) only past a right angle by this much [rad]: no chatter at 90 deg
PP_END_HYST = 0.35
