"""Numbering objects by value in discovery order, looked up by identity first."""

from __future__ import annotations


class Interner:
    """Numbers objects by value in discovery order: equal objects get one number, and
    `objects[number]` is the first of them. A lookup tries the object's identity first, since
    remembered steps hand back the very same objects again and again, so most lookups are an
    `id()` hit and hash nothing. Every object looked up is kept alive, so an `id()` is never
    reused for another object while the table exists (the numbering stays exact). An `id()` means
    nothing in another process: build a fresh table there."""

    __slots__ = ("by_id", "by_value", "objects", "alive")

    def __init__(self) -> None:
        self.by_id: dict[int, int] = {}
        self.by_value: dict = {}
        self.objects: list = []
        self.alive: list = []  # objects equal to an earlier one, kept for their ids

    def number(self, obj) -> int:
        found = self.by_id.get(id(obj))
        if found is not None:
            return found
        found = self.by_value.get(obj)
        if found is None:
            found = len(self.objects)
            self.by_value[obj] = found
            self.objects.append(obj)
        else:
            self.alive.append(obj)
        self.by_id[id(obj)] = found
        return found

    __call__ = number

    def __len__(self) -> int:
        return len(self.objects)

    def clear(self) -> None:
        """Forget every number (those handed out before mean nothing after)."""
        self.by_id.clear()
        self.by_value.clear()
        self.objects.clear()
        self.alive.clear()
