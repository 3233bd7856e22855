"""Operator commands on their way into a node: who may send them, and the queue they wait in.

Who: a command names its target (one id, or "*" for every node) and its sender. A node takes a
command addressed to its own id from anyone who can reach its command key, and a wildcard command
only when the sender is `operator` (`OPERATOR`). Without a site nothing authenticates the sender:
the id is what the sender says it is, so the rule only keeps a stray or careless peer from
commanding the whole fleet at once. With a site, access control lets only the operator's
certificate query command keys at all, and the rule holds on top of it.

The queue: one tick takes at most one command (the mode machine sees one a tick). Pending commands
are kept one per kind, so the queue never holds more than the four kinds: a newer command of a kind
replaces the waiting one (and takes its place at the back), and `abort` pre-empts everything:
whatever was waiting before it is dropped and it is taken at the next tick. Commands that arrive
after an abort wait behind it, newest of each kind.

`clear` is no mode's command: it tells every node (and the supervisor) that a lost boat's hull is
out of the way (`swarm.core.lost`), and it is taken at once, on the transport's thread.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable

from swarm.wire import codec
from vessel.control.modes import Command

OPERATOR = "operator"
WILDCARD = "*"


def refusal(target: str, sender: str, node_id: str) -> str | None:
    """Why a node `node_id` refuses a command for `target` from `sender`; None when it takes it."""
    if target == WILDCARD:
        if sender != OPERATOR:
            return f"a command for every node ('*') is taken only from '{OPERATOR}', not from {sender!r}"
        return None
    if target != node_id:
        return f"the command is for {target!r}, not for {node_id!r}"
    return None


class CommandQueue:
    """Pending commands, newest of each kind, abort first (module docstring). Thread-safe: the
    transport pushes from its threads, the tick pops."""

    def __init__(self, initial: Iterable[Command] = ()) -> None:
        self._lock = threading.Lock()
        self._pending: list[Command] = []
        for command in initial:
            self.push(command)

    def push(self, command: Command) -> None:
        with self._lock:
            if command is Command.ABORT:
                self._pending.clear()
            elif command in self._pending:
                self._pending.remove(command)
            self._pending.append(command)

    def pop(self) -> Command | None:
        """The command for this tick (None when nothing waits)."""
        with self._lock:
            return self._pending.pop(0) if self._pending else None

    def __len__(self) -> int:
        with self._lock:
            return len(self._pending)

    def pending(self) -> tuple[Command, ...]:
        with self._lock:
            return tuple(self._pending)


def answer_command(payload: bytes, node_id: str, queue: CommandQueue, mode: str,
                   clear: Callable[[str], str] | None = None) -> tuple[bytes, int]:
    """A command as it arrives at node `node_id` (in mode `mode`): queued or refused; the encoded ack,
    and 1 when it was queued. `clear` (a lost hull, by id: the answer's words) takes the operator's
    `clear` at once (it is not the mode machine's); a node without one keeps no hulls. Nothing
    escapes: a bad payload is refused, the service stays up."""
    try:
        msg = codec.decode(payload, "C")
        assert isinstance(msg, codec.CommandMessage)
        refused = refusal(msg.target, msg.sender, node_id)
        if refused:
            raise codec.WireError(refused)
        if msg.command == codec.CLEAR:
            if not msg.subject:
                raise codec.WireError("'clear' names no lost boat (its subject is empty)")
            text = "keeps no lost hulls: nothing to clear" if clear is None else clear(msg.subject)
            return codec.encode(codec.Ack(node_id, msg.command, True, mode, text)), 0
        queue.push(Command(msg.command))
        return codec.encode(codec.Ack(node_id, msg.command, True, mode, "queued for the next tick")), 1
    except (codec.WireError, ValueError) as exc:
        return codec.encode(codec.Ack(node_id, "?", False, "idle", f"refused: {exc}")), 0
    except Exception as exc:  # keep the command service alive
        return codec.encode(codec.Ack(node_id, "?", False, "idle", f"refused: {type(exc).__name__}")), 0
