"""Exception hierarchy of uvms.

Every error says what went wrong and what to do about it: a bad configuration names the field path and what
is allowed, a singular hierarchy names the time, the level and its smallest singular value.
"""

from __future__ import annotations


class UVMSError(Exception):
    """Base class of every error raised by uvms."""


class ConfigError(UVMSError, ValueError):
    """A vehicle file, scenario file or option is invalid.

    ``field`` is the dotted path of the offending field (``"link[2].mass_kg"``), ``allowed`` says what would be
    accepted.
    """

    def __init__(self, field: str, problem: str, allowed: str | None = None):
        self.field = field
        self.problem = problem
        self.allowed = allowed
        message = f"{field}: {problem}"
        if allowed:
            message += f" (allowed: {allowed})"
        super().__init__(message)


class SingularityError(UVMSError):
    """A level of the task hierarchy is (nearly) singular: its smallest singular value fell below the bound."""

    def __init__(self, level: int, level_name: str, sigma_min: float, bound: float, t: float | None = None,
                 note: str = ""):
        self.level = level
        self.level_name = level_name
        self.sigma_min = sigma_min
        self.bound = bound
        self.t = t
        self.note = note
        when = f"t = {t:.4f} s: " if t is not None else ""
        super().__init__(
            f"{when}hierarchy level {level} ('{level_name}') is singular: smallest singular value "
            f"{sigma_min:.3e} < bound {bound:.3e}. The task is at a kinematic singularity or conflicts with a "
            f"higher level (algorithmic singularity); change the task set or lower the bound." + (f" {note}" if note else "")
        )

    def with_note(self, note: str) -> SingularityError:
        """The same error with ``note`` appended to its message (where it happened, what was not done)."""
        return SingularityError(self.level, self.level_name, self.sigma_min, self.bound, self.t,
                                f"{self.note} {note}".strip())


class DivergenceError(UVMSError):
    """The simulation state became non-finite or left the physically plausible range."""


class VisibilityError(UVMSError):
    """A marker is behind the camera or outside the image."""

    def __init__(self, message: str, t: float | None = None, marker: int | None = None):
        self.t = t
        self.marker = marker
        super().__init__(message)


class LogStorageError(UVMSError):
    """The run log could not be stored: its file on disk (beyond the rows held in memory) could not be written,
    e.g. because the disk is full. The rows logged so far are kept; the run ends as failed."""


class RunFolderError(UVMSError):
    """A run's results could not be written into its folder (a full disk, a quota, an I/O error), not even the
    summary that would say so."""


class PluginError(UVMSError):
    """A part of the user's (a controller or a sensor given as ``module:Class``) raised, or returned what the loop
    cannot use (NaN, inf, the wrong shape, the wrong type). The message names the part and what it did."""
