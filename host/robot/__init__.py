"""The robot gateway's MicroPython-compatible core, and its CPython adapters.

Sans-I/O cores (no I/O, no clock: every method takes `now`, seconds on any monotonic clock; they
run unchanged on CPython and the `micropython` unix port; no numpy, dataclasses, enum, typing):

- `base.BaseSession`   the P2OS client session for the Pioneer P3-AT: handshake, keep-alive,
                       velocity commands, SIP -> unwrapped odometry, silent-robot detection.
- `odometry.PoseFusion` world pose = base odometry composed with a correction that delayed,
                       confidence-weighted pose fixes from the ceiling camera pull into place.
- `follower.PathFollower` pure pursuit on a polyline for the differential-drive base, with speed
                       and acceleration limits, a final turn and the "any doubt -> stop" rules.

- `safety.SafetySupervisor` when the base may move and when it must be told STOP (radio
                       silence, stale pose fix, STOP, shutdown, before every (re)connect), and
  `safety.SpeedGovernor` the speed limit near the person (0.3 m/s within 1 m).
- `app.RobotApp`       the robot gateway's logic: radio, odometry and board events in; velocity
                       commands, radio messages and log events out (both main loops run it).
- `mpy_main`           the robot gateway's main loop under MicroPython: the same RobotApp, base,
                       radio and board sessions on one select.poll loop (`mpy_gateway`), with its
                       state directory and logs (`mpy_state`); robot.json via the settings reader.
- `mpy_port.SerialPort` a raw serial device (termios + select.poll), reopened with backoff: the
                       MicroPython stand-in for pyserial (also runs on CPython).
- `options`            the robot's options (names, kinds, ranges, defaults) in one table: the
                       settings reader reads robot.toml / robot.json by it, RobotApp's defaults.

CPython only: `serial_io.BaseSerial` (pyserial adapter around BaseSession); `json_config`
(robot.toml -> robot.json for mpy_main); `gateway.RobotGateway`
(`nightstand robot run`: RobotApp on the reactor with the board, base and radio); `mpy_build`
(compiles the MicroPython side to .mpy bytecode in build/mpy, which is what fits a 256 KB heap).
"""
