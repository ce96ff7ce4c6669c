"""A ROS 2 bag of tracked people streamed into a session of a running service, message by
message at the bag's own times (or as fast as the service answers), the answers written as a
predictions bag.

What happens to each message of the replayed topic (every other topic is only copied):

- it is sent when due: its receive time in the bag, ``speed`` × real time from the first;
  one that comes due while the previous is still unanswered is sent as soon as that answer
  arrives (nothing is dropped for being late; the lateness is measured);
- its header's stamp is the snapshot's time, its ``frame_id`` the session's frame;
- skipped, counted and reported (never sent): bytes that do not decode as its type, a stamp
  not after the last answered one (out of order or repeated: the session could only refuse
  it), a message with nobody in it (the predictions bag then deletes every marker shown);
- refused by the service (409: does not follow the session, e.g. a changed frame; 422: bad
  positions, e.g. a person back more than 15 m/s away from where they were last seen):
  counted and reported with the service's reason; the replay goes on. Any other failure
  (auth, the connection) ends it.

A person who vanishes and returns keeps their session track while unseen for up to the
service's ``forget_after_s`` (2 s by default): back within it, they are predicted again at
once; later, they start afresh and warm up. Their markers keep their id either way.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clients.replay import Pacer
from clients.ros.bag_in import BagMessage, InputBag
from clients.ros.bag_out import OutputBag
from clients.ros.people import NS_PER_S, Observation, snapshot_body
from clients.ros.sessions import SessionSender, SnapshotRefusedError, open_session
from service.schemas import PredictionResponse

#: A marker lasts this many of the replayed topic's mean periods.
LIFETIME_PERIODS = 3
#: ... or this long where the bag has too few messages to tell [s].
DEFAULT_LIFETIME_S = 1.0


@dataclass(frozen=True)
class Skipped:
    """A message of the replayed topic that got no answer: its index on the topic, its
    receive time in the bag [s] and why."""

    index: int
    bag_time_s: float
    reason: str


@dataclass
class BagReplayResult:
    """What a replay did, message by message (times are ``perf_counter`` seconds).

    ``due_s`` holds every replayed message's due time; ``answered`` the (index, answered at)
    of each answered one. Lateness: answered − due; slack: the next message's due − answered
    (how much sooner the answer came than the next message needed it; < 0: behind).
    """

    messages: int = 0
    empty: int = 0
    predicted_people: int = 0
    undecodable: list[Skipped] = field(default_factory=list)
    stale: list[Skipped] = field(default_factory=list)
    refused: list[Skipped] = field(default_factory=list)
    due_s: list[float] = field(default_factory=list)
    answered: list[tuple[int, float]] = field(default_factory=list)
    seconds: float = 0.0
    write_s: float = 0.0
    written: dict[str, int] = field(default_factory=dict)
    paced: bool = True

    def lateness_s(self) -> np.ndarray:
        return np.array([at - self.due_s[i] for i, at in self.answered])

    def slack_s(self) -> np.ndarray:
        """Of every answered message but the last on the topic (it has no next); none when
        the replay was not paced (each message was due when the one before was answered)."""
        if not self.paced:
            return np.zeros(0)
        return np.array([self.due_s[i + 1] - at for i, at in self.answered
                         if i + 1 < len(self.due_s)])

    def summary(self) -> dict[str, Any]:
        lateness, slack = self.lateness_s(), self.slack_s()

        def first(skips: list[Skipped]) -> dict[str, Any] | None:
            return None if not skips else {"index": skips[0].index,
                                           "bag_time_s": skips[0].bag_time_s,
                                           "reason": skips[0].reason}

        return {
            "messages": self.messages, "answered": len(self.answered), "empty": self.empty,
            "predicted_people": self.predicted_people,
            "undecodable": len(self.undecodable), "first_undecodable": first(self.undecodable),
            "stale": len(self.stale), "first_stale": first(self.stale),
            "refused": len(self.refused), "first_refused": first(self.refused),
            "seconds": self.seconds, "write_bag_s": self.write_s, "written": self.written,
            "write_bag_share": self.write_s / self.seconds if self.seconds else None,
            "lateness_p50_s": _percentile(lateness, 50),
            "lateness_p99_s": _percentile(lateness, 99),
            "lateness_max_s": float(lateness.max()) if lateness.size else None,
            "slack_p1_s": _percentile(slack, 1),
            "slack_min_s": float(slack.min()) if slack.size else None,
            "behind": int((slack < 0).sum())}


def _percentile(values: np.ndarray, q: float) -> float | None:
    return float(np.percentile(values, q)) if values.size else None


def marker_lifetime_s(bag: InputBag) -> float:
    """How long a marker lasts: ``LIFETIME_PERIODS`` of the replayed topic's mean period
    (the bag's duration over its messages), so a marker outlives the wait for the next
    message but not a replay that stops."""
    count = bag.message_count
    if count < 2 or bag.reader.duration <= 0:
        return DEFAULT_LIFETIME_S
    return LIFETIME_PERIODS * bag.reader.duration / NS_PER_S / (count - 1)


def replay_bag(bag: InputBag, session: SessionSender, speed: float = 1.0, modes: int = 1,
               write_bag: Path | None = None, lifetime_s: float | None = None,
               on_answer: Callable[[Observation, PredictionResponse], None] | None = None
               ) -> BagReplayResult:
    """Stream ``bag``'s replayed topic into ``session`` (see the module docstring); with
    ``write_bag``, every message of the bag copied there and each answer written beside it,
    its markers lasting ``lifetime_s`` (default :func:`marker_lifetime_s`).

    Raises:
        BagError: ``write_bag`` exists or cannot be made; the bag is damaged.
    """
    started = time.perf_counter()  # the replay's time includes opening and closing ``out``
    out = None
    if write_bag is not None:
        lifetime = marker_lifetime_s(bag) if lifetime_s is None else lifetime_s
        out = OutputBag(write_bag, bag.connections, lifetime)
    try:
        result = _replay(bag, session, Pacer(speed), modes, out, on_answer)
        result.paced = speed > 0
    finally:
        if out is not None:
            out.close()
    if out is not None:
        result.write_s = out.busy_s
        result.written = dict(out.counts)
    result.seconds = time.perf_counter() - started
    return result


def _replay(bag: InputBag, session: SessionSender, pacer: Pacer, modes: int,
            out: OutputBag | None,
            on_answer: Callable[[Observation, PredictionResponse], None] | None
            ) -> BagReplayResult:
    result = BagReplayResult()
    last_stamp_ns: int | None = None
    for message in bag.messages():
        if not bag.is_replayed(message):
            if out is not None:
                out.copy(message)
            continue
        index, bag_time_s = result.messages, message.log_time_ns / NS_PER_S
        result.messages += 1
        result.due_s.append(pacer.wait(bag_time_s))
        if out is not None:
            out.copy(message)
        seen = _observed(bag, message, index, result, last_stamp_ns)
        if seen is None:
            continue
        if not seen.ids:
            result.empty += 1
            if out is not None:
                out.cleared(seen, message.log_time_ns)
            continue
        try:
            response = session.send(snapshot_body(seen, modes))
        except SnapshotRefusedError as refusal:
            result.refused.append(Skipped(index, bag_time_s, str(refusal)))
            continue
        result.answered.append((index, time.perf_counter()))
        last_stamp_ns = seen.stamp_ns
        result.predicted_people += sum(a.status == "predicted" for a in response.agents)
        if out is not None:
            out.answer(seen, message.log_time_ns, response)
        if on_answer is not None:
            on_answer(seen, response)
    return result


def _observed(bag: InputBag, message: BagMessage, index: int, result: BagReplayResult,
              last_stamp_ns: int | None) -> Observation | None:
    """The message decoded, or None (and the reason recorded) if it is to be skipped."""
    bag_time_s = message.log_time_ns / NS_PER_S
    try:
        seen = bag.decode(message)
    except ValueError as error:
        result.undecodable.append(Skipped(index, bag_time_s, str(error)))
        return None
    if last_stamp_ns is not None and seen.stamp_ns <= last_stamp_ns:
        result.stale.append(Skipped(
            index, bag_time_s, f"header stamp {seen.timestamp_s:.9f} s is not after the last "
                               f"answered {last_stamp_ns / NS_PER_S:.9f} s"))
        return None
    return seen


def run_bag_replay(bag_path: Path, topic: str, session_id: str, url: str,
                   grpc_target: str | None = None, api_key: str | None = None,
                   speed: float = 1.0, modes: int = 1, write_bag: Path | None = None,
                   lifetime_s: float | None = None,
                   on_answer: Callable[[Observation, PredictionResponse], None] | None = None
                   ) -> BagReplayResult:
    """:func:`replay_bag` of ``topic`` in the bag at ``bag_path`` into a new session
    ``session_id`` (over gRPC at ``grpc_target`` if given, else HTTP at ``url``), deleted
    at the end.

    Raises:
        BagError: the bag, topic or output bag cannot be used (nothing is sent then).
        ServiceError: the service cannot be used.
    """
    with InputBag(bag_path, topic) as bag, open_session(session_id, url, grpc_target,
                                                         api_key) as session:
        return replay_bag(bag, session, speed, modes, write_bag, lifetime_s, on_answer)


def report(result: BagReplayResult, topic: str) -> list[str]:
    """What the command prints of ``result``."""
    summary = result.summary()
    lines = [f"replayed {summary['messages']} messages of {topic} in "
             f"{summary['seconds']:.1f} s: {summary['answered']} answered, "
             f"{summary['predicted_people']} predicted people"]
    for kind, what in (("undecodable", "could not be decoded"),
                       ("stale", "skipped: stamp not after the last answered"),
                       ("refused", "refused by the service")):
        if summary[kind]:
            first = summary[f"first_{kind}"]
            lines.append(f"{summary[kind]} {what} (first: message {first['index']} at "
                         f"{first['bag_time_s']:.3f} s: {first['reason']})")
    if summary["empty"]:
        lines.append(f"{summary['empty']} with nobody in them (not sent)")
    if summary["lateness_p99_s"] is not None:
        lines.append(f"answer after due: p50 {summary['lateness_p50_s'] * 1e3:.1f} ms, "
                     f"p99 {summary['lateness_p99_s'] * 1e3:.1f} ms")
    if summary["slack_p1_s"] is not None:
        lines.append(f"slack before the next message: p1 {summary['slack_p1_s'] * 1e3:.1f} "
                     f"ms, min {summary['slack_min_s'] * 1e3:.1f} ms; "
                     f"{summary['behind']} answers came after the next message was due")
    if result.written:
        counts = ", ".join(f"{n} on {t}" for t, n in sorted(result.written.items()))
        lines.append(f"wrote {counts}; writing took {summary['write_bag_s']:.2f} s "
                     f"({100 * summary['write_bag_share']:.1f} % of the replay)")
    return lines
