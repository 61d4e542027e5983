"""The code block a docs page marks as a tested recipe, run as written (check_numpy_recipe.py,
check_table_export.py)."""
import re
import sys


def recipe(docs_path, marker, name, max_lines=10):
    """Executes the first ```python block after `marker` in `docs_path` and returns its function
    `name` and the block's non-blank line count; exits with FAIL when the marker is missing or the
    block is longer than `max_lines`."""
    text = open(docs_path, encoding="utf-8").read()
    at = text.find(marker)
    if at < 0:
        sys.exit(f"FAIL: {docs_path} has no {marker}")
    code = re.search(r"```python\n(.*?)```", text[at:], re.S).group(1)
    lines = [l for l in code.splitlines() if l.strip()]
    if len(lines) > max_lines:
        sys.exit(f"FAIL: the {name} block has {len(lines)} lines, more than {max_lines}")
    scope = {}
    exec(code, scope)
    return scope[name], len(lines)
