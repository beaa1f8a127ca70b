"""User-facing errors: each carries a one-line message naming what is wrong."""


class HydroRigError(Exception):
    """Base of the errors the CLI and node report as one line, without a traceback."""


class ParameterError(HydroRigError, ValueError):
    """A parameter is unknown, malformed or not physical."""


class ScenarioError(HydroRigError, ValueError):
    """A scenario file is missing, malformed or not physical."""


class ModelDivergedError(HydroRigError, FloatingPointError):
    """The integrated state became non-finite; the state before the failing step is kept."""


class BagError(HydroRigError):
    """A bag could not be written, read or recovered."""
