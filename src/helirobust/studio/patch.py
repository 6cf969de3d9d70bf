"""One patch message per page update: the changes a block of code makes to a Bokeh document, sent together.

Bokeh's server sends every change of a document as a PATCH-DOC message of its own, also the changes collected
by ``Document.hold`` (``unhold`` replays them one by one). One studio update changes about sixteen properties
(gamma, the status line, each plot's data source, the margin table); sent one by one, BokehJS applies each
message in a task of its own, lays the page out after each, and paints the plots as the messages arrive, so
the last plot's data reached the page 100-400 ms after the first (measured with
:mod:`helirobust.studio.round_trip`). A PATCH-DOC message carries a list of events, which BokehJS applies in
one go (the Bokeh protocol, ``bokeh.protocol.messages.patch_doc``), so :func:`one_patch` sends them in one.

It uses the server session of the document's public context (``doc.session_context.session``) and three of
the session's internals: its subscribed connections, the writes pending in the callback that holds the
document lock, and the connection whose patch is being applied (whose own changes are not echoed back). Panel
does the same for the same reason (``panel.io.document.unlocked``). Where any of them is missing (a document
outside a server session, a callback outside the document lock, a Bokeh that changed them), it falls back to
``Document.hold``: the same changes, a message each.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

__all__ = ["one_patch"]


@contextmanager
def one_patch(doc) -> Iterator[None]:
    """Send every change made to ``doc`` inside the block to each page as one PATCH-DOC message.

    Changes to the same property are combined (``Document.hold("combine")``), Python callbacks of the changed
    models run as usual, and a block inside another block sends nothing of its own: the outer block sends all.
    """
    if doc.callbacks.hold_value is not None:
        yield
        return
    doc.hold("combine")
    try:
        yield
    finally:
        _release(doc)


def _release(doc) -> None:
    session = getattr(getattr(doc, "session_context", None), "session", None)
    connections = getattr(session, "_subscribed_connections", None)
    pending = getattr(session, "_pending_writes", None)
    if connections is None or pending is None or not hasattr(session, "_document_patched"):
        doc.unhold()
        return
    events: list = []
    session._document_patched = events.append  # collect what unhold dispatches to the session
    try:
        doc.unhold()
    finally:
        del session._document_patched
    echo_to = getattr(session, "_current_patch_connection", None)
    for connection in connections:
        mine = [e for e in events if not (e.setter is session and connection is echo_to)]
        if mine:
            pending.append(connection._socket.send_message(connection.protocol.create("PATCH-DOC", mine)))
