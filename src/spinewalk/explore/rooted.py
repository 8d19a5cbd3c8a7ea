"""The study panel's views held to the explorer's root (:class:`~.security.Root`): a store path
or a study's storage URL typed on the page opens only when it lies under the root; anything else
is a message in the panel, naming the field, and nothing is read or created.

Stores named on the command line (``spinewalk explore STORE ...``) were chosen by whoever started
the server and are listed wherever they are.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from ..model.params import ParameterError
from .security import Root
from .study import SweepView, _escape
from .trials import TrialsView, read_study

STORE_FIELD = "store path"
STORAGE_FIELD = "storage URL"


def _error(text: str) -> str:
    return f"<div class='sw-denied' style='color:#b00020'>{_escape(text)}</div>"


class RootedSweepView(SweepView):
    """A :class:`SweepView` that opens typed paths only under ``root``."""

    def __init__(self, stores: list[str], on_pick: Callable[[dict[str, Any], str], None],
                 root: Root) -> None:
        self.root = root
        self.given = {os.path.realpath(s) for s in stores}
        super().__init__(stores, on_pick)

    def check(self, path: str) -> str:
        """The path to open: a store given on the command line as it is, a typed one resolved
        under the root; ParameterError otherwise."""
        if isinstance(path, str) and os.path.realpath(path) in self.given and "\x00" not in path:
            return path
        return str(self.root.resolve(path, STORE_FIELD))

    def _typed_path(self, event) -> None:
        text = (event.new or "").strip()
        if not text:
            return
        try:
            self.check(text)
        except ParameterError as err:
            self.message.object = _error(str(err))
            return
        super()._typed_path(event)

    def open(self, path: str | None) -> None:
        if not path:
            return
        try:
            real = self.check(path)
        except ParameterError as err:
            self.ds = None
            self.maps.objects = []
            self.message.object = _error(str(err))
            return
        try:
            super().open(real)  # by its real path, the one checked
        except Exception as err:  # noqa: BLE001 - a damaged store: a message, not a traceback
            self.ds = None
            self.maps.objects = []
            self.message.object = _error(f"cannot open {path}: {type(err).__name__}: {err}")


class RootedTrialsView(TrialsView):
    """A :class:`TrialsView` that reads studies only from files under ``root``."""

    def __init__(self, on_pick: Callable[[dict[str, Any], str], None], root: Root) -> None:
        self.root = root
        super().__init__(on_pick)
        self.storage.placeholder = "sqlite:///study.db or journal:study.log"

    def read(self, storage: str, name: str):
        opened = self.root.study_storage(storage, STORAGE_FIELD)  # ParameterError: a message
        try:
            return read_study(opened, name)
        except ValueError as err:
            raise ValueError(str(err).replace(str(opened), storage)) from None
        finally:
            engine = getattr(opened, "engine", None)
            if engine is not None:
                engine.dispose()
