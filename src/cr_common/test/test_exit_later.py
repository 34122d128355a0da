"""exit_later: a process whose main thread hangs in a C call holding the GIL still ends, with
the exit code it was given (what a node's teardown guard needs: cr_common.node.run).
"""
import subprocess
import sys
import time

HANG = """
import ctypes, ctypes.util, sys
from cr_common.processes import exit_later
exit_later(0.3, int(sys.argv[1]))
ctypes.PyDLL(ctypes.util.find_library('c')).sleep(30)   # PyDLL: the GIL stays held
print('not reached')
"""


def test_a_hang_that_holds_the_gil_ends_with_the_given_code():
    for code in (0, 3):
        t0 = time.monotonic()
        out = subprocess.run([sys.executable, '-c', HANG, str(code)], capture_output=True,
                             text=True, timeout=25)
        assert out.returncode == code, out.stderr
        assert 'not reached' not in out.stdout
        assert time.monotonic() - t0 < 20
