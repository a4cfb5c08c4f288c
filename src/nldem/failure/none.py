"""The "none" surface: bonds never break (elastic runs). f = -inf; the check is skipped."""
from nldem.failure.surface import (YieldSurface, never_breaks, never_breaks_bound,
                                   register_surface)


def make_none(cfg) -> YieldSurface:
    return YieldSurface("none", (), [], never_breaks, never_breaks_bound, config={},
                        never_breaks=True)


register_surface("none", make_none, _builtin=True)
