"""The verdicts' names, their order and the run commands' exit codes (fleet/verdict.py judges a run).

Apart from the judging so that the command lines that only need the codes (``fleet --help``, ``fleet
stress``'s and ``fleet study``'s tallies) load no numpy.
"""

from __future__ import annotations

OK, UNSAFE, DIVERGED, INCOMPLETE = "ok", "unsafe", "diverged", "incomplete"
VERDICTS = (OK, UNSAFE, DIVERGED, INCOMPLETE)  # from best to worst
EXIT_CODES = {OK: 0, UNSAFE: 1, DIVERGED: 3, INCOMPLETE: 4}  # 2 stays a bad argument or file, 130 Ctrl-C


def worst_of(verdicts: list[str]) -> str:
    return max(verdicts, key=VERDICTS.index, default=OK)
