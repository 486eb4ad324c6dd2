"""`nightstand room replay FILE.mcap`: the room gateway's decisions made again from a recording,
and where they differ from what was recorded: "why did it go at 3 am" as a command.

A fresh RoomCore (host/room/gateway.py make_core, from the recorded settings, or --config's) is
fed the recorded inputs (/core) in the loop's order with their recorded `now`; a fresh
BedTracker (the recorded pose model and lying baseline, or --bed-model's) is fed the recorded bed
samples (/bed/loads), and its events go to the core where the gateway's did, so a changed model
changes the decisions; a plan the core asks for is planned again (make_planner) on the map the
core holds, when the recording's plan came back.  At every drain the recording holds
the replayed core is drained and the two compared, item by item, losslessly
(host/room/boundary.py).  The planner's running time is the only thing taken as recorded.

Exit status 0: every output the same; 1: a difference (the first, with its time and both sides,
then how many); 2: the recording cannot be read.  A recording cut short (the gateway was killed)
is replayed up to its last whole chunk, and the report says so.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from host.room import boundary
from host.room.record import FORMAT, META


class ReplayError(ValueError):
    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class Recording:
    path: str
    meta: dict[str, str]
    topics: dict[int, str]  # channel id -> topic
    messages: list[tuple[str, int, int, bytes]]  # topic, sequence, log_time_ns, data
    complete: bool  # False: cut short (no footer): read up to its last whole chunk
    problem: str = ""

    def decoded(self, *topics: str) -> list[tuple[str, int, dict]]:
        """(topic, log_time_ns, message) of those topics, in the order they were written."""
        want = set(topics)
        return [(t, lt, json.loads(d)) for t, _, lt, d in self.messages if t in want]


def read(path: str) -> Recording:
    """Every message of an MCAP file, a complete one or one cut short by a kill."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Footer, Message, Metadata
    from mcap.stream_reader import StreamReader

    meta: dict[str, str] = {}
    topics: dict[int, str] = {}
    messages: list[tuple[str, int, int, bytes]] = []
    complete, problem = False, ""
    try:
        f = open(path, "rb")  # noqa: SIM115 (closed below)
    except OSError as e:
        raise ReplayError(f"{path}: cannot read it ({e.strerror})") from None
    with f:
        try:
            for r in StreamReader(f).records:
                if isinstance(r, Message):
                    messages.append((topics.get(r.channel_id, "?"), r.sequence, r.log_time,
                                     r.data))  # fmt: skip
                elif isinstance(r, Channel):
                    topics[r.id] = r.topic
                elif isinstance(r, Metadata) and r.name == META:
                    meta = dict(r.metadata)
                elif isinstance(r, Footer):
                    complete = True
        except EndOfFile:
            problem = "it ends in the middle of a record (the gateway was killed?)"
        except McapError as e:
            if not messages:
                raise ReplayError(f"{path}: not an MCAP recording ({e})") from None
            problem = f"damaged after {len(messages)} messages ({e})"
    if not meta:
        raise ReplayError(f"{path}: not a room gateway recording (no {META} metadata): record "
                          "one with `nightstand room run --record FILE.mcap`")  # fmt: skip
    if meta.get("format") != str(FORMAT):
        raise ReplayError(f"{path}: recording format {meta.get('format')}, this build reads "
                          f"{FORMAT}")  # fmt: skip
    return Recording(path, meta, topics, messages, complete, problem)


def recorded_settings(d: dict) -> Any:
    """The recorded settings (Settings.as_dict()) as the attribute tree make_core reads."""
    from host.gateway.settings import Settings

    s = Settings()
    for k, v in d.items():
        setattr(s, k, recorded_settings(v) if isinstance(v, dict) else v)
    return s


@dataclass
class Difference:
    seq: int
    now: float
    what: str  # "outputs", "plan", "after the end"
    recorded: list
    replayed: list


@dataclass
class Report:
    inputs: int = 0
    bed_samples: int = 0
    bed_events: int = 0
    drains: int = 0
    plans: int = 0
    differences: list[Difference] = field(default_factory=list)


