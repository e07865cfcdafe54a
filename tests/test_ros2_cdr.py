"""The CDR bytes of every ROS 2 message we put on (or take from) the wire equal an independent ROS 2 serializer's.

The oracle is ``rosbags`` (its own CDR serializer and the ROS 2 Humble/Jazzy
message definitions it ships), driven by ITS field definitions: a field of
ours with the wrong name, order or IDL type makes the bytes differ.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from needs import need

need("cyclonedds")
rosbags_typesys = need("rosbags.typesys")

from ddr_pursuit.bridge.ros2 import types as T  # noqa: E402

#: every type the runtime sends or receives, with the ROS 2 distributions it must match
WIRE_TYPES = (T.Twist, T.TwistStamped, T.PointStamped, T.PoseStamped, T.Odometry, T.DiagnosticArray)
STORES = {"humble": rosbags_typesys.Stores.ROS2_HUMBLE, "jazzy": rosbags_typesys.Stores.ROS2_JAZZY}


@pytest.fixture(scope="module", params=sorted(STORES))
def store(request):
    return rosbags_typesys.get_typestore(STORES[request.param])


def to_rosbags(ts, value, typename: str):
    """``value`` (our IDL struct) as rosbags' message of ``typename``, field by field from rosbags' definitions."""
    _consts, fields = ts.fielddefs[typename]
    kw = {}
    for name, (node, arg) in fields:
        v = getattr(value, name)  # AttributeError: we lack a field ROS 2 has
        kind = node.name
        if kind == "NAME":
            kw[name] = to_rosbags(ts, v, arg)
        elif kind == "SEQUENCE" and arg[0][0].name == "NAME":
            kw[name] = [to_rosbags(ts, x, arg[0][1]) for x in v]
        elif kind in ("ARRAY", "SEQUENCE"):
            kw[name] = np.array(v, dtype=np.float64)
        else:
            kw[name] = v
    return ts.types[typename](**kw)


def field_names(cls) -> list[str]:
    return list(cls.__dataclass_fields__)


# -- strategies ------------------------------------------------------------------------
f64 = st.floats(allow_nan=True, allow_infinity=True, width=64)
text = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=24)
times = st.builds(T.Time, st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))
headers = st.builds(T.Header, times, text)
points = st.builds(T.Point, f64, f64, f64)
vectors = st.builds(T.Vector3, f64, f64, f64)
quats = st.builds(T.Quaternion, f64, f64, f64, f64)
poses = st.builds(T.Pose, points, quats)
twists = st.builds(T.Twist, vectors, vectors)
cov = st.lists(f64, min_size=36, max_size=36)
STRATEGIES = {
    T.Twist: twists,
    T.TwistStamped: st.builds(T.TwistStamped, headers, twists),
    T.PointStamped: st.builds(T.PointStamped, headers, points),
    T.PoseStamped: st.builds(T.PoseStamped, headers, poses),
    T.Odometry: st.builds(T.Odometry, headers, text, st.builds(T.PoseWithCovariance, poses, cov),
                          st.builds(T.TwistWithCovariance, twists, cov)),
    T.DiagnosticArray: st.builds(T.DiagnosticArray, headers, st.lists(st.builds(
        # ROS ``byte`` is an octet (IDL, ours) but rosbags packs it as int8: their common range is 0..127
        T.DiagnosticStatus, st.integers(0, 127), text, text, text,
        st.lists(st.builds(T.KeyValue, text, text), max_size=4)), max_size=3)),
}


# -- names -----------------------------------------------------------------------------
@pytest.mark.parametrize("cls", WIRE_TYPES, ids=lambda c: c.__name__)
def test_the_dds_type_name_is_ros2s(cls):
    pkg, _, name = T.ros_name(cls).split("/")
    assert cls.__idl_typename__ == f"{pkg}::msg::dds_::{name}_"


def test_every_struct_has_rosbags_fields_in_rosbags_order(store):
    for cls in T.ROS_NAMES:
        assert field_names(cls) == [n for n, _ in store.fielddefs[T.ros_name(cls)][1]], cls.__name__


# -- bytes -----------------------------------------------------------------------------
def test_a_twist_is_the_known_52_bytes_with_the_cdr_le_header(store):
    raw = T.Twist(T.Vector3(0.5, 0.0, 0.0), T.Vector3(0.0, 0.0, -0.25)).serialize()
    assert raw[:4] == b"\x00\x01\x00\x00" and len(raw) == 52
    assert raw == bytes(store.serialize_cdr(to_rosbags(store, T.Twist(T.Vector3(0.5, 0, 0), T.Vector3(0, 0, -0.25)),
                                                       "geometry_msgs/msg/Twist"), "geometry_msgs/msg/Twist"))


@pytest.mark.parametrize("cls", WIRE_TYPES, ids=lambda c: c.__name__)
def test_default_messages_serialize_alike(store, cls):
    name = T.ros_name(cls)
    assert cls().serialize() == bytes(store.serialize_cdr(to_rosbags(store, cls(), name), name))


@pytest.mark.parametrize("cls", WIRE_TYPES, ids=lambda c: c.__name__)
def test_any_message_serializes_to_rosbags_bytes_and_back(store, cls):
    name = T.ros_name(cls)

    @settings(max_examples=60, deadline=None)
    @given(STRATEGIES[cls])
    def check(msg):
        ours = msg.serialize()
        theirs = bytes(store.serialize_cdr(to_rosbags(store, msg, name), name))
        assert ours == theirs
        back = cls.deserialize(theirs)  # what we read from a ROS 2 publisher
        assert back.serialize() == ours
    check()


def test_the_runtimes_own_messages_match_rosbags(store):
    """The Twist and status the runtime builds (not hand-made ones) are ROS 2 bytes."""
    from ddr_pursuit.bridge.ros2.cmd_vel import wheels_to_twist
    v, w = wheels_to_twist(2.0, 3.0, 0.1, 0.25)
    tw = T.Twist(T.Vector3(v, 0.0, 0.0), T.Vector3(0.0, 0.0, w))
    got = store.deserialize_cdr(tw.serialize(), "geometry_msgs/msg/Twist")
    assert got.linear.x == pytest.approx(0.25) and got.angular.z == pytest.approx(0.2)
    assert math.isfinite(got.angular.z)
