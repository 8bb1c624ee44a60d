"""Named implementations of a stage: hidden-surface methods, light types, shadow methods,
shading modes. Each stage keeps one :class:`Registry`; whatever reads it (render, the
loader, the planner, the command line, the benchmark, the tests) sees new entries at once."""

from __future__ import annotations

from .errors import SceneError


class Registry(dict):
    """A mapping name -> implementation.

    ``label`` names the choice in errors (e.g. "render hsr"); ``key(item)`` gives an item's
    name; ``check(item)`` raises if an item is not of the stage's kind; ``also`` are
    accepted names handled elsewhere (e.g. "auto"), listed in errors.
    """

    def __init__(self, label, key=lambda item: item.name, check=None, also=()):
        super().__init__()
        self.label, self.key, self.check, self.also = label, key, check, tuple(also)

    def register(self, item):
        """Add ``item`` under its name (replacing one of the same name); returns it."""
        if self.check is not None:
            self.check(item)
        self[self.key(item)] = item
        return item

    def unregister(self, name) -> None:
        """Forget ``name`` (tests that register their own)."""
        self.pop(name, None)

    def lookup(self, name):
        """The item named ``name``; a SceneError lists the known names."""
        if name not in self:
            names = ", ".join(map(repr, list(self) + list(self.also)))
            raise SceneError(f"{self.label}: expected one of {names}, got {name!r}")
        return self[name]
