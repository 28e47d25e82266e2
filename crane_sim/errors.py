"""The one error hierarchy of crane_sim."""


class CraneSimError(Exception):
    """Base of every error crane_sim raises on purpose."""


class ParameterError(CraneSimError, ValueError):
    """A parameter is missing, of the wrong type, or outside its allowed range."""


class ModelError(CraneSimError):
    """The model cannot go on: NaN, a rigid rope that would push, a singularity, a limit."""


class BagError(CraneSimError):
    """A bag cannot be written or read: missing, truncated, corrupt, unknown type."""


class OutputError(CraneSimError):
    """A command or node cannot write where it was told to (its output, a file to write)."""
class ParamsFileWarning(UserWarning):
    """A params file that is valid but likely not what was meant: a section that sets nothing,
    one for no crane_sim node, an unquoted null read as the text 'null'."""
