"""The build's runtime tables, read for training: classes and which states can precede which.

StateYOLO feeds every training image with a previous state: the state itself (what `asmc run` feeds while a
state lasts: its previous-state input is the last *confirmed* state) or one of the state's predecessors in the
assembly graph (what it feeds right after the user's action); `data.PrevStateSampler` draws between them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path


class TablesError(ValueError):
    """runtime.json is missing, malformed or not the version this package reads."""


@dataclass(frozen=True)
class StateClass:
    index: int
    state: str
    kind: str  # "correct" or "error"
    name: str
    next: tuple[int, ...]
    errors: tuple[int, ...]
    return_to: int | None
    then: int | None


@dataclass(frozen=True)
class RuntimeTables:
    path: Path
    raw: dict
    classes: tuple[StateClass, ...]
    start: int

    @property
    def num_states(self) -> int:
        return len(self.classes)

    @property
    def names(self) -> dict[int, str]:
        return {c.index: c.name for c in self.classes}

    def predecessors(self) -> list[list[int]]:
        """For every class, the sorted classes that are the previous state right after the user's action.

        * a correct state: its predecessors on the correct graph, the correct states whose `next` lists it;
        * an error state: the correct state in which the error was made, its `return_to` (the state the
          rule was applied to, which a repair returns to) and any other correct state whose `errors` list it.

        This is `asmc eval --prev-state predecessor`'s definition. Repairs are not predecessors: a correct
        state is never preceded by an error state here (not by the errors whose `return_to` or `then` it
        is). The state itself, which the runtime feeds while a state lasts, is a separate case of the
        training distribution (`data.PrevStateSampler`). A state that nothing precedes (the start) gets an
        empty list.
        """
        before: list[set[int]] = [set() for _ in self.classes]
        for c in self.classes:
            if c.kind == "correct":
                for n in c.next:
                    if self.classes[n].kind == "correct":
                        before[n].add(c.index)
                for e in c.errors:
                    if self.classes[e].kind == "error":
                        before[e].add(c.index)
            elif c.return_to is not None and self.classes[c.return_to].kind == "correct":
                before[c.index].add(c.return_to)
        return [sorted(s) for s in before]


def _ints(value, what: str, n: int, path: Path) -> tuple[int, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, int) and 0 <= v < n for v in value):
        raise TablesError(f"{path}: `{what}` must be a list of class indices below {n}, got {value!r}")
    return tuple(value)


def _opt_index(value, what: str, n: int, path: Path) -> int | None:
    if value is None:
        return None
    if not isinstance(value, int) or not 0 <= value < n:
        raise TablesError(f"{path}: `{what}` must be a class index below {n}, got {value!r}")
    return value


def read_build_file(path: Path, parse, syntax_error: type[Exception], language: str, error: type[Exception]):
    """`parse(text of path)`, with a missing file or bad syntax turned into `error` with a message."""
    try:
        return parse(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: no such file; `asmc build` writes {path.name} into the build folder") from None
    except syntax_error as e:
        raise error(f"{path}: not valid {language} ({e})") from None


def load_tables(path: str | Path) -> RuntimeTables:
    """Reads and checks `runtime.json` (format `asmc-runtime/1`)."""
    path = Path(path)
    raw = read_build_file(path, json.loads, json.JSONDecodeError, "JSON", TablesError)
    fmt = raw.get("format") if isinstance(raw, dict) else None
    if not isinstance(fmt, str) or not fmt.startswith("asmc-runtime/1"):
        raise TablesError(f"{path}: format is {fmt!r}, expected asmc-runtime/1")
    items = raw.get("classes")
    if not isinstance(items, list) or not items:
        raise TablesError(f"{path}: `classes` must be a non-empty list")
    n = len(items)
    classes = []
    for i, c in enumerate(items):
        if not isinstance(c, dict) or c.get("index") != i:
            raise TablesError(f"{path}: classes[{i}] must be an object with index {i}")
        kind = c.get("kind")
        if kind not in ("correct", "error"):
            raise TablesError(f"{path}: classes[{i}].kind is {kind!r}, expected correct or error")
        classes.append(
            StateClass(
                index=i,
                state=str(c.get("state", f"C{i}")),
                kind=kind,
                name=str(c.get("name", c.get("state", i))),
                next=_ints(c.get("next"), f"classes[{i}].next", n, path),
                errors=_ints(c.get("errors"), f"classes[{i}].errors", n, path),
                return_to=_opt_index(c.get("return_to"), f"classes[{i}].return_to", n, path),
                then=_opt_index(c.get("then"), f"classes[{i}].then", n, path),
            )
        )
    start = _opt_index(raw.get("start", 0), "start", n, path)
    encoding = raw.get("prev_state_encoding", "one_hot")
    if encoding != "one_hot":
        raise TablesError(f"{path}: prev_state_encoding {encoding!r} is not supported (only one_hot)")
    return RuntimeTables(path=path, raw=raw, classes=tuple(classes), start=start or 0)


def tables_for_model(tables: RuntimeTables, imgsz: int) -> dict:
    """A copy of the tables whose `input` is the size the model was trained at.

    `asmc run` checks the model's fixed input size against `input`; a model trained at another size than the
    build's camera input would be refused with the build's own tables.
    """
    raw = json.loads(json.dumps(tables.raw))
    raw["input"] = {"width": imgsz, "height": imgsz}
    return raw
