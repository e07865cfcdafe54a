"""CAN bridge: bus factory, motor-driver profiles behind :class:`WheelDrive`, odometry, supervision.

Submodules: ``bus`` (open_bus, CanBus), ``stats`` (BusStats, frame bits),
``drive`` (WheelDrive, registry), ``odrive`` / ``odrive_protocol`` /
``odrive_dbc`` (ODrive CAN Simple), ``cia402`` (CANopen CiA 402),
``odometry``, ``supervisor`` (halts on faults).
"""
