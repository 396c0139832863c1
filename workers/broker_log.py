"""A broker outage in the worker's log: one WARNING when it starts, an INFO when it ends.

Celery logs every failed reconnect attempt as an ERROR ("consumer: Cannot connect to ...",
every few seconds for as long as Redis is down), and warns that it will cancel running tasks
on a connection loss by default in Celery 6. An outage is a fault the worker rides out (its
missions are in the database, see the README's "Never lost, never run twice, never stalled"),
not an error: Celery's "Connection to broker lost" WARNING (or, when the broker is down at
start-up, the first failed attempt, as a WARNING) is the outage's one line, the failed attempts
after it are left out, and Celery's own "Connected to ..." INFO says that it is over. The cancel
behaviour is set explicitly (``worker_cancel_long_running_tasks_on_connection_loss``, see
app/services/queue.py), so its warning says nothing here.
"""

from __future__ import annotations

import logging
import warnings
from typing import Any

from celery.exceptions import CPendingDeprecationWarning
from celery.signals import worker_ready

_CONSUMER_LOGGER = "celery.worker.consumer.consumer"
_CONNECTION_LOGGER = "celery.worker.consumer.connection"
_CANNOT_CONNECT = "consumer: Cannot connect to"
_CONNECTION_LOST = "consumer: Connection to broker lost"


class BrokerOutageLog(logging.Filter):
    """On Celery's consumer and connection loggers: one WARNING per outage (see the module)."""

    def __init__(self) -> None:
        super().__init__()
        self._down = False

    def filter(self, record: logging.LogRecord) -> bool:
        message = str(record.msg)
        if record.name == _CONNECTION_LOGGER:
            if message.startswith("Connected to"):
                self._down = False
            return True
        if message.startswith(_CONNECTION_LOST):  # Celery's own WARNING, without traceback
            self._down = True
            return True
        if not message.startswith(_CANNOT_CONNECT):
            return True
        if self._down:
            return False
        self._down = True
        record.levelno, record.levelname = logging.WARNING, "WARNING"
        record.msg = "consumer: the broker cannot be reached (%s: %s); reconnecting until it is back"
        record.args = (record.args[0], record.args[1]) if isinstance(record.args, tuple) else record.args
        record.exc_info = record.exc_text = None
        return True


def install() -> None:
    """Attach the filter (at import of the Celery app); the warning is silenced once the worker
    is up, after Celery's logging set-up has turned all its deprecation warnings on."""
    outage = BrokerOutageLog()
    for name in (_CONSUMER_LOGGER, _CONNECTION_LOGGER):
        logging.getLogger(name).addFilter(outage)
    worker_ready.connect(_ignore_cancel_warning, weak=False)


def _ignore_cancel_warning(**_: Any) -> None:
    warnings.filterwarnings(
        "ignore", category=CPendingDeprecationWarning, message=r"(?s).*worker_cancel_long_running_tasks"
    )
