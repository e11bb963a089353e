"""One cold diffractio RS call, as a user runs it from the shell: start Python, import numpy and
diffractio, build the complex-source-point beam of peer_diffractio.py on an n x n grid, propagate
it once by RS. Timed from outside (scripts/compare_diffractio.sh) against one `nlos propagate`.

    python scripts/peer_diffractio_cold.py N
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np  # noqa: E402
from diffractio.scalar_fields_XY import Scalar_field_XY  # noqa: E402

from peer_diffractio import D, DX, LAMBDA, csp_beam  # noqa: E402

n = int(sys.argv[1])
x = np.linspace(-(n - 1) / 2 * DX, (n - 1) / 2 * DX, n)
field = Scalar_field_XY(x, x, LAMBDA)
field.u = csp_beam(field.X, field.Y, 0.0)
out = field.RS(z=D, verbose=False)
assert out.u.shape == (n, n)
