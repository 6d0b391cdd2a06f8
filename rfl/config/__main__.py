"""``python -m rfl.config``: print the configuration reference (``docs/config.md``)."""

from __future__ import annotations

from rfl.config.docs import reference_markdown

print(reference_markdown(), end="")
