"""A graph of attrs objects pickled by columns (gearsim.columns), as the description cache
keeps fmpy's model description: what loads is the same graph, field by field, with shared and
cyclic references kept; what the columns cannot hold is refused, not mangled."""

from __future__ import annotations

import pickle

import attrs
import pytest
from fmpy import read_model_description

from gearfmu import fmu_path

from gearsim import columns


def _same_graph(a, b, seen: dict[int, object]) -> None:
    """``b`` is ``a`` rebuilt: the same classes and values everywhere, and an object reached
    twice in ``a`` is one object in ``b`` too."""
    if attrs.has(type(a)):
        assert type(b) is type(a)
        if id(a) in seen:
            assert seen[id(a)] is b
            return
        seen[id(a)] = b
        assert b is not a
        for f in attrs.fields(type(a)):
            _same_graph(getattr(a, f.name), getattr(b, f.name), seen)
    elif isinstance(a, (list, tuple)):
        assert type(b) is type(a) and len(b) == len(a)
        for x, y in zip(a, b):
            _same_graph(x, y, seen)
    elif isinstance(a, dict):
        assert type(b) is dict and list(b) == list(a)
        for k in a:
            _same_graph(a[k], b[k], seen)
    else:
        assert type(b) is type(a) and b == a


@attrs.define(eq=False)
class Node:
    name: str = "n"
    weight: float = 1.0
    parent: "Node | None" = None
    children: list = attrs.field(factory=list)
    pair: tuple = ()
    by_name: dict = attrs.field(factory=dict)
    plain: list = attrs.field(factory=list)


def test_the_model_description_loads_as_parsed():
    md = read_model_description(str(fmu_path()))
    loaded = columns.loads(columns.dumps(md))
    seen: dict[int, object] = {}
    _same_graph(md, loaded, seen)
    assert len(seen) > 10_000  # every variable and unknown, not just the top
    # An unknown's variable is the variable of the list, not a copy.
    names = {v.name: v for v in loaded.modelVariables}
    assert all(names[u.variable.name] is u.variable for u in loaded.outputs)


def test_shared_and_cyclic_references_and_mixed_containers_survive():
    root = Node("root")
    a, b = Node("a", 2.5, root), Node("b", -0.0, root)
    root.children = [a, b, a]
    root.pair = (b, "text", 3)
    root.by_name = {"a": a, "none": None}
    root.plain = [1, [2, 3], {"x": 4}]
    a.children = [root]  # a cycle
    b.by_name = {"self": b}
    loaded = columns.loads(columns.dumps(root))
    _same_graph(root, loaded, {})
    assert loaded.children[0] is loaded.children[2] is loaded.by_name["a"]
    assert loaded.children[0].children[0] is loaded
    assert loaded.children[1].by_name["self"] is loaded.children[1]


@pytest.mark.parametrize("bad", [
    lambda: Node(plain=[[Node()]]),        # an object two containers deep
    lambda: Node(plain={Node(): 1}),       # an object as a key
    lambda: Node(plain={Node()}),          # a set of objects
])
def test_what_the_columns_cannot_hold_is_refused(bad):
    with pytest.raises(TypeError):
        columns.dumps(bad())


def test_another_pickle_is_not_taken_for_columns():
    with pytest.raises(ValueError):
        columns.loads(pickle.dumps(Node()))
    with pytest.raises(TypeError):
        columns.dumps([Node()])  # the root must be an attrs object
