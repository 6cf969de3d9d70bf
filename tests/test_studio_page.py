"""The studio page's updates: what one evaluation sends to the browser."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("bokeh", reason="Bokeh is not installed (pip install 'helirobust[studio]')")

from bokeh.document import Document  # noqa: E402
from bokeh.document.events import ColumnDataChangedEvent  # noqa: E402
from bokeh.models import ColumnDataSource  # noqa: E402

from helirobust.studio.plot_data import set_data  # noqa: E402


def test_a_data_update_sends_only_the_columns_that_changed():
    src = ColumnDataSource(data=dict(x=np.arange(3.0), y=np.zeros(3), label=["a", "b", "c"]))
    doc = Document()
    doc.add_root(src)
    events = []
    doc.on_change(lambda event: events.append(event))
    set_data(src, dict(x=np.arange(3.0), y=np.ones(3), label=["a", "b", "c"]))
    assert len(events) == 1 and isinstance(events[0], ColumnDataChangedEvent) and events[0].cols == ["y"]
    assert np.array_equal(src.data["y"], np.ones(3))
    set_data(src, dict(x=np.arange(3.0), y=np.ones(3), label=["a", "b", "c"]))  # the same values: nothing
    assert len(events) == 1
    # multi_line columns (lists of arrays) compare element by element
    lines = ColumnDataSource(data=dict(xs=[np.arange(2.0)], ys=[np.zeros(2)]))
    doc.add_root(lines)
    set_data(lines, dict(xs=[np.arange(2.0)], ys=[np.ones(2)]))
    assert isinstance(events[-1], ColumnDataChangedEvent) and events[-1].cols == ["ys"]
    # another length (or other columns) replaces the whole data
    set_data(src, dict(x=np.arange(4.0), y=np.ones(4), label=list("abcd")))
    assert isinstance(events[-1], ColumnDataChangedEvent) and events[-1].model is src
    assert events[-1].cols is None  # None: every column
    assert list(src.data["label"]) == list("abcd")


class _Socket:
    def __init__(self):
        self.sent = []

    def send_message(self, msg):
        self.sent.append(msg)
        return None


class _Connection:
    def __init__(self):
        from bokeh.protocol import Protocol

        self.protocol = Protocol()
        self._socket = _Socket()

    def send_patch_document(self, event):  # as bokeh.server.connection.ServerConnection sends one change
        return self._socket.send_message(self.protocol.create("PATCH-DOC", [event]))


class _Context:
    def __init__(self, session):
        self.session = session


def _served_document():
    """A document with a real Bokeh ServerSession in its context, one subscribed connection that records what it
    is sent, inside the session's document lock (pending writes open), as a callback of the server runs."""
    import weakref

    from bokeh.server.session import ServerSession

    doc = Document()
    session = ServerSession("test-session", doc, io_loop=None)
    conn = _Connection()
    session._subscribed_connections.add(conn)
    session._pending_writes = []
    ctx = _Context(session)
    doc._session_context = weakref.ref(ctx)
    return doc, conn, ctx


def test_one_patch_sends_every_change_of_the_block_as_one_message():
    from helirobust.studio.patch import one_patch

    doc, conn, _ctx = _served_document()
    a = ColumnDataSource(data=dict(y=np.zeros(3)))
    b = ColumnDataSource(data=dict(y=np.zeros(2)))
    doc.add_root(a)
    doc.add_root(b)
    seen = []
    a.on_change("tags", lambda attr, old, new: seen.append(new))
    conn._socket.sent.clear()
    set_data(a, dict(y=np.ones(3)))  # outside a block: a message of its own, as Bokeh sends it
    assert [m.msgtype for m in conn._socket.sent] == ["PATCH-DOC"]
    conn._socket.sent.clear()
    with one_patch(doc):
        set_data(a, dict(y=np.full(3, 2.0)))
        with one_patch(doc):  # an inner block sends nothing of its own
            set_data(b, dict(y=np.ones(2)))
            a.tags = ["first"]
        a.tags = ["second"]  # the same property again: combined
        assert conn._socket.sent == [] and seen == []
    assert len(conn._socket.sent) == 1
    events = conn._socket.sent[0].content["events"]
    assert len(events) == 3 and [e["kind"] for e in events] == ["ColumnDataChanged", "ColumnDataChanged",
                                                                "ModelChanged"]
    assert events[2]["new"] == ["second"]
    assert seen == [["second"]]  # the Python callbacks still run
    assert np.array_equal(a.data["y"], np.full(3, 2.0)) and np.array_equal(b.data["y"], np.ones(2))


def test_one_patch_outside_a_server_is_a_held_document():
    from helirobust.studio.patch import one_patch

    doc = Document()
    src = ColumnDataSource(data=dict(y=np.zeros(3)))
    doc.add_root(src)
    events = []
    doc.on_change(lambda event: events.append(event))
    with one_patch(doc):
        set_data(src, dict(y=np.ones(3)))
        assert events == []
    assert len(events) == 1 and doc.callbacks.hold_value is None


def test_a_range_is_kept_while_the_data_fill_most_of_it():
    from bokeh.models import Range1d

    from helirobust.studio.plot_data import fit_range

    r = Range1d(0.0, 1.0)
    fit_range(r, [np.array([0.0, 1.0])])  # padded by 5 % and rounded out to 0.1: -0.1 .. 1.1
    assert (r.start, r.end) == pytest.approx((-0.1, 1.1))
    fit_range(r, [np.array([0.02, 0.97])])  # inside and filling most of it: kept, the tick labels too
    assert (r.start, r.end) == pytest.approx((-0.1, 1.1))
    fit_range(r, [np.array([0.0, 0.1])])  # fills a tenth of it: refitted
    assert (r.start, r.end) == pytest.approx((-0.01, 0.11))
    fit_range(r, [np.array([0.0, 2.0, np.inf, np.nan])])  # left it: refitted; non-finite values ignored
    assert (r.start, r.end) == pytest.approx((-0.1, 2.1))
    log = Range1d(1.0, 10.0)
    fit_range(log, [np.array([1e-3, 2.0, 0.0])], log=True)  # half decades; zero ignored on a log axis
    assert (log.start, log.end) == pytest.approx((10 ** -3.5, 10 ** 0.5))
    fit_range(log, [np.zeros(0)])  # nothing to fit: kept
    assert (log.start, log.end) == pytest.approx((10 ** -3.5, 10 ** 0.5))
