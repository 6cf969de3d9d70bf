"""The studio page's updates: what one evaluation sends to the browser."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("bokeh", reason="Bokeh is not installed (pip install 'helirobust[studio]')")

from bokeh.document import Document  # noqa: E402
from bokeh.document.events import ColumnDataChangedEvent  # noqa: E402
from bokeh.models import ColumnDataSource  # noqa: E402

from helirobust.studio.app import _set_data  # noqa: E402


def test_a_data_update_sends_only_the_columns_that_changed():
    src = ColumnDataSource(data=dict(x=np.arange(3.0), y=np.zeros(3), label=["a", "b", "c"]))
    doc = Document()
    doc.add_root(src)
    events = []
    doc.on_change(lambda event: events.append(event))
    _set_data(src, dict(x=np.arange(3.0), y=np.ones(3), label=["a", "b", "c"]))
    assert len(events) == 1 and isinstance(events[0], ColumnDataChangedEvent) and events[0].cols == ["y"]
    assert np.array_equal(src.data["y"], np.ones(3))
    _set_data(src, dict(x=np.arange(3.0), y=np.ones(3), label=["a", "b", "c"]))  # the same values: nothing
    assert len(events) == 1
    # multi_line columns (lists of arrays) compare element by element
    lines = ColumnDataSource(data=dict(xs=[np.arange(2.0)], ys=[np.zeros(2)]))
    doc.add_root(lines)
    _set_data(lines, dict(xs=[np.arange(2.0)], ys=[np.ones(2)]))
    assert isinstance(events[-1], ColumnDataChangedEvent) and events[-1].cols == ["ys"]
    # another length (or other columns) replaces the whole data
    _set_data(src, dict(x=np.arange(4.0), y=np.ones(4), label=list("abcd")))
    assert isinstance(events[-1], ColumnDataChangedEvent) and events[-1].model is src
    assert events[-1].cols is None  # None: every column
    assert list(src.data["label"]) == list("abcd")
