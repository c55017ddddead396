"""Names that become file names (maps, object ids in picture and probe folder names):
letters, digits, '_', '-', '.', at most 64 characters, starting with a letter or digit,
so no name reaches outside its folder ('..', '/', NUL) or hides as a dot file."""

from __future__ import annotations

import re

NAME_RULE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")
RULE_TEXT = "1-64 letters, digits, '_', '-' or '.', starting with a letter or digit"


def is_file_name(name: str) -> bool:
    """Whether ``name`` keeps to :data:`NAME_RULE` (and so is safe as a file name)."""
    return isinstance(name, str) and NAME_RULE.fullmatch(name) is not None