class Replay:
    def __init__(self, settings: Any, model: Any, baseline: Any, restored: dict | None,
                 fs: float) -> None:  # fmt: skip
        from host.pose.tracker import BedTracker
        from host.room.gateway import make_core, make_planner

        self.core = make_core(settings, restored)
        self.tracker = BedTracker(model, fs, baseline)
        self.planner = make_planner(settings)
        self.asked: deque = deque()  # the plans the replayed core asked for, not yet answered
        self.report = Report()

    def run(self, rec: Recording) -> Report:
        rep = self.report
        dec = boundary.Decoder()  # in the recording's order: an array may be "the same as #n"
        steps = [(m["seq"], "bed", m) for _, _, m in rec.decoded("/bed/loads")]
        steps += [(c["seq"], "core", c) for _, _, m in rec.decoded("/core") for c in m["calls"]]
        for _, kind, m in sorted(steps, key=lambda s: s[0]):
            now = m["now"]
            if kind == "bed":
                rep.bed_samples += 1
                for ev in self.tracker.feed(m["t"], np.asarray(m["kg"], float)):
                    rep.bed_events += 1
                    self.core.bed_event(ev, now)
            elif m["call"] != "drain":
                rep.inputs += 1
                self._input(m["seq"], m["call"], dec.decode(m["args"]), now)
            else:
                rep.drains += 1
                recorded = [boundary.encode(o) for o in dec.decode(m["args"])]
                replayed = [boundary.encode(o) for o in self._drain()]
                if replayed != recorded:
                    rep.differences.append(Difference(m["seq"], now, "outputs", recorded,
                                                      replayed))  # fmt: skip
        left = [boundary.encode(o) for o in self._drain()]
        if left and rec.complete:  # cut short, the last drains were lost, not different
            rep.differences.append(Difference(-1, math.nan, "after the end", [], left))
        return rep

    def _drain(self) -> list:
        out = self.core.drain()
        from host.room.app import PlanGoal, PlanUpdate

        self.asked.extend(o for o in out if isinstance(o, (PlanGoal, PlanUpdate)))
        return out

    def _input(self, seq: int, method: str, args: tuple, now: float) -> None:
        if method == "bed_event":
            return  # made again by the replay's own tracker, from the recorded samples
        if method == "plan_done":
            if not self.asked:
                return  # the replayed core asked for no plan: its outputs already differ
            r_rec = args[0]
            r = dataclasses.replace(self.planner.run(self.asked.popleft()), took_s=r_rec.took_s)
            self.report.plans += 1
            a, b = boundary.encode(r_rec), boundary.encode(r)
            if a != b:
                self.report.differences.append(Difference(seq, now, "plan", [a], [b]))
            self.core.plan_done(r, args[1])
            return
        if method == "plan_error" and self.asked:
            self.asked.popleft()
        getattr(self.core, method)(*args)


# -- the command ----------------------------------------------------------------------------------
def describe(doc: Any) -> str:
    """One output item in one line."""
    try:
        o = boundary.decode(doc)
    except boundary.BoundaryError:
        return json.dumps(doc)[:160]
    name = type(o).__name__
    if name == "Log":
        fields = " ".join(f"{k}={v}" for k, v in o.fields.items())
        return f"Log {o.event}: {o.reason} {fields}".rstrip()
    if name in ("Send", "Command"):
        return f"{name} {o.name} {o.fields}"
    if name == "SendPath":
        end = np.round(o.points[-1], 3) if len(o.points) else "nowhere"
        return f"SendPath trip {o.seq}: {len(o.points)} points to {end}"
    if name == "PlanGoal":
        return f"PlanGoal trip {o.seq}: {np.round(o.start, 3)} -> {np.round(o.goal, 3)}"
    if name == "PlanUpdate":
        return f"PlanUpdate trip {o.seq} from {np.round(o.position, 3)}"
    if name == "PlanResult":
        return (f"PlanResult trip {o.seq} {o.kind}: found={o.found} changed={o.changed} "
                f"{o.reason!r} {len(o.points)} points, {o.length:.3f} m")  # fmt: skip
    return repr(o)[:160]


