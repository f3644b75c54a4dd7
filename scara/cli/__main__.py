"""``python -m scara.cli``: the ``scara`` command, as :func:`scara.cli.entry` runs it."""

from __future__ import annotations

if __name__ == "__main__":
    from scara.cli import entry

    entry()
