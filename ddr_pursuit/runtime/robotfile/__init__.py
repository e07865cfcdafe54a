"""The robot description file: one schema (:mod:`.schema`), its loader (:mod:`.load`), its template and docs
(:mod:`.render`), and the run options it sets (:mod:`.run_defaults`)."""
from .load import RobotFile, load, loads
from .schema import SCHEMA, SECTIONS, Key, RobotFileError

__all__ = ["RobotFile", "load", "loads", "SCHEMA", "SECTIONS", "Key", "RobotFileError"]
