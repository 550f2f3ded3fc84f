"""A graph of ``attrs`` objects pickled column by column, for loading it fast.

pickle restores an ``attrs`` class with slots through its ``__setstate__``, a Python loop over
the fields of each object: fmpy's description of CombiningGear (5 781 variables, 10 952
unknowns, some 16 800 objects of 5–39 fields) took 0.145–0.155 s to load that way on a 2 GHz
Zen, the largest part of a command's start-up after the imports. :func:`dumps` writes the
objects of each class together, one column per field, and :func:`loads` makes the objects
with ``object.__new__`` and sets each column with ``map(setattr, ...)``: the loops run in C
(0.054–0.060 s for that description). References between the objects are kept as positions,
so shared objects stay shared (an unknown's ``variable`` is the variable of the list).

Supported values: ``attrs`` objects, and lists, tuples and dicts of them or of anything else
pickle handles that contains no ``attrs`` object; anything else (a set of them, a nested
container) raises :class:`TypeError` in :func:`dumps`, and the caller pickles the usual way.
"""

from __future__ import annotations

import itertools
import pickle
from typing import Any

__all__ = ["dumps", "loads"]

#: The format's name and version, the first item of the pickle (:func:`loads` checks it).
FORMAT = "gearsim.columns 1"

# The ways a field's column is written: the values themselves; positions of objects (None
# as the position past the last object); values with some entries replaced.
_PLAIN, _REFS, _FIXED = 0, 1, 2
# Replaced entries: one object; a list, tuple or dict whose items are objects or plain.
_ONE, _LIST, _TUPLE, _DICT = 0, 1, 2, 3


#: Values that are neither ``attrs`` objects nor containers (the most of them: a quick test).
_SCALARS = frozenset((str, int, float, bool, type(None), bytes))


def _is_attrs(value: Any) -> bool:
    return hasattr(type(value), "__attrs_attrs__")


def _fields(cls: type, known: dict[type, list[str]]) -> list[str]:
    """The field names of ``cls``, remembered in ``known``."""
    names = known.get(cls)
    if names is None:
        names = known[cls] = [f.name for f in cls.__attrs_attrs__]
    return names


def _has_objects(value: Any) -> bool:
    """Whether ``value`` is or contains an ``attrs`` object one level down (deeper: refused)."""
    if type(value) in _SCALARS:
        return False
    if _is_attrs(value):
        return True
    if isinstance(value, (list, tuple)):
        items = value
    elif isinstance(value, dict):
        items = list(value.values())
        if any(_is_attrs(k) for k in value):
            raise TypeError("an attrs object as a dict key")
    elif isinstance(value, (set, frozenset)):
        if any(_is_attrs(v) for v in value):
            raise TypeError("a set of attrs objects")
        return False
    else:
        return False
    found = False
    for item in items:
        if _is_attrs(item):
            found = True
        elif isinstance(item, (list, tuple, dict, set, frozenset)) and _deep(item):
            raise TypeError("attrs objects nested two containers deep")
    return found


def _deep(value: Any) -> bool:
    """Whether a container holds an ``attrs`` object at any depth."""
    if _is_attrs(value):
        return True
    if isinstance(value, dict):
        return any(_deep(v) or _deep(k) for k, v in value.items())
    if isinstance(value, (list, tuple, set, frozenset)):
        return any(_deep(v) for v in value)
    return False


def dumps(root: Any) -> bytes:
    """The graph of ``attrs`` objects reachable from ``root`` (an ``attrs`` object), pickled
    by columns; :class:`TypeError` for values it does not support (module docstring)."""
    if not _is_attrs(root):
        raise TypeError("the root is not an attrs object")
    objects: list[Any] = []
    position: dict[int, int] = {}
    known: dict[type, list[str]] = {}

    def add(obj: Any) -> None:
        if id(obj) not in position:
            position[id(obj)] = len(objects)
            objects.append(obj)

    add(root)
    i = 0
    while i < len(objects):  # breadth first: every object reachable through a field
        obj = objects[i]
        for name in _fields(type(obj), known):
            value = getattr(obj, name)
            if _has_objects(value):
                if _is_attrs(value):
                    add(value)
                else:
                    for item in (value.values() if isinstance(value, dict) else value):
                        if _is_attrs(item):
                            add(item)
        i += 1
    none = len(objects)

    def ref(item: Any) -> Any:
        return (True, position[id(item)]) if _is_attrs(item) else (False, item)

    classes: dict[type, list[int]] = {}
    for p, obj in enumerate(objects):
        classes.setdefault(type(obj), []).append(p)
    table = []
    for cls, members in classes.items():
        columns = []
        for name in _fields(cls, known):
            values = [getattr(objects[p], name) for p in members]
            marked = [_has_objects(v) for v in values]
            if not any(marked):
                columns.append((name, _PLAIN, values))
            elif all(v is None or _is_attrs(v) for v in values):
                columns.append((name, _REFS, [none if v is None else position[id(v)]
                                              for v in values]))
            else:
                fixes = []
                for j, (v, m) in enumerate(zip(values, marked)):
                    if not m:
                        continue
                    values[j] = None
                    if _is_attrs(v):
                        fixes.append((j, _ONE, position[id(v)]))
                    elif isinstance(v, dict):
                        fixes.append((j, _DICT, [(k, ref(x)) for k, x in v.items()]))
                    else:
                        fixes.append((j, _LIST if isinstance(v, list) else _TUPLE,
                                      [ref(x) for x in v]))
                columns.append((name, _FIXED, (values, fixes)))
        table.append((cls, members, columns))
    return pickle.dumps((FORMAT, len(objects), table), protocol=pickle.HIGHEST_PROTOCOL)


def loads(data: bytes) -> Any:
    """The root object of :func:`dumps`' ``data`` (ValueError for another format)."""
    head = pickle.loads(data)
    if not (isinstance(head, tuple) and len(head) == 3 and head[0] == FORMAT):
        raise ValueError("not a gearsim.columns pickle")
    _, count, table = head
    objects: list[Any] = [None] * (count + 1)  # the last: None, for the reference columns
    made = []
    for cls, members, _ in table:
        new = list(map(object.__new__, itertools.repeat(cls, len(members))))
        for p, obj in zip(members, new):
            objects[p] = obj
        made.append(new)

    def item(pair: tuple[bool, Any]) -> Any:
        return objects[pair[1]] if pair[0] else pair[1]

    for (cls, _, columns), new in zip(table, made):
        for name, kind, payload in columns:
            if kind == _PLAIN:
                values = payload
            elif kind == _REFS:
                values = list(map(objects.__getitem__, payload))
            else:
                values, fixes = payload
                for j, how, what in fixes:
                    if how == _ONE:
                        values[j] = objects[what]
                    elif how == _DICT:
                        values[j] = {k: item(x) for k, x in what}
                    elif how == _LIST:
                        values[j] = [item(x) for x in what]
                    else:
                        values[j] = tuple(item(x) for x in what)
            # In C: the objects' field `name` from the column (one setattr per object).
            list(map(setattr, new, itertools.repeat(name), values))
    return objects[0]
