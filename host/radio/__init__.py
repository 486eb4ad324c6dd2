"""The room <-> robot radio link, shared by both gateways.

MicroPython-compatible sans-I/O cores (bytes and `now` in, bytes and events out; no clock, no port;
`now` is seconds on any monotonic clock):

- `endpoint.RadioEndpoint`  one end of the XBee link: signed envelopes (replay/forgery dropped and
                            counted), XBee API frames to the peer's 64-bit address, reliable
                            commands (ACK, retransmission, duplicate suppression), NP size limit.
- `paths.PathSender`        room side: a polyline -> PATH_CHUNKs + PATH_COMMIT, with recovery of
                            missing or corrupted chunks and a bounded number of rounds.
- `path_receiver.PathReceiver`  robot side: collects chunks, checks completeness and CRC-32
                            on commit, hands out only whole paths (re-exported by `paths`).

CPython only: `serial_io.RadioSerial` (pyserial adapter that runs an endpoint on a serial port).
"""
