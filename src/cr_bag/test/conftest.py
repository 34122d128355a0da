"""The recorder tests' tooling (publisher_process.py, streams.py) is imported from here."""
from pathlib import Path
import sys

if str(Path(__file__).parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).parent))
