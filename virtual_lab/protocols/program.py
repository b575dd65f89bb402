"""A protocol compiled to its command stream: what ``run`` executes and ``protocol show`` counts.

:func:`compile_protocol` asks every step for its commands (:meth:`Step.commands`) with a
:class:`~.steps.StepContext` that knows the confining pressure in force and the cycle labels.
Labels need the whole protocol: a label used at two confining pressures is made unique by its
σ3 (``"repetitive (sigma3 10 psi)"``), because the reduction finds σ3 by label.  So the steps
are expanded twice: once with their own labels, to learn which label runs at which σ3, then
with the unique names.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, NamedTuple

from .commands import RIG_COMMANDS, SetConfining, StartLoading
from .steps import PSI, Protocol, Step, StepContext


class StepCommands(NamedTuple):
    """One step and the commands it yields."""

    step: Step
    commands: tuple


@dataclass(frozen=True)
class Program:
    """The command stream of a protocol, step by step.

    initial_sigma3     : confining pressure the rig starts at [Pa]: the first one the stream
                         sets (0 if it sets none)
    confining_by_label : cycle label → σ3 [Pa] of every run of load cycles, in stream order
    """

    protocol: Protocol
    steps: tuple[StepCommands, ...]
    initial_sigma3: float
    confining_by_label: dict[str, float]

    def commands(self) -> Iterator:
        for block in self.steps:
            yield from block.commands

    @property
    def needs_rig(self) -> bool:
        return any(isinstance(c, RIG_COMMANDS) for c in self.commands())

    def first(self, command_type):
        """The first command of ``command_type`` in the stream, or None."""
        return next((c for c in self.commands() if isinstance(c, command_type)), None)


def _expand(protocol: Protocol, context: StepContext) -> tuple[StepCommands, ...]:
    out = []
    for step in protocol.steps:
        commands = tuple(step.commands(context))
        for c in commands:
            if isinstance(c, SetConfining):
                context = context.at(c.sigma3)
        out.append(StepCommands(step, commands))
    return tuple(out)


def _labelled_pressures(blocks, sigma3: float) -> list[tuple[str, float]]:
    """(label, σ3) of every ``StartLoading`` of the stream, σ3 the pressure then in force."""
    pairs = []
    for block in blocks:
        for c in block.commands:
            if isinstance(c, SetConfining):
                sigma3 = c.sigma3
            elif isinstance(c, StartLoading):
                pairs.append((c.label, float(sigma3)))
    return pairs


def compile_protocol(protocol: Protocol) -> Program:
    """The protocol's command stream (module docstring)."""
    own = _expand(protocol, StepContext())
    first = next((c.sigma3 for b in own for c in b.commands if isinstance(c, SetConfining)), 0.0)
    pairs = _labelled_pressures(own, first)
    pressures: dict[str, set] = {}
    for label, p in pairs:
        pressures.setdefault(label, set()).add(p)
    names, by_label = {}, {}
    for label, p in pairs:
        name = label if len(pressures[label]) == 1 else f"{label} (sigma3 {p / PSI:g} psi)"
        names[(label, p)] = name
        by_label[name] = p

    def unique(raw, sigma3):
        return names.get((raw, float(first if sigma3 is None else sigma3)), raw)

    blocks = _expand(protocol, StepContext(sigma3=None, label=unique))
    return Program(protocol, blocks, float(first), by_label)


def confining_by_label(protocol: Protocol) -> dict[str, float]:
    """σ3 [Pa] of every cycle label of the protocol (what the operator's data sheet carries)."""
    return compile_protocol(protocol).confining_by_label
