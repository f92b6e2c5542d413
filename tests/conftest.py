"""What every test shares: the bytecode of the suite's processes is cached, outside the tree.

Most integration tests start role processes, and each one imports the package. Where
PYTHONDONTWRITEBYTECODE is set (it is on some CI machines) every such process compiles the package
again, and pytest rewrites every test module again in each worker: a large share of the suite's
time. The cache goes under the temporary folder (PYTHONPYCACHEPREFIX), not beside the sources.
"""

import os
import sys
import tempfile
from pathlib import Path

os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
os.environ.setdefault("PYTHONPYCACHEPREFIX", str(Path(tempfile.gettempdir()) / "etc-cosim-pyc"))
sys.dont_write_bytecode = False
sys.pycache_prefix = os.environ["PYTHONPYCACHEPREFIX"]
