"""The names the MicroPython-compatible modules import from `typing` for their type hints."""

Any = object
TYPE_CHECKING = False
