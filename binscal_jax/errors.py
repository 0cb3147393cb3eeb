"""The package's one exception for bad input. Imports nothing, so every layer may raise it."""


class InputError(ValueError):
    """Bad user input: the message is one line, printed as is by the command line."""
