import os
import time
from collections import Counter

os.environ['MAVLINK20']='1'
from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set before pymavlink loads)

m = mavutil.mavlink_connection('udpout:127.0.0.1:14550', source_system=1, source_component=1)
t0=time.time()
got=[]
while time.time()-t0 < 4:
    m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GROUND_ROVER, mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 15, 4)
    m.mav.local_position_ned_send(int((time.time()-t0)*1000), 1.0, 2.0, 0, 0, 0, 0)
    while True:
        r = m.recv_match(blocking=False)
        if r is None:
            break
        if r.get_type() not in ('BAD_DATA',):
            got.append((r.get_type(), r.get_srcSystem(), r.get_srcComponent(), getattr(r,'command',None), getattr(r,'param1',None)))
    time.sleep(0.1)
print('AP received:', Counter(got))
