"""``generate_library``: the whole library written to a directory, atomically, with a manifest.

The output directory is replaced as a whole (:func:`flnn_sym.files.replace_directory`) and
only when it is new, empty or an earlier output (it has ``manifest.json``, written by
``flnn-sym codegen``), so a failed run or a mistyped ``--out`` never destroys anything.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from pathlib import Path

from .. import __version__
from ..design.controller import ControllerDesign, controller_design
from ..files import replace_directory, write_json, write_text
from ..model.paper import model_functions
from ..scenario import Scenario, scenario_to_toml
from ..trajectory import trajectory_function
from .casadi_text import REAL_TYPES, generate_casadi, internal_kernels
from .config import config_header, design_sha256, initial_weights
from .kernels import kernel_functions
from .limits import PlausibilityLimits, check_baked_constants, default_limits, validate_limits
from .names import (
    CODEGEN_CONTROLLERS,
    DEFAULT_PREFIX,
    CodegenError,
    check_scenario_name,
    resolve_controllers,
    validate_c_identifier,
    validate_tau_max,
)
from .precision import float_tolerance
from .render import render
from .rewrites import renamed
from .sources import (
    build_files,
    example_source,
    header_source,
    library_source,
    vectors_driver_source,
)
from .vectors import DOUBLE_RTOL, TEST_VECTOR_COUNT, VECTOR_GROUPS, write_test_vectors

__all__ = ["MANIFEST", "GENERATOR", "library_files", "manifest_prefix", "generate_library"]

MANIFEST = "manifest.json"
"""The file that marks a directory as a codegen output and lists every file's SHA-256."""

GENERATOR = "flnn-sym codegen"
"""The manifest's ``generator`` entry."""


def library_files(prefix: str) -> list[str]:
    """The files a program compiles: the API, its configuration and its internal kernels.

    Parameters
    ----------
    prefix : str
        The library's prefix.

    Returns
    -------
    list of str
        ``<prefix>.c``, ``.h``, ``_config.h``, ``_kernels.h``.

    Notes
    -----
    The manifest's ``library`` entry; everything else (CasADi's own ``<prefix>_casadi.c``
    for ``casadi.external``, the example, the tests, the build files) is optional.
    """
    return [f"{prefix}.c", f"{prefix}.h", f"{prefix}_config.h", f"{prefix}_kernels.h"]


def manifest_prefix(out: Path) -> str | None:
    """The prefix recorded in ``out/manifest.json``, or None if ``out`` is no codegen output.

    Parameters
    ----------
    out : Path
        A directory.

    Returns
    -------
    str or None
        The library's prefix.

    Notes
    -----
    A manifest that does not parse or names another generator counts as none.
    """
    try:
        manifest = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(manifest, dict) or manifest.get("generator") != GENERATOR:
        return None
    return str(manifest.get("prefix"))


def _check_out_dir(out: Path) -> None:
    """Refuse a file, or a non-empty directory this generator did not write."""
    if out.exists() and not out.is_dir():
        raise CodegenError("out", f"must name a directory, and {out} is a file")
    if out.is_dir() and any(out.iterdir()) and manifest_prefix(out) is None:
        raise CodegenError("out", f"{out} exists, is not empty and is not a flnn-sym codegen "
                                  f"output (no {MANIFEST}); choose a new or empty directory")


def _sources(*, scenario: Scenario, design: ControllerDesign, prefix: str,
             controllers: tuple[str, ...], build: Path, real: str,
             tau_max: tuple[float, float] | None,
             limits: PlausibilityLimits) -> dict[str, str]:
    """Write CasADi's files into ``build``; return the texts of all the others."""
    kernels = {c: kernel_functions(controller=c, scenario=scenario, design=design,
                                   prefix=prefix) for c in controllers}
    functions = [fn for kf in kernels.values() for fn in kf.all()]
    generate_casadi(functions, name=f"{prefix}_casadi.c", internal_prefix=f"{prefix}_casadi_",
                    directory=build)
    called = [fn for kf in kernels.values() for fn in (kf.law, kf.leakage, kf.update)]
    model = model_functions()
    traj = trajectory_function(scenario.trajectory)
    plant = [renamed(model.forward, f"{prefix}_dynamics_forward"),
             renamed(traj, f"{prefix}_trajectory")]
    _, plant_header = generate_casadi(plant, name=f"{prefix}_plant.c",
                                      internal_prefix=f"{prefix}_plant_casadi_",
                                      directory=build)
    kernel_text = internal_kernels(called, real=real).rstrip("\n")
    texts = {
        f"{prefix}.h": header_source(scenario=scenario, design=design, prefix=prefix,
                                     kernels=kernels, limits=limits, real=real,
                                     tau_max=tau_max, kernel_text=kernel_text),
        f"{prefix}_config.h": config_header(
            scenario=scenario, design=design, prefix=prefix, controllers=controllers,
            limits=limits, real=real, tau_max=tau_max,
            adapts_delta={c: kf.adapts_delta for c, kf in kernels.items()},
            uniform_step={c: kf.uniform_step for c, kf in kernels.items()}),
        f"{prefix}_kernels.h": render(
            "kernels.h", p=prefix, version=__version__, scenario=scenario.name, real=real,
            kernels=kernel_text),
        f"{prefix}.c": library_source(scenario=scenario, prefix=prefix),
        "main.c": example_source(scenario=scenario, prefix=prefix, controllers=controllers,
                                 plant_header=plant_header),
    }
    texts.update(build_files(scenario=scenario, prefix=prefix, controllers=controllers))
    texts["scenario.toml"] = scenario_to_toml(scenario)
    return texts


