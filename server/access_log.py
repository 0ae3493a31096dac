"""The access log without secrets: query strings are replaced by `?[redacted]`.

The event-stream routes accept `?token=` (browsers cannot set headers on an EventSource or
a WebSocket), and uvicorn's access log writes the full path. `redact_access_log()` installs a
filter on the `uvicorn.access` logger that rewrites the path argument of every record.
"""

from __future__ import annotations

import logging

REDACTED = "?[redacted]"


class RedactQueryFilter(logging.Filter):
    """Drop the query string from uvicorn access-log records (args: client, method, path,
    http version, status)."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str):
            path = args[2]
            if "?" in path:
                record.args = (*args[:2], path.split("?", 1)[0] + REDACTED, *args[3:])
        return True


def redact_access_log(logger_name: str = "uvicorn.access") -> None:
    """Install the filter once on the access logger."""
    logger = logging.getLogger(logger_name)
    if not any(isinstance(f, RedactQueryFilter) for f in logger.filters):
        logger.addFilter(RedactQueryFilter())
