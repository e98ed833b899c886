"""The hover menu (seed 002): a fingertip dwell toggles a button, with progress.

The dwell clock runs while the pointer stays on one button; leaving the button,
or losing the pointer, resets it to zero. A button fires once per visit: after it
fires, the pointer must leave it before it can fire again.
"""

from __future__ import annotations

from dataclasses import dataclass

Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 in normalized image coordinates


@dataclass(frozen=True, slots=True)
class MenuButton:
    """A hover-menu button as the preview draws it, in normalized image coordinates (the
    operator's frame): a policy with a menu says where its buttons are
    (``TeleopPolicy.menu_buttons``)."""

    label: str
    x0: float
    y0: float
    x1: float
    y1: float
    subsystem: int = 0  # Subsystem bit it selects (0: an action such as "continue")


@dataclass
class MenuEvent:
    fired: int = -1  # index of the button that fired this frame, -1 none


class HoverMenu:
    def __init__(self, buttons: tuple[Rect, ...], dwell_s: float) -> None:
        self.buttons = buttons
        self.dwell_s = dwell_s
        self.hover = -1
        self.dwell = 0.0
        self.fired_on_visit = False

    def hit(self, x: float, y: float) -> int:
        for index, (x0, y0, x1, y1) in enumerate(self.buttons):
            if x0 <= x <= x1 and y0 <= y <= y1:
                return index
        return -1

    def update(self, pointer: tuple[float, float] | None, dt: float) -> MenuEvent:
        index = -1 if pointer is None else self.hit(*pointer)
        if index != self.hover:
            self.hover = index
            self.dwell = 0.0
            self.fired_on_visit = False
            return MenuEvent()
        if index < 0 or self.fired_on_visit:
            return MenuEvent()
        self.dwell += dt
        if self.dwell >= self.dwell_s - 1e-9:
            self.fired_on_visit = True
            return MenuEvent(fired=index)
        return MenuEvent()

    @property
    def progress(self) -> float:
        if self.hover < 0:
            return 0.0
        if self.fired_on_visit:
            return 1.0
        return min(1.0, self.dwell / self.dwell_s)

    def reset(self) -> None:
        self.hover = -1
        self.dwell = 0.0
        self.fired_on_visit = False
