"""``drop_product_tips()``: no "💡 Tip: ... try installing litlogger/litmodels" lines from Lightning in our logs.

Lightning prints them through ``rank_zero_info`` (its logger and callback connectors) and has no setting for them,
so a filter on that logger drops exactly the messages that start with the tip marker; every other message
(warnings a user can act on, the model summary, GPU availability) passes. No Lightning import: the CLI installs
it before any subcommand loads Lightning.
"""
from __future__ import annotations

import logging

#: the loggers Lightning's ``rank_zero_info`` writes through (the last of the two imported is the one in use)
RANK_ZERO_LOGGERS = ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero")
TIP_PREFIX = "💡 Tip:"


class DropTips(logging.Filter):
    """Drops a record whose message starts with ``TIP_PREFIX``."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(TIP_PREFIX)


def drop_product_tips() -> None:
    """Install the filter on Lightning's rank-zero loggers (once; calling again changes nothing)."""
    for name in RANK_ZERO_LOGGERS:
        log = logging.getLogger(name)
        if not any(isinstance(f, DropTips) for f in log.filters):
            log.addFilter(DropTips())
