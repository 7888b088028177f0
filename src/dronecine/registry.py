"""Name -> factory mappings, one per kind of part (methods, vehicles, formats, feedbacks).

A registry's keys are the command line's choices, so no list of names is kept by hand anywhere
else. Factories import their module when called, so listing the names stays cheap.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

from dronecine.errors import OptionError

F = TypeVar("F")


class Registry(Mapping[str, F], Generic[F]):
    """A read-only mapping ``name -> factory`` that names the known choices when a name is wrong."""

    def __init__(self, kind: str, factories: dict[str, F]) -> None:
        self.kind = kind
        self._factories = dict(factories)

    def __getitem__(self, name: str) -> F:
        try:
            return self._factories[name]
        except KeyError:
            raise OptionError(f"unknown {self.kind} {name!r}; known: {', '.join(self._factories)}") from None

    def __contains__(self, name: object) -> bool:
        return name in self._factories

    def __iter__(self) -> Iterator[str]:
        return iter(self._factories)

    def __len__(self) -> int:
        return len(self._factories)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._factories)
