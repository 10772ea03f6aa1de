"""The live view of a landing (``land --view``, ``campaign --view``; docs/recording.md).

Three parts, one job each:

- :class:`LiveFeed` (feed.py), in the trial's process: the session hands it the newest frame
  and cycle numbers without waiting; its own thread publishes them at most ``rate_hz``, the
  frame as a JPEG with the detector's overlay;
- :class:`LiveState` (state.py): what the page shows, fed by those messages, from this process
  or from campaign workers through a queue;
- :class:`LiveServer` (server.py): the local web page and its two endpoints.
"""

from companion.live.feed import LiveFeed
from companion.live.messages import LiveSample, PadView, ViewMessage, ViewSink
from companion.live.server import LiveServer, parse_view_address
from companion.live.state import LiveState

__all__ = ["LiveFeed", "LiveSample", "LiveServer", "LiveState", "PadView", "ViewMessage",
           "ViewSink", "parse_view_address"]
