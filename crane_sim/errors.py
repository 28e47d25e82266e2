"""The one error hierarchy of crane_sim."""


class CraneSimError(Exception):
    """Base of every error crane_sim raises on purpose."""


class ParameterError(CraneSimError, ValueError):
    """A parameter is missing, of the wrong type, or outside its allowed range."""


class ModelError(CraneSimError):
    """The model cannot go on: NaN, a rigid rope that would push, a singularity, a limit."""


class TippingError(ModelError):
    """The crane tips: the centre of pressure left the pads' support rectangle (docs/model.md,
    "The crane on its outriggers"). The run stops at that step; the rows up to and including it
    are kept.

    Attributes:
        t_s: the time of the tipping step, s.
        edge: the critical edge, '1-2', '2-3', '3-4' or '4-1'.
        pads: its two pads, e.g. (1, 2).
        outside_m: how far the centre of pressure is past that edge's line, m (> 0).
        trajectory: what the run produced up to and including the tipping step (a
            crane_sim.model.system.Trajectory where the core ran the whole run; None where the
            host keeps its own rows, as a stepping host does).
    """

    def __init__(self, t_s: float, edge: str, pads: tuple[int, int], outside_m: float,
                 trajectory: object = None) -> None:
        self.t_s = t_s
        self.edge = edge
        self.pads = pads
        self.outside_m = outside_m
        self.trajectory = trajectory
        super().__init__(
            f'the crane tips at t = {t_s:.3f} s about edge {edge} (pads {pads[0]} and '
            f'{pads[1]}): the centre of pressure is {outside_m:.4f} m outside the support '
            'rectangle')

    def __reduce__(self) -> tuple[object, ...]:
        return (TippingError, (self.t_s, self.edge, self.pads, self.outside_m, self.trajectory))


class BagError(CraneSimError):
    """A bag cannot be written or read: missing, truncated, corrupt, unknown type."""


class OutputError(CraneSimError):
    """A command or node cannot write where it was told to (its output, a file to write)."""
class ParamsFileWarning(UserWarning):
    """A params file that is valid but likely not what was meant: a section that sets nothing,
    one for no crane_sim node, an unquoted null read as the text 'null'."""
