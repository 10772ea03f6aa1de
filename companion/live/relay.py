"""Campaign workers' live messages, carried to the main process's view through a queue."""

from __future__ import annotations

import multiprocessing
import queue
import threading
from collections.abc import Iterator
from contextlib import contextmanager

from companion.live.messages import ViewMessage, ViewSink

QUEUE_SIZE = 64  # a view that falls behind loses messages, never stalls a worker


class QueueSink:
    """A worker's sink: messages into the queue, dropped when it is full."""

    def __init__(self, messages: multiprocessing.Queue[ViewMessage]) -> None:
        self._messages = messages

    def publish(self, message: ViewMessage) -> None:
        try:
            self._messages.put_nowait(message)
        except queue.Full:
            pass

    def watched(self) -> bool:
        return True  # the page is another process's to see: always make the frames


@contextmanager
def relayed(context: multiprocessing.context.BaseContext,
            sink: ViewSink) -> Iterator[multiprocessing.Queue[ViewMessage]]:
    """A queue whose messages a thread of this process hands to ``sink`` until exit."""
    messages = context.Queue(QUEUE_SIZE)
    done = threading.Event()

    def pump() -> None:
        while not done.is_set():
            try:
                sink.publish(messages.get(timeout=0.2))
            except queue.Empty:
                continue

    thread = threading.Thread(target=pump, name="live-relay", daemon=True)
    thread.start()
    try:
        yield messages
    finally:
        done.set()
        thread.join(timeout=1.0)
        messages.close()
        messages.cancel_join_thread()
