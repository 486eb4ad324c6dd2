"""CPython adapter: a BaseSession on a serial port (pyserial), every read and write bounded.

    link = BaseSerial("/dev/ttyUSB0")          # a path or any pyserial URL: an emulator's pty,
                                                # socket://localhost:8101 (MobileSim), spy://...
    while running:
        for ev in link.step():                  # reads for at most read_timeout_s
            ...
        link.session.set_velocity(v_mm_s, w_deg_s)
    link.close()                                # STOP + CLOSE, then the port

A port that disappears (USB unplugged, emulator disconnect) is closed and reopened every
`reopen_s` until it is back; the session meanwhile notices the silence ("lost") and restarts the
handshake by itself.  Only this module touches the clock (`clock`, default time.monotonic).
"""

import time

from host.serial_port import CoreOnPort, ReopeningPort

from .base import BaseSession


class BaseSerial(CoreOnPort):
    def __init__(
        self,
        path,
        session=None,
        baud=9600,
        read_timeout_s=0.02,
        write_timeout_s=0.5,
        reopen_s=0.2,
        clock=time.monotonic,
    ):
        self.path = path
        self.session = session if session is not None else BaseSession(baud=baud)
        io = ReopeningPort(path, baud, read_timeout_s, write_timeout_s, reopen_s, clock)
        super().__init__(self.session, io, clock)

    def close(self):
        """STOP + CLOSE to the robot (if the port is up), then close the port."""
        self.io.write(self.session.close(self.clock()))
        self.io.close()
