"""Presets: named, documented sets of parameters (``--preset NAME``, :func:`preset`).

A preset is a starting point, not a mode: it sets some docs/model.md parameters and every other
one keeps its default. Explicit values win over it: on the command line ``--config`` and then
``--set`` and the named flags are applied on top of the preset; in Python
``simulate(preset("NAME"), k=200)``.

Each preset records where its values come from, so that a reader can tell a measured result
(a calibration, an optimisation, with its command) from a choice.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from .params import FIELDS, Config, ParameterError, make_config, unknown_name


@dataclass(frozen=True)
class Preset:
    """A named set of parameters (docs/model.md names) with what it is and where it comes from."""

    name: str
    summary: str  # one line: what the preset is for
    source: str  # where its values come from (a document, a command)
    params: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [k for k in self.params if k not in FIELDS]
        if unknown:  # a preset naming a parameter that does not exist is a bug, found at import
            raise ValueError(f"preset {self.name!r}: " + unknown_name(unknown[0], list(FIELDS)))
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))

    def config(self, **overrides: Any) -> Config:
        """The checked Config of this preset, with ``overrides`` (docs/model.md names) on top."""
        return make_config(**{**self.params, **overrides})


PRESETS: dict[str, Preset] = {p.name: p for p in (
    Preset("model", "docs/model.md's defaults: the paper's Table I and the project's documented "
           "choices for what the paper leaves open (the default everywhere)",
           "docs/model.md, Parameters", {}),
)}
DEFAULT = "model"


def get_preset(name: str) -> Preset:
    """The preset called ``name``; a ParameterError naming the known ones otherwise."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(unknown_name(name, list(PRESETS), what="preset")) from None


def preset(name: str, **overrides: Any) -> Config:
    """The checked :class:`Config` of preset ``name`` with ``overrides`` on top:
    ``simulate(preset("model", alpha=140))``; ``spinewalk presets`` lists them."""
    return get_preset(name).config(**overrides)
