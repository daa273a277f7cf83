"""The error of a configuration the stack refuses, apart from every other failure.

A ConfigError (a scenario or campaign file, the bus configuration, a signing key, an operating
point or checkpoint file, a trim the aircraft cannot reach, a setting a design condition of the
proofs refuses) makes a command exit 2 with its message. Anything else raised is an internal
failure: exit 1, with the traceback in the log. It is a ValueError, so a caller that validates
with ValueError keeps working."""


class ConfigError(ValueError):
    """A configuration the stack refuses; the message names the file or field and the problem."""
