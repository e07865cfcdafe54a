"""Domain exceptions. Each subclasses the built-in a caller would catch anyway."""


class DDRPursuitError(Exception):
    """Base class of every error raised on purpose by ddr-pursuit."""


class ParameterError(DDRPursuitError, ValueError):
    """A parameter violates its rule, e.g. ``Ve_max >= Vp_max`` or ``l < b``.

    The message names the field, the offending value and the rule.
    """


class StateError(DDRPursuitError, ValueError):
    """A state is outside the domain a function needs.

    Examples: a capture query with the evader already inside the capture
    circle, a non-finite coordinate, tracking with ``theta - phi = +-pi/2``.
    """


class TableError(DDRPursuitError, ValueError):
    """A saved policy table cannot be used: not a table, corrupt, altered, too large."""


class TableMismatchError(TableError):
    """A saved policy table was built for other parameters (or build options) than requested."""


class LifecycleError(DDRPursuitError, RuntimeError):
    """A controller method was called in the wrong lifecycle state."""
