#!/usr/bin/env python3
"""atheris fuzz target for the evaluation's GRID .align reader (eval/evaluate.py parse_align):
any bytes either parse into (start, end, word) words with 0 <= start <= end, or raise
AlignError; anything else (another exception, a crash) is a bug.

    pip install atheris && python3 eval/fuzz/fuzz_align.py -max_total_time=300
"""

import importlib.util
import os
import sys

import atheris

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("evaluate", os.path.join(HERE, "..", "evaluate.py"))
ev = importlib.util.module_from_spec(spec)
spec.loader.exec_module(ev)
ev.parse_align = atheris.instrument_func(ev.parse_align)


def test_one(data):
    text = data.decode("utf-8", errors="replace")
    try:
        words = ev.parse_align(text)
    except ev.AlignError:
        return
    for s, e, w in words:
        assert 0 <= s <= e and w and w not in ev.SKIP_WORDS, (s, e, w)


atheris.Setup(sys.argv, test_one)
atheris.Fuzz()
