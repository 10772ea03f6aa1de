"""The root of the errors this project raises on purpose.

Every package derives its own small hierarchy from :class:`HilLandingError` (and from the
matching builtin where one fits, e.g. ``TimeoutError``), so the CLI can turn any of them into a
one-line message without catching programming errors.
"""


class HilLandingError(Exception):
    """Base class of every deliberate error in hil-landing."""
