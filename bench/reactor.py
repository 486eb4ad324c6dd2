"""The reactor's worst stall: a 20 ms heartbeat (the pose fixes and heartbeats a gateway keeps)
while a heavy job runs, (a) in a worker thread through run_in_thread, as the gateways do it,
(b) inline on the loop, the baseline of what blocking costs, and (c) with no job at all, the
floor the machine gives today.  Figures are the worst stall (longest one callback held the loop)
and the heartbeat's worst lateness; the budget is 50 ms."""

from __future__ import annotations

import time

from bench import results
from host.reactor import NEVER, Reactor

HEARTBEAT_S = 0.02
JOB_S = 0.4  # about a large map rebuild or a plan


def heavy(seconds: float) -> int:
    """CPU-bound pure Python (holds the GIL as a planner does), for about `seconds`."""
    end, n = time.perf_counter() + seconds, 0
    while time.perf_counter() < end:
        for _ in range(1000):
            n += 1
    return n


def run(mode: str) -> tuple[float, float, int]:
    r = Reactor()
    beats: list[float] = []

    def beat(due: float) -> float:
        beats.append(r.monotonic() - due)
        return due + HEARTBEAT_S

    def start(_t: float) -> float:
        if mode == "worker":
            r.run_in_thread(heavy, JOB_S, on_done=lambda _n: r.shutdown("done"))
        elif mode == "inline":
            heavy(JOB_S)
            r.add_timer(lambda _t: r.shutdown("done") or NEVER, r.monotonic() + 0.1)
        else:
            r.add_timer(lambda _t: r.shutdown("done") or NEVER, r.monotonic() + JOB_S)
        return NEVER

    r.add_timer(beat, r.monotonic() + HEARTBEAT_S, name="heartbeat")
    r.add_timer(start, r.monotonic() + 0.05, name="inline job" if mode == "inline" else "start")
    r.run()
    r.close()
    return r.stats.max_stall_s, max(beats), len(beats)


def main() -> None:
    print(f"heartbeat every {HEARTBEAT_S * 1000:.0f} ms; a {JOB_S * 1000:.0f} ms CPU-bound job; "
          "budget 50 ms")  # fmt: skip
    rows = {mode: run(mode) for mode in ("idle", "worker", "inline")}
    idle_late = max(rows["idle"][1], 1e-4)
    for mode, (stall, late, n) in rows.items():
        print(f"  {mode:<7} worst stall {stall * 1000:7.2f} ms   heartbeat worst late "
              f"{late * 1000:7.2f} ms ({late / idle_late:6.1f}x idle)   {n} beats")  # fmt: skip
    for mode, (stall, late, _n) in rows.items():
        base = {"idle_heartbeat_late_ms": idle_late * 1000}
        results.figure(f"reactor.{mode}_stall_ms", stall * 1000, "ms", base)
        results.figure(f"reactor.{mode}_heartbeat_late_ms", late * 1000, "ms", base)
    w, i = rows["worker"], rows["inline"]
    print(f"  the job in a worker holds the loop {i[0] / max(w[0], 1e-6):.0f}x less than inline")