def _write_manifest(build: Path, *, scenario: Scenario, design: ControllerDesign, prefix: str,
                    controllers: tuple[str, ...], real: str,
                    tau_max: tuple[float, float] | None,
                    limits: PlausibilityLimits) -> list[str]:
    """Write ``manifest.json`` over the files in ``build``; return their names."""
    files = sorted(f.name for f in build.iterdir() if f.is_file())
    digests = {name: hashlib.sha256((build / name).read_bytes()).hexdigest() for name in files}
    write_json(build / MANIFEST, {
        "generator": GENERATOR, "version": __version__, "scenario": scenario.name,
        "prefix": prefix, "controllers": list(controllers), "real": real,
        "tau_max": None if tau_max is None else list(tau_max),
        "limits": limits.as_dict(), "design_sha256": design_sha256(design),
        "library": library_files(prefix), "files": digests})
    return files


def generate_library(*, scenario: Scenario, out_dir: str | Path,
                     controllers: tuple[str, ...] | str = CODEGEN_CONTROLLERS,
                     prefix: str = DEFAULT_PREFIX, design: ControllerDesign | None = None,
                     test_vector_count: int = TEST_VECTOR_COUNT, real: str = "double",
                     tau_max: tuple[float, float] | None = None,
                     limits: PlausibilityLimits | None = None) -> list[Path]:
    """Write the C library of ``controllers`` to ``out_dir``.

    Parameters
    ----------
    scenario : Scenario
        The scenario whose design is baked in (its name must be a word of letters, digits,
        ``-`` and ``_``: it appears in C comments and strings).
    out_dir : str or Path
        Output directory. Replaced as a whole, atomically; it must be new, empty or an
        earlier output of this function (it has ``manifest.json``).
    controllers : tuple of str or str
        ``thm1``, ``thm2`` or both (``"all"``).
    prefix : str
        Prefix of every C symbol and file (:func:`validate_c_identifier`).
    design : ControllerDesign or None
        The constants; default :func:`flnn_sym.design.controller.controller_design` (certified
        c₀ and m).
    test_vector_count : int
        Random rows per controller in ``test_vectors.csv``.
    real : str
        ``double`` or ``float`` (:data:`~flnn_sym.codegen.kernels.REAL_TYPES`): the type
        of every number of the library (single precision for an FPU without doubles).
    tau_max : tuple of float or None
        Optional torque limits (T1, T2) > 0: the torque is clamped and the adaptation
        frozen while it is (anti-windup; outside the theorems' assumptions). Default none.
        [N m]
    limits : PlausibilityLimits or None
        The inputs beyond which a call is a fault (``<PREFIX>_Q_MAX`` …); default
        :func:`~flnn_sym.codegen.limits.default_limits` of the scenario.

    Returns
    -------
    list of Path
        The files written, in ``out_dir``.

    Raises
    ------
    CodegenError
        A bad prefix, controller, real type, torque or plausibility limit, output directory,
        or a number that does not survive the rounding to ``real``
        (:func:`~flnn_sym.codegen.limits.check_baked_constants`).
    ScenarioError
        A scenario name that cannot appear in C.

    Notes
    -----
    Everything is written into a temporary sibling directory first and moved into place
    with :func:`flnn_sym.files.replace_directory`, so a failed run leaves an earlier
    library intact. The output is deterministic (no time stamps): regenerating the same
    scenario gives the same bytes.
    """
    validate_c_identifier(prefix)
    controllers = resolve_controllers(controllers)
    if real not in REAL_TYPES:
        raise CodegenError("real", f"must be one of {', '.join(REAL_TYPES)} (got {real!r})")
    tau_max = validate_tau_max(tau_max)
    limits = validate_limits(default_limits(scenario) if limits is None else limits)
    check_scenario_name(scenario)
    out = Path(out_dir)
    _check_out_dir(out)
    design = controller_design(scenario) if design is None else design
    initial = {}
    for c in controllers:
        W0, D0 = initial_weights(scenario, c)
        initial[f"{c} W_hat(0)"], initial[f"{c} Delta_hat(0)"] = W0, D0
    check_baked_constants(design=design, real=real, limits=limits, tau_max=tau_max,
                          initial=initial)
    out.parent.mkdir(parents=True, exist_ok=True)
    build = Path(tempfile.mkdtemp(prefix=f".{out.name}.build.", dir=out.parent))
    try:
        texts = _sources(scenario=scenario, design=design, prefix=prefix,
                         controllers=controllers, build=build, real=real, tau_max=tau_max,
                         limits=limits)
        for name, text in texts.items():
            write_text(build / name, text)
        csv = write_test_vectors(path=build / "test_vectors.csv", scenario=scenario,
                                 design=design, controllers=controllers,
                                 count=test_vector_count, real=real, limits=limits)
        rtol = (dict.fromkeys(VECTOR_GROUPS, DOUBLE_RTOL) if real == "double" else
                float_tolerance(csv=csv, scenario=scenario, design=design)["by_group"])
        write_text(build / "test_vectors.c", vectors_driver_source(
            scenario=scenario, prefix=prefix, controllers=controllers, group_rtol=rtol,
            limits=limits, real=real))
        files = _write_manifest(build, scenario=scenario, design=design, prefix=prefix,
                                controllers=controllers, real=real, tau_max=tau_max,
                                limits=limits)
        replace_directory(out, build)
    except BaseException:
        shutil.rmtree(build, ignore_errors=True)
        raise
    return [out / name for name in sorted(files + [MANIFEST])]
