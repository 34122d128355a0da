"""The tests' publishers in a process of their own (cr_common's test/publisher_process.py)."""
from pathlib import Path
import sys

TOOLS = str(Path(__file__).resolve().parents[2] / 'cr_common' / 'test')
if TOOLS not in sys.path:
    sys.path.insert(0, TOOLS)
