"""MAVLink 2 bridge: an onboard controller driving an ArduPilot Rover (Guided) or PX4 rover.

Import order matters: :mod:`.dialect` sets ``MAVLINK20=1`` before pymavlink loads.
Modules: ``dialect`` (pymavlink import), ``frames`` (NED <-> controller frame),
``setpoint`` (wheel commands -> SET_POSITION_TARGET_LOCAL_NED), ``inputs``
(received messages -> loop inputs), ``heartbeat``, ``telemetry``, ``signing``,
``stats``, ``link`` (URL -> connection), ``bridge`` (the cycle), ``run`` (CLI).
"""
from .dialect import mavlink, mavutil  # noqa: F401  (first: sets MAVLINK20)

# isort: split
from .bridge import MavlinkBridge  # noqa: E402
from .inputs import InputState  # noqa: E402
from .link import MavlinkLink, check_url  # noqa: E402
from .setpoint import SetpointWriter, wheels_to_body  # noqa: E402
from .signing import COMMAND_MSG_IDS, SigningPolicy, load_key  # noqa: E402
from .stats import LinkStats  # noqa: E402

__all__ = ["MavlinkBridge", "InputState", "MavlinkLink", "check_url", "SetpointWriter", "wheels_to_body",
           "COMMAND_MSG_IDS", "SigningPolicy", "load_key", "LinkStats", "mavlink", "mavutil"]