def _side(items: list, start: int, limit: int = 4) -> list[str]:
    lines = [describe(d) for d in items[start : start + limit]]
    if len(items) > start + limit:
        lines.append(f"... and {len(items) - start - limit} more")
    return lines or ["(nothing)"]


def _when(now: float, offset: float) -> str:
    if math.isnan(now):
        return "after the recording's end"
    wall = now + offset
    ms = int((wall % 1) * 1000)
    return time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(wall)) + f".{ms:03d}"


def render(rec: Recording, rep: Report, model_from: str, show: int) -> str:
    offset = float(rec.meta.get("clock_offset", "0"))
    out = [f"{rec.path}: started {rec.meta.get('started', '?')}; {rep.inputs} core inputs, "
           f"{rep.bed_samples} bed samples ({rep.bed_events} bed events made again, pose model "
           f"{model_from}), {rep.drains} drains, {rep.plans} plans made again"]  # fmt: skip
    if not rec.complete:
        out.append(f"note: the recording was not closed: {rec.problem or 'no footer'}; "
                   "replayed up to its last whole chunk")  # fmt: skip
    diffs = rep.differences
    if not diffs:
        out.append(f"identical: all {rep.drains} drains of the core gave what was recorded")
        return "\n".join(out)
    out.append(f"DIFFERENT: {len(diffs)} of {rep.drains} drains or plans differ from the "
               "recording")  # fmt: skip
    for i, d in enumerate(diffs[:show]):
        first = next((k for k, (a, b) in enumerate(zip(d.recorded, d.replayed, strict=False))
                      if a != b), min(len(d.recorded), len(d.replayed)))  # fmt: skip
        head = "first difference" if i == 0 else "then"
        out.append(f"{head} at {_when(d.now, offset)} (now {d.now:.3f} s, {d.what}, seq {d.seq}):")
        out.append("  recorded: " + "\n            ".join(_side(d.recorded, first)))
        out.append("  replayed: " + "\n            ".join(_side(d.replayed, first)))
    if len(diffs) > show:
        out.append(f"... and {len(diffs) - show} more differences")
    return "\n".join(out)


def main(path: str, config: str | None = None, bed_model: str | None = None,
         show: int = 3) -> int:  # fmt: skip
    from host.config import ConfigError
    from host.pose.features import Baseline
    from host.pose.model import PoseModel
    from host.room import install

    try:
        rec = read(path)
        m = rec.meta
        if config is not None:
            from host.gateway.settings import load_gateway_config

            settings = load_gateway_config(config, "room")
            model_path = bed_model or settings.bed.model
        else:
            settings = recorded_settings(json.loads(m["settings"]))
            model_path = bed_model
        if model_path is not None:
            model, model_from = PoseModel.load(model_path), model_path
        elif config is not None:
            model, model_from = install.default_model(), "the package's (as --config says)"
        else:
            model, model_from = PoseModel.from_dict(json.loads(m["model"])), "as recorded"
        base = json.loads(m["baseline"])
        baseline = None if base is None else Baseline(*base)
        rp = Replay(settings, model, baseline, json.loads(m["restored"]),
                    float(m["bed_sample_rate_hz"]))  # fmt: skip
        rep = rp.run(rec)
    except (ReplayError, ConfigError, boundary.BoundaryError) as e:
        print(f"nightstand room replay: {e.reason}", file=sys.stderr)
        return 2
    except KeyError as e:
        print(f"nightstand room replay: {path}: its {META} metadata has no {e}: a recording "
              "from another version?", file=sys.stderr)  # fmt: skip
        return 2
    except ValueError as e:  # a pose model that is not one (its path in the message)
        print(f"nightstand room replay: {e}", file=sys.stderr)
        return 2
    print(render(rec, rep, model_from, show))
    return 1 if rep.differences else 0
