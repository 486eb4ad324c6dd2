"""What a board session tells its application: small event classes (MicroPython-compatible).

They live apart from the session (host/boards/session.py, which makes them) so that a core that
only consumes them, the robot's RobotApp, imports these few classes and not the session's machine.
Told apart with isinstance, never by name strings.
"""

from protocol.wire import messages as M


class BoardEvent:
    """What every board event shares: a repr of its attributes (one function for all of them:
    the robot gateway keeps these classes in a MicroPython heap)."""

    def __repr__(self):
        return "%s(%r)" % (type(self).__name__, self.__dict__)


class StateChanged(BoardEvent):
    """The session moved from `old` to `new` because of `reason`.  On entering READY `hello`
    holds the board's HELLO fields (and `restarted` is True when it was READY before: the board
    reset); on entering REFUSED `error` holds the refusal (SchemaMismatchError or
    WrongBoardError)."""

    def __init__(self, old, new, reason, hello=None, error=None, restarted=False):
        self.old = old
        self.new = new
        self.reason = reason
        self.hello = hello
        self.error = error
        self.restarted = restarted


class NoHello(BoardEvent):
    """No HELLO within hello_timeout_s of the port opening (once per handshake)."""

    def __init__(self, reason):
        self.reason = reason


class Telemetry(BoardEvent):
    """A message from the board: its name, id, decoded fields and the frame."""

    def __init__(self, frame, fields):
        self.frame = frame
        self.msg_id = frame.msg_id
        self.name = M.NAMES[frame.msg_id]
        self.fields = fields


class Fault(Telemetry):
    """A FAULT message: `code_name` (EEPROM, HX711_MISSING ...), `active`, `detail`."""

    def __init__(self, frame, fields):
        Telemetry.__init__(self, frame, fields)
        self.code = fields["code"]
        self.code_name = M.enum_name("FaultCode", self.code) or "fault %d" % self.code
        self.active = bool(fields["active"])
        self.detail = fields["detail"]
