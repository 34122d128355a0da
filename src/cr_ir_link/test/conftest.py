"""The tests' tooling: the IR channel (ir_channel.py, here) and the publishers in a process of
their own (cr_common's test/publisher_process.py).
"""
from pathlib import Path
import sys

HERE = Path(__file__).resolve().parent
for folder in (HERE, HERE.parents[1] / 'cr_common' / 'test'):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
