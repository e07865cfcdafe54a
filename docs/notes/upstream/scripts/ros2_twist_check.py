from dataclasses import dataclass

import cyclonedds
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64
from rosbags.typesys import Stores, get_typestore


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64

@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    linear: Vector3
    angular: Vector3

t = Twist(Vector3(0.5, 0.0, 0.0), Vector3(0.0, 0.0, -0.25))
b1 = t.serialize()

ts = get_typestore(Stores.ROS2_HUMBLE)
T = ts.types['geometry_msgs/msg/Twist']
V = ts.types['geometry_msgs/msg/Vector3']
m = T(linear=V(x=0.5,y=0.0,z=0.0), angular=V(x=0.0,y=0.0,z=-0.25))
b2 = ts.serialize_cdr(m, 'geometry_msgs/msg/Twist')
print('cyclonedds', cyclonedds.__version__ if hasattr(cyclonedds,'__version__') else '?', len(b1), b1.hex())
print('rosbags   ', len(b2), bytes(b2).hex())
print('equal', bytes(b1)==bytes(b2))
print('roundtrip cdds<-rosbags', Twist.deserialize(bytes(b2)))
print('roundtrip rosbags<-cdds', ts.deserialize_cdr(bytes(b1), 'geometry_msgs/msg/Twist'))
print('big endian rosbags', bytes(ts.serialize_cdr(m, 'geometry_msgs/msg/Twist', little_endian=False)).hex())
