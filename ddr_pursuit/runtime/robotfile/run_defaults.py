"""What a robot file sets in ``ddr-pursuit run``: the values of its command-line options, and the rest.

``run --config FILE`` takes :func:`cli_values` as the defaults of the options the
command line did not give (a flag on the command line wins over the file), and
:func:`run_fields` for what has no flag (the robot's geometry and game, its wheel
map, the target source, continuous operation).
"""
from __future__ import annotations

from ddr_pursuit.runtime.options import TargetOptions

from .load import RobotFile

__all__ = ["cli_values", "run_fields"]

#: robot-file key -> ``run`` option dest, for keys copied as they are
_SAME = {
    "output.transport": "transport", "output.sil": "sil", "can.bitrate": "bitrate", "can.drive": "drive",
    "can.arm_timeout": "arm_timeout", "mavlink.target_sysid": "target_sysid",
    "mavlink.target_compid": "target_compid", "mavlink.evader_sysid": "evader_sysid",
    "mavlink.heartbeat_timeout": "heartbeat_timeout", "mavlink.pose_timeout": "pose_timeout",
    "mavlink.connect_timeout": "connect_timeout", "ros2.domain_id": "ros2_domain",
    "ros2.target_topic": "ros2_target_topic", "ros2.target_type": "ros2_target_type",
    "ros2.target_qos": "ros2_target_qos", "ros2.odom_topic": "ros2_odom_topic",
    "ros2.base_frame": "ros2_base_frame", "ros2.world_frame": "ros2_world_frame",
    "ros2.cmd_vel_topic": "ros2_cmd_vel_topic", "ros2.cmd_vel_qos": "ros2_cmd_vel_qos",
    "ros2.status_topic": "ros2_status_topic", "ros2.timeout": "ros2_timeout",
    "ros2.connect_timeout": "ros2_connect_timeout", "game.seconds": "seconds", "game.on_capture": "on_capture",
    "target.source": "target", "target.udp_host": "udp_host", "target.udp_port": "udp_port",
    "target.mavlink_url": "target_mavlink",
    "log.level": "log_level", "log.json": "json", "log.record": "record",
}


def cli_values(rf: RobotFile) -> dict:
    """``run`` option dest -> value, as the file sets them."""
    v = rf.values
    out = {dest: v[path] for path, dest in _SAME.items()}
    transport = v["output.transport"]
    if transport == "can" and ("can.bus" in rf.given or not v["output.sil"]):
        out["can"] = v["can.bus"]  # a bench run (sil) without a bus named uses the virtual one
    elif transport == "mavlink":
        out["mavlink"] = v["mavlink.url"]
    if rf.nodes is not None:
        out["nodes"] = f"{rf.nodes[0]},{rf.nodes[1]}"
    if v["mavlink.signing_key_file"]:
        out["signing_key_file"] = v["mavlink.signing_key_file"]
    if v["mavlink.allow_unsigned_inputs"]:
        out["allow_unsigned_inputs"] = True
    if v["mavlink.peer"]:
        out["mavlink_peer"] = v["mavlink.peer"]
    if v["game.rate"] > 0:
        out["rate"] = v["game.rate"]
    if v["log.plot"]:
        out["plot"] = v["log.plot"]
    return out


def run_fields(rf: RobotFile) -> dict:
    """:class:`ddr_pursuit.runtime.options.RunOptions` fields with no command-line option."""
    v = rf.values
    return {
        "scenario": rf.scenario(),
        "wheels": rf.wheel_map,
        "rearm_distance_m": v["game.rearm_distance"],
        "target": TargetOptions(source=v["target.source"], host=v["target.udp_host"], port=v["target.udp_port"],
                                timeout_s=v["target.timeout"], gate_margin=v["target.gate_margin"],
                                gate_slack_m=max(0.1, 3.0 * v["robot.sensing_noise"]),
                                world_frame=v["target.world_frame"], mavlink_url=v["target.mavlink_url"],
                                udp_allow=v["target.udp_allow"], udp_key_file=v["target.udp_key_file"],
                                mavlink_allow=v["target.mavlink_allow"], mavlink_key_file=v["target.mavlink_key_file"],
                                mavlink_sysid=v["target.mavlink_sysid"], origin_lat=v["target.origin_lat"],
                                origin_lon=v["target.origin_lon"], origin_sysid=v["target.origin_sysid"],
                                origin_heading_deg=v["target.origin_heading"]),
    }
