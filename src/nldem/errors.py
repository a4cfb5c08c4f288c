"""The project's own exceptions: every user-facing failure is one of these."""


class NldemError(Exception):
    """Base class: an error with a message meant for the user (no traceback needed)."""


class ConfigError(NldemError, ValueError):
    """A configuration key or value is invalid; the message names the key."""


class PackingError(NldemError, ValueError):
    """A packing request or packing file is invalid; the message names the parameter."""


class InstabilityError(NldemError, RuntimeError):
    """The simulation became unstable (NaN, blow-up, lost particles)."""


class EnergyCreationError(InstabilityError):
    """Kinetic energy grows with no external work entering, from the non-local bond law with
    too little damping: a smaller time step does not help (no automatic retry)."""
