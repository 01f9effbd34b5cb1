"""Exceptions raised by the core: each names what was wrong with the input."""


class QvsNavError(Exception):
    """Base class of every error the qvs_nav core raises on bad input."""


class DegenerateInputError(QvsNavError, ValueError):
    """Input from which the requested quantity cannot be computed (too few, collinear, NaN)."""


class NotEnoughPointsError(DegenerateInputError):
    """Fewer point correspondences than the estimator needs."""

    def __init__(self, what: str, needed: int, got: int):
        super().__init__(f"{what} needs at least {needed} point correspondences, got {got}")
        self.needed = needed
        self.got = got


class DecompositionError(QvsNavError, ValueError):
    """A homography that does not decompose into a physically valid (R, t/d, n)."""


class FaultSpecError(QvsNavError, ValueError):
    """A fault description (`--faults`) that cannot be read; the message names the fault."""


class SceneFileError(QvsNavError, ValueError):
    """An invalid scene file; the message names the file and the field."""

    def __init__(self, path, field: str, problem: str):
        super().__init__(f"{path}: {field}: {problem}")
        self.path = path
        self.field = field
        self.problem = problem


class MemoryFormatError(QvsNavError, ValueError):
    """A visual memory on disk that cannot be used; the message names the file and the problem."""

    def __init__(self, path, problem: str):
        super().__init__(f"{path}: {problem}")
        self.path = path
        self.problem = problem


class LocalizationError(QvsNavError):
    """A view that no memory image matches well enough (qualitative localization failed)."""


class PlanningError(QvsNavError):
    """No image path joins the start and the goal in the memory graph."""
