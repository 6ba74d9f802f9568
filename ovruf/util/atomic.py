"""Output files that are whole or absent: each is written to a temporary name beside it and renamed
into place only once complete, so that a full disk, a crash or Ctrl-C never leaves half a PNG, MP4,
JSON or CSV under the real name (a reader would take it for a finished result)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ovruf.errors import UserError


@contextmanager
def atomic_path(final: str | Path, what: str = "output") -> Iterator[Path]:
    """Yield a temporary path beside `final` to write to (same suffix, so that writers that go by
    it still do); on success it replaces `final`, on any error it is removed. An OSError, inside
    the block or on the rename, is a UserError naming `final`, e.g. a full disk or a read-only
    directory. A writer that fails without raising (ffmpeg) leaves an empty or missing file: that
    is an error too."""
    final = Path(final)
    tmp = final.with_name(f".{final.stem}.{os.getpid()}.partial{final.suffix}")
    try:
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp.touch()  # a read-only or full directory fails here, in our words, not in a writer's
        yield tmp
        if not tmp.is_file() or tmp.stat().st_size == 0:
            raise UserError(f"{final}: the {what} could not be written")
        os.replace(tmp, final)
    except OSError as exc:
        raise UserError(f"{final}: cannot write the {what}: {exc.strerror or exc}") from None
    finally:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        except OSError:
            pass  # the directory itself is gone or unwritable: nothing was left in it


def write_text(final: str | Path, text: str, what: str = "output") -> None:
    with atomic_path(final, what) as tmp:
        tmp.write_text(text, encoding="utf-8")
