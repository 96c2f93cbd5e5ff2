"""The BDF of flnn_sym/csim (bdf.c) on standard stiff problems: Robertson's kinetics, van der
Pol's oscillator at mu = 1e3 and HIRES, each against a reference computed independently in the
test (SciPy's LSODA at rtol 1e-12, itself checked against CasADi's CVODES at 1e-12), with the
error shrinking as the tolerance does.

bdf.c is compiled with a small C driver (tests/data/stiff_driver.c: the right-hand sides and
exact Jacobians as C callbacks) into a shared library loaded with ctypes."""

import ctypes
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from tolerances import STIFF_GLOBAL_FACTOR, STIFF_REFERENCE_RTOL, STIFF_SHRINK_FACTOR

from flnn_sym.simulation.csim import STRICT_CFLAGS, Status

DRIVER = Path(__file__).parent / "data" / "stiff_driver.c"
TOLERANCES = (1e-4, 1e-6, 1e-8)


def robertson(y, k1=0.04):
    return [-k1 * y[0] + 1e4 * y[1] * y[2],
            k1 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] ** 2,
            3e7 * y[1] ** 2]


def van_der_pol(y, eps=1e-6):
    """mu = 1e3 in the time scale t / mu: eps = 1 / mu^2."""
    return [y[1], ((1 - y[0] ** 2) * y[1] - y[0]) / eps]


def hires(y):
    return [-1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007,
            1.71 * y[0] - 8.75 * y[1],
            -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4],
            8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3],
            -1.745 * y[4] + 0.43 * y[5] + 0.43 * y[6],
            -280 * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6],
            280 * y[5] * y[7] - 1.81 * y[6],
            -280 * y[5] * y[7] + 1.81 * y[6]]


# name: (driver's problem number, f, y0, output times, atol / rtol)
PROBLEMS = {
    # 0 ... 4e4: the fast transient, then eleven decades of time-scale separation
    "robertson": (0, robertson, [1.0, 0.0, 0.0], [0.4, 4.0, 40.0, 400.0, 4e3, 4e4], 1e-6),
    # two periods of relaxation, sampled on the slow branches (jumps near 0.81 and 1.61)
    "van_der_pol": (1, van_der_pol, [2.0, 0.0], [0.2, 0.4, 0.6, 1.0, 1.2, 1.4, 1.8, 2.0], 1.0),
    "hires": (2, hires, [1.0, 0, 0, 0, 0, 0, 0, 0.0057], [1.0, 5.0, 20.0, 100.0, 321.8122],
              1e-3),
}


@pytest.fixture(scope="module")
def stiff_library(tmp_path_factory):
    """bdf.c and the driver, compiled with the package's strict flags."""
    directory = tmp_path_factory.mktemp("bdf_stiff")
    source = resources.files("flnn_sym.simulation.csim")
    for name in ("bdf.c", "bdf.h"):
        (directory / name).write_text(source.joinpath(name).read_text())
    library = directory / "stiff.so"
    proc = subprocess.run([shutil.which("gcc"), *STRICT_CFLAGS, "-fPIC", "-shared", "-I",
                           str(directory), "-o", str(library), str(DRIVER),
                           str(directory / "bdf.c"), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lib = ctypes.CDLL(str(library))
    lib.stiff_run.restype = ctypes.c_int
    lib.stiff_run.argtypes = (ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                              ctypes.c_double, ctypes.c_long, *(ctypes.c_void_p,) * 4)
    return lib


def run_bdf(lib, name, rtol, scale=1.0):
    """The BDF's states at the output times (samples x n), its status and counters."""
    problem, _, y0, times, atol_factor = PROBLEMS[name]
    grid = np.array([0.0, *times])
    y0 = np.array(y0, dtype=float)
    out = np.full((grid.size, y0.size), np.nan)
    counters = np.zeros(8, dtype=np.int64)
    status = lib.stiff_run(problem, y0.size, scale, rtol, rtol * atol_factor, grid.size,
                           grid.ctypes.data, y0.ctypes.data, out.ctypes.data,
                           counters.ctypes.data)
    return Status(status), out[1:], counters


def _lsoda(name, rtol):
    _, f, y0, times, atol_factor = PROBLEMS[name]
    sol = solve_ivp(lambda t, y: f(y), (0.0, times[-1]), y0, method="LSODA", rtol=rtol,
                    atol=rtol * atol_factor, t_eval=times)
    assert sol.success, sol.message
    return sol.y.T


def _cvodes(name, rtol):
    _, f, y0, times, atol_factor = PROBLEMS[name]
    y = ca.SX.sym("y", len(y0))
    ode = ca.vertcat(*f([y[i] for i in range(len(y0))]))
    integrator = ca.integrator("reference", "cvodes", {"x": y, "ode": ode}, 0.0, times,
                               {"reltol": rtol, "abstol": rtol * atol_factor,
                                "max_num_steps": 10**6})
    return np.array(integrator(x0=y0)["xf"]).T


def relative_error(y, reference):
    """Largest |y − reference| over samples and states, each state relative to its largest
    magnitude in the reference."""
    return float((np.abs(y - reference) / np.abs(reference).max(axis=0)).max())


@pytest.fixture(scope="module")
def references():
    """LSODA at rtol 1e-12 per problem, checked against CVODES at 1e-12."""
    out = {}
    for name in PROBLEMS:
        lsoda, cvodes = _lsoda(name, 1e-12), _cvodes(name, 1e-12)
        assert relative_error(lsoda, cvodes) <= STIFF_REFERENCE_RTOL, name
        out[name] = lsoda
    return out


@pytest.mark.needs("gcc")
@pytest.mark.parametrize("name", PROBLEMS)
def test_error_shrinks_with_the_tolerance(stiff_library, references, name):
    errors = []
    for rtol in TOLERANCES:
        status, y, counters = run_bdf(stiff_library, name, rtol)
        assert status == Status.OK and counters[7] == len(PROBLEMS[name][3]) + 1, status
        errors.append(relative_error(y, references[name]))
        assert errors[-1] <= STIFF_GLOBAL_FACTOR * rtol, (name, rtol, errors)
    for looser, tighter in zip(errors[:-1], errors[1:], strict=True):
        assert tighter * STIFF_SHRINK_FACTOR <= looser, (name, errors)


@pytest.mark.needs("gcc")
def test_a_wrong_model_fails_the_comparison(stiff_library, references):
    """The comparison can fail: Robertson with k1 1 % off is far outside the bound."""
    status, y, _ = run_bdf(stiff_library, "robertson", 1e-8, scale=1.01)
    assert status == Status.OK
    assert relative_error(y, references["robertson"]) > STIFF_GLOBAL_FACTOR * 1e-8 * 100
