"""The one pyplot set-up of the commands: the Agg backend, so no display is ever needed."""

from __future__ import annotations

from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (imported on first use: it is slow)."""
    import matplotlib  # noqa: PLC0415 (matplotlib costs a second: only the figures load it)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 (after the backend is chosen)

    return plt
