"""Glue between the control loop and real hardware: CAN motor drivers and MAVLink autopilots."""
