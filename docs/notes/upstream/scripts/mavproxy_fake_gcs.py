import os
import time

os.environ['MAVLINK20']='1'
from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set before pymavlink loads)

c = mavutil.mavlink_connection('udpin:127.0.0.1:14560', source_system=255, source_component=191)
c.wait_heartbeat(timeout=5)
print('GCS got heartbeat from', c.target_system, c.target_component)
n=0
t0=time.time()
while time.time()-t0 < 3:
    c.mav.heartbeat_send(18, 8, 0, 0, 0)
    c.mav.command_long_send(1, 1, 511, 0, 32, 20000, 0, 0, 0, 0, 0)
    r = c.recv_match(type='LOCAL_POSITION_NED', blocking=True, timeout=0.5)
    if r:
        n+=1
print('GCS LOCAL_POSITION_NED', n)
