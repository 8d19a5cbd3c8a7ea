"""The design panel's form: a field per model parameter, read from the pydantic models.

The sections (``model.params.SECTIONS``) and their fields (``FIELDS``) make the groups and the
rows, and ``model.catalog.describe`` gives each row its unit, default, allowed range and choices, so a
parameter added to a model appears here with nothing else to change. A value is checked on its
own (its type and range) and then with the others (``make_config``: the rest shape, the rod); a
message goes next to the field it names, or under the form when it names none. A
``terrain_file`` is read only from under the explorer's root (``security.Root``), like a store.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import panel as pn

from ..model.catalog import describe
from ..model.params import (
    FIELDS,
    SECTIONS,
    Config,
    ParameterError,
    extra_cables_text,
    make_config,
    parse_value,
)
from ..model.presets import DEFAULT, PRESETS, get_preset
from .security import Root

# A primary button's style: Panel 1.5+ names it `color` (its old `button_type` warns that it
# goes away in 2.0); Panel 1.4, the lowest supported, knows only `button_type`.
PRIMARY = ({"color": "primary"} if "color" in pn.widgets.Button.param
           else {"button_type": "primary"})

_NAMED = re.compile(r"'(\w+)'")
SLIDER_POINTS = 200  # a slider's steps over its range, rounded to a power of ten


def _slider_range(info: dict[str, Any]) -> tuple[float, float, float] | None:
    """(start, end, step) of a slider for a number with a finite range that its default does not
    sit at the bottom of (a tolerance of 1e-10 in (0, 1e-2) is typed, not slid)."""
    if info["choices"] or info["type"] not in ("float", "int"):
        return None
    b = info["bounds"]
    lo, hi = b.get("gt", b.get("ge")), b.get("lt", b.get("le"))
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return None
    span = hi - lo
    if span > 1000 or info["default"] is None or abs(info["default"]) < 1e-3 * span:
        return None
    if info["type"] == "int":
        return float(lo), float(hi), 1.0
    step = 10.0 ** math.floor(math.log10(span / SLIDER_POINTS))
    start = lo + step if "gt" in b else lo
    end = hi - step if "lt" in b else hi
    return float(start), float(end), step


def text_of(value: Any) -> str:
    """A parameter value as typed in its field (and in TOML and --set): "" for unset."""
    if value is None:
        return ""
    if isinstance(value, (tuple, list)):  # extra cables, as --set extra_cable=... reads them
        return extra_cables_text(value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return repr(value)
    return str(value)


class ParamField:
    """One parameter: its input (text, menu or checkbox), an optional slider, and its message."""

    def __init__(self, name: str, on_edit: Callable[[str], None]) -> None:
        self.name = name
        self.info = info = describe(name)
        self._on_edit = on_edit
        self._quiet = False
        unit = f" [{info['unit']}]" if info["unit"] else ""
        label = f"{name}{unit}"
        tip = f"{info['description']}; allowed: {info['allowed']}"
        css = [f"sw-field-{name}"]
        if info["choices"] and info["type"] == "bool":
            self.input = pn.widgets.Checkbox(name=label, value=bool(info["default"]),
                                             css_classes=css)
        elif info["choices"]:
            unset = [""] if info["default"] is None else []  # "": the shared value's default
            self.input = pn.widgets.Select(name=label, options=unset + [str(c) for c in info["choices"]],
                                           value=text_of(info["default"]), description=tip,
                                           css_classes=css, width=220)
        else:
            self.input = pn.widgets.TextInput(name=label, value=text_of(info["default"]),
                                              placeholder="derived" if info["default"] is None
                                              else "", description=tip, css_classes=css,
                                              width=220)
        rng = _slider_range(info)
        self.slider = None
        if rng is not None:
            self.slider = pn.widgets.FloatSlider(start=rng[0], end=rng[1], step=rng[2],
                                                 value=float(info["default"]),
                                                 show_value=False, width=220,
                                                 css_classes=[f"sw-slider-{name}"])
            self.slider.param.watch(self._slid, "value_throttled")
        self.input.param.watch(self._typed, "value")
        self.hint = f"allowed {info['allowed']}, default {text_of(info['default']) or 'derived'}"
        self.message = pn.pane.HTML(self._hint_html(), css_classes=[f"sw-msg-{name}"],
                                    width=220, margin=(0, 10, 6, 10))

    def _hint_html(self) -> str:
        return f"<div class='sw-hint' style='color:#666;font-size:11px'>{self.hint}</div>"

    def panel(self) -> pn.Column:
        items = [self.input] + ([self.slider] if self.slider is not None else []) + [self.message]
        return pn.Column(*items, margin=0)

    def raw(self) -> Any:
        """The value as entered: a bool, a menu choice, a number or word read from the text
        (``parse_value``, as ``--set`` reads it), or None for an empty (derived) field."""
        value = self.input.value
        if isinstance(value, bool):
            return value
        text = str(value).strip()
        if not text:
            return None
        return parse_value(text)

    def set(self, value: Any) -> None:
        """Show ``value`` without triggering a run (the form runs once after a batch)."""
        self._quiet = True
        try:
            if isinstance(self.input, pn.widgets.Checkbox):
                self.input.value = bool(value)
            elif isinstance(self.input, pn.widgets.Select):
                self.input.value = text_of(value)
            else:
                self.input.value = text_of(value)
            self._sync_slider(value)
        finally:
            self._quiet = False

    def _sync_slider(self, value: Any) -> None:
        if self.slider is None or isinstance(value, bool) or not isinstance(value, (int, float)):
            return
        if self.slider.start <= value <= self.slider.end:
            self.slider.value = float(value)

    def _typed(self, event) -> None:
        if self._quiet:
            return
        try:
            self._sync_slider(self.raw())
        except Exception:  # noqa: BLE001 - the check below reports a bad value
            pass
        self._on_edit(self.name)

    def _slid(self, event) -> None:
        if self._quiet or event.new is None:
            return
        value = round(float(event.new), 12)
        if self.info["type"] == "int":
            value = int(round(value))
        self._quiet = True
        try:
            self.input.value = text_of(value)
        finally:
            self._quiet = False
        self._on_edit(self.name)

    def show_error(self, text: str | None) -> None:
        if text is None:
            self.message.object = self._hint_html()
        else:
            safe = text.replace("&", "&amp;").replace("<", "&lt;")
            self.message.object = (f"<div class='sw-error' style='color:#b00020;font-size:11px'>"
                                   f"{safe}</div>")

    def check_alone(self) -> str | None:
        """The message for this value on its own (its type and range), or None."""
        value = self.raw()
        if value is None:
            return None
        model = SECTIONS[FIELDS[self.name]]
        try:
            model(**{self.name: value})
        except ParameterError as err:
            text = str(err)
            return text if f"'{self.name}'" in text.split(":")[0] else None
        return None


class DesignForm:
    """Every parameter, grouped by section, with the preset menu; ``config()`` checks them all
    and puts each message next to its field. ``on_change()`` is called after each edit; ``root``
    (default: the current directory) is where a ``terrain_file`` may be read from."""

    def __init__(self, on_change: Callable[[], None], root: Root | None = None) -> None:
        self.on_change = on_change
        self.root = root or Root(".")
        self.fields = {name: ParamField(name, self._edited) for name in FIELDS}
        self.preset = pn.widgets.Select(name="preset", options=list(PRESETS), value=DEFAULT,
                                        description="start from a named set of parameters "
                                        "(spinewalk presets); every other one at its default",
                                        css_classes=["sw-preset"], width=220)
        self.preset.param.watch(lambda e: self.load(get_preset(e.new).params, reset=True),
                                "value")
        self.reset = pn.widgets.Button(name="reset to the preset", css_classes=["sw-reset"],
                                       width=220)
        self.reset.on_click(lambda e: self.load(get_preset(self.preset.value).params, reset=True))
        self.message = pn.pane.HTML("", css_classes=["sw-form-msg"], width=230)

    def panel(self) -> pn.Column:
        cards = []
        for section, model in SECTIONS.items():
            rows = [self.fields[name].panel() for name in model.model_fields]
            cards.append(pn.Card(*rows, title=f"{section} ({len(rows)})", collapsed=section == "run",
                                 width=250, css_classes=[f"sw-section-{section}"]))
        return pn.Column(self.preset, self.reset, self.message, *cards, width=260)

    def _edited(self, name: str) -> None:
        self.on_change()

    def values(self) -> dict[str, Any]:
        """The parameters as entered, by name (empty derived fields left out)."""
        out = {}
        for name, f in self.fields.items():
            value = f.raw()
            if value is not None:
                out[name] = value
        return out

    def config(self) -> Config | None:
        """The checked Config of the fields, or None with the messages shown."""
        errors: dict[str, str] = {}
        for name, f in self.fields.items():
            text = f.check_alone()
            if text is not None:
                errors[name] = text
        general = ""
        config = None
        values = self.values()
        if not errors and "terrain_file" in values:
            try:  # a file under the root only, named by its real path
                values["terrain_file"] = str(self.root.existing_file(str(values["terrain_file"]),
                                                                     "terrain_file"))
            except ParameterError as err:
                errors["terrain_file"] = str(err)
        if not errors:
            try:
                config = make_config(**values)
            except ParameterError as err:
                text = str(err)
                name = self.named(text)
                if name is None:
                    general = text
                else:
                    errors[name] = text
        for name, f in self.fields.items():
            f.show_error(errors.get(name))
        self.message.object = ("" if not (general or errors) else
                               "<div class='sw-form-error' style='color:#b00020'>"
                               + (general.replace("<", "&lt;") or
                                  f"fix {', '.join(errors)} to run") + "</div>")
        return config

    @staticmethod
    def named(text: str) -> str | None:
        """The parameter a message is about: the first quoted name, else the first name in it."""
        for found in _NAMED.findall(text):
            if found in FIELDS:
                return found
        for word in re.findall(r"\w+", text):
            if word in FIELDS:
                return word
        return None

    def load(self, params: dict[str, Any], reset: bool = True) -> None:
        """Show ``params`` (others at their defaults when ``reset``) and run once."""
        for name, f in self.fields.items():
            if name in params:
                f.set(params[name])
            elif reset:
                f.set(f.info["default"])
        self.on_change()
