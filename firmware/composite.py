"""Verbs made of other verbs: the child runner and the composite-verb base.

A composite verb (cylinder top centre, ball-in-cone, confirm-seat) runs ordinary commands
through the same verb table, one after the other inside its own ticks; a child that refuses to
start or fails gives the parent its reason, prefixed with the child's verb name.
"""

from __future__ import annotations

from firmware import commands as cmd
from firmware.verbs import VERBS, Verb, VerbContext


class ChildRunner:
    """Runs commands through their verbs in order inside a parent verb's ticks."""

    def __init__(self) -> None:
        self.verb: Verb | None = None
        self.last: Verb | None = None  # the child that finished last (its results)
        self.error = ""

    def begin(self, ctx: VerbContext, c: cmd.Command) -> bool:
        v = VERBS[c.verb](c)
        if not v.start(ctx):
            self.error = f"{c.verb}: {v.reason}"
            return False
        self.verb = v
        return True

    def step(self, ctx: VerbContext) -> bool | None:
        """True when the child finished its job, False while running, None if it failed."""
        v = self.verb
        if not v.step(ctx):
            return False
        self.verb = None
        self.last = v
        if not v.ok:
            self.error = f"{v.name}: {v.reason}"
            return None
        return True

    def abort(self, ctx: VerbContext) -> None:
        if self.verb is not None:
            self.verb.abort(ctx)
            self.verb = None


class CompositeVerb(Verb):
    """A verb whose work is done by child verbs (`self.child`); aborting it aborts the child."""

    def __init__(self, command: cmd.Command) -> None:
        super().__init__(command)
        self.child = ChildRunner()

    def begin_child(self, ctx: VerbContext, c: cmd.Command) -> bool:
        """Start the next child; False (with the child's refusal as `reason`) if it refused."""
        if self.child.begin(ctx, c):
            return True
        self.reason = self.child.error
        return False

    def abort(self, ctx: VerbContext) -> None:
        self.child.abort(ctx)
