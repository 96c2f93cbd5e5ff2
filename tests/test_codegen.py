"""Tests of flnn_sym/codegen/: the generated C library, compiled with gcc, against Python.

Every test here needs gcc and says so: without it they fail (``test_gcc_is_installed`` and the
fixtures assert it), they never skip. The library is generated and compiled once per session.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from conftest import SEED
from tolerances import (
    CODEGEN_RTOL,
    FIXED_STEP_ATOL,
    FIXED_STEP_THM1_1KHZ_ATOL,
)

from flnn_sym.cli import main
from flnn_sym.codegen import (
    CLANG_WARNINGS,
    GCC_WARNINGS,
    LATCHING_STATUSES,
    SANITIZE_FLAGS,
    STATUS_CODES,
    STATUS_TABLE,
    STRICT_CFLAGS,
    CodegenError,
    TemplateError,
    compile_library,
    default_limits,
    fixed_step_difference,
    generate_library,
    kernel_functions,
    run_test_vectors,
    validate_c_identifier,
    write_test_vectors,
)
from flnn_sym.codegen import library as library_module
from flnn_sym.codegen import render as render_module
from flnn_sym.design.controller import controller_design, controller_functions

pytestmark = pytest.mark.needs("gcc")

GCC_MISSING = "gcc is required: these tests compile the generated C; install gcc (they fail, " \
              "never skip, without it)"
LIBM = {"exp", "sin", "cos", "sincos", "sqrt", "fabs", "tan", "atan", "atan2", "log", "pow"}
"""What the library may call: libm only."""

API_FUNCTIONS = {"flnn_init", "flnn_set_weights", "flnn_torque", "flnn_step", "flnn_reset",
                 "flnn_save", "flnn_restore", "flnn_status_string", "flnn_version_number",
                 "flnn_design_sha256"}
"""Every symbol the library's object defines."""

NONFINITE_ROWS = 17
"""Rows per controller of a library's test vectors with NaN, infinite, refused or
overflowing inputs (:func:`flnn_sym.codegen.vectors._nonfinite_cases`)."""


def _rel_error(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.abs(b).max()
    err = np.abs(a - b).max()
    return float(err / scale) if scale > 0 else float(err)


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def gcc() -> str:
    path = shutil.which("gcc")
    assert path is not None, GCC_MISSING
    return path


@pytest.fixture(scope="session")
def design(paper_scenario, paper_bounds):
    return controller_design(paper_scenario, c0=paper_bounds.c0, m=paper_bounds.m)


@pytest.fixture(scope="session")
def library(tmp_path_factory, paper_scenario, design) -> Path:
    out = tmp_path_factory.mktemp("codegen") / "flnn"
    generate_library(scenario=paper_scenario, out_dir=out, design=design)
    return out


@pytest.fixture(scope="session")
def compiled(library, gcc, tmp_path_factory):
    return compile_library(library_dir=library, build_dir=tmp_path_factory.mktemp("strict"),
                           cc=gcc, shared=True)


@pytest.fixture(scope="session")
def sanitized(library, gcc, tmp_path_factory):
    return compile_library(library_dir=library, build_dir=tmp_path_factory.mktemp("sanitized"),
                           cc=gcc, cflags=STRICT_CFLAGS + SANITIZE_FLAGS,
                           ldflags=SANITIZE_FLAGS)


def _sanitizer_env() -> dict:
    env = dict(os.environ)
    env["ASAN_OPTIONS"] = "abort_on_error=1:detect_leaks=1"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
    return env


# --------------------------------------------------------------------------- names
@pytest.mark.fast
def test_gcc_is_installed():
    assert shutil.which("gcc") is not None, GCC_MISSING


@pytest.mark.fast
@pytest.mark.parametrize("name", ["flnn", "robot_ctl", "A1", "arm2_thm", "x"])
def test_valid_prefixes(name):
    assert validate_c_identifier(name) == name


@pytest.mark.fast
@pytest.mark.parametrize("name", ["", "1arm", "int", "while", "bool", "_Bool", "_arm", "arm_",
                                  "a__b", "__x", "casadi", "CasADi_x", "a-b", "a b", "arm.c",
                                  "çtl", "x" * 33, None, 7])
def test_invalid_prefixes_are_one_line_errors(name):
    with pytest.raises(CodegenError) as err:
        validate_c_identifier(name)
    assert "\n" not in str(err.value) and str(err.value).startswith("prefix ")


@pytest.mark.fast
@pytest.mark.parametrize("argv, option", [
    (["--prefix", "int"], "--prefix"), (["--prefix", "__flnn"], "--prefix"),
    (["--prefix", "9lives"], "--prefix"), (["--controller", "ct"], "--controller"),
])
def test_cli_rejects_bad_names_with_exit_2(argv, option, tmp_path, capsys):
    assert main(["codegen", *argv, "--out", str(tmp_path / "lib")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flnn-sym: error: ") and option in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "lib").exists()


def test_scenario_name_reaches_c_only_as_a_checked_word(paper_scenario, design, tmp_path):
    import dataclasses

    from flnn_sym.scenario import ScenarioError

    bad = dataclasses.replace(paper_scenario, name="a*/b")
    with pytest.raises(ScenarioError):
        generate_library(scenario=bad, out_dir=tmp_path / "lib", design=design)
    assert not (tmp_path / "lib").exists()


# --------------------------------------------------------------------------- files
def test_library_files_and_manifest(library, paper_scenario):
    manifest = json.loads((library / "manifest.json").read_text())
    expected = {"flnn.c", "flnn.h", "flnn_config.h", "flnn_kernels.h", "flnn_casadi.c",
                "flnn_casadi.h", "flnn_plant.c",
                "flnn_plant.h", "main.c", "test_vectors.c", "test_vectors.csv", "Makefile",
                "CMakeLists.txt", "README.md", "scenario.toml"}
    assert set(manifest["files"]) == expected
    assert manifest["controllers"] == ["thm1", "thm2"] and manifest["prefix"] == "flnn"
    import hashlib
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((library / name).read_bytes()).hexdigest() == digest, name
    header = (library / "flnn.h").read_text()
    assert f'scenario "{paper_scenario.name}"' in header
    for name in ("kp = 4.0", "kv = 16.0", "c0 = ", "m = ", "F: ", "kappa = 0.1", "nu = 0.05",
                 "Gamma: ", "semi-implicit", "FLNN_ERR_NONFINITE_INPUT"):
        assert name in header, name
    assert manifest["library"] == ["flnn.c", "flnn.h", "flnn_config.h", "flnn_kernels.h"]
    source = "".join((library / name).read_text() for name in manifest["library"])
    assert "static const double flnn_k[139]" in source
    for forbidden in ("malloc", "calloc", "free(", "printf", "stdio.h"):
        assert forbidden not in source, forbidden
    # the kernels come from CasADi's CodeGenerator
    assert "automatically generated by CasADi" in (library / "flnn_casadi.c").read_text()
    assert "CasADi's casadi_f" in (library / "flnn_kernels.h").read_text()
    assert manifest["limits"] == default_limits(paper_scenario).as_dict()


def test_kernels_are_the_verified_functions(paper_scenario, design, rng):
    """torque/adaptation are renamed copies; law is both with k's zeros compiled out."""
    kf = kernel_functions(controller="thm2", scenario=paper_scenario, design=design)
    fns = controller_functions("thm2", paper_scenario.flnn, paper_scenario.trajectory)
    assert kf.torque.name() == "flnn_thm2_torque" and kf.law.name() == "flnn_thm2_law"
    assert kf.torque.n_instructions() == fns.torque.n_instructions()
    k = design.constants()
    for _ in range(20):
        args = [rng.normal(size=2) for _ in range(5)] + [rng.normal(size=(9, 2)),
                                                         rng.uniform(0, 2, 5), k]
        want = [np.array(v) for v in fns.torque(*args)] + \
               [np.array(v) for v in fns.adaptation(*args)]
        got = [np.array(v) for v in kf.law(*args)]
        for g, w in zip(got, want, strict=True):
            assert _rel_error(g, w) <= CODEGEN_RTOL


# --------------------------------------------------------------------------- builds
def test_make_with_warnings_as_errors_then_check(library, gcc, tmp_path):
    build = tmp_path / "make"
    shutil.copytree(library, build)
    flags = " ".join(STRICT_CFLAGS)
    subprocess.run(["make", "-C", str(build), f"CC={gcc}", f"CFLAGS={flags}"], check=True,
                   capture_output=True, text=True)
    proc = subprocess.run(["make", "-C", str(build), f"CC={gcc}", f"CFLAGS={flags}", "check"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "api contract: 0 failures" in proc.stdout
    assert proc.stdout.count("0 faults") == 2


def test_example_and_test_vectors_under_sanitizers(sanitized, library):
    env = _sanitizer_env()
    proc = subprocess.run([str(sanitized.example)], capture_output=True, text=True, env=env,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "runtime error" not in proc.stderr and "ERROR: AddressSanitizer" not in proc.stderr
    result = run_test_vectors(executable=sanitized.test_vectors,
                              csv=library / "test_vectors.csv", env=env)
    assert result["returncode"] == 0, result["stderr"]
    assert "runtime error" not in result["stderr"]


def test_object_has_no_mutable_globals_and_needs_only_libm(compiled):
    obj = compiled.build_dir / "flnn.o"
    symbols = subprocess.run(["nm", str(obj)], check=True, capture_output=True,
                             text=True).stdout.splitlines()
    writable = [line for line in symbols if line.split()[-2] in "BbDdCcGgSs"]
    assert not writable, writable       # no .data/.bss: two states never share anything
    undefined = {line.split()[-1] for line in symbols if line.split()[-2] == "U"}
    assert undefined <= LIBM, undefined - LIBM


@pytest.mark.needs("cmake")
def test_cmake_build(library, gcc, tmp_path):
    build = tmp_path / "cmake"
    env = dict(os.environ, CC=gcc)
    for command in (["cmake", "-S", str(library), "-B", str(build)],
                    ["cmake", "--build", str(build)],
                    ["ctest", "--test-dir", str(build), "--output-on-failure"]):
        proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr


def test_object_exports_the_api_only(compiled):
    """Issue 13: the kernels are static; nm -g shows the API's functions and nothing else."""
    defined = subprocess.run(["nm", "--defined-only", "-g", str(compiled.build_dir / "flnn.o")],
                             check=True, capture_output=True, text=True).stdout.split("\n")
    names = {line.split()[-1] for line in defined if line.strip()}
    assert names == API_FUNCTIONS, names


def test_two_libraries_link_into_one_program(library, compiled, paper_scenario, design, gcc,
                                             tmp_path):
    """Issue 13: --prefix flnn_thm1 beside the default flnn (whose kernel was flnn_thm1_torque)."""
    other = tmp_path / "flnn_thm1"
    generate_library(scenario=paper_scenario, out_dir=other, controllers="thm1",
                     prefix="flnn_thm1", design=design, test_vector_count=2)
    second = compile_library(library_dir=other, build_dir=tmp_path / "b2", cc=gcc)
    defined = subprocess.run(["nm", "--defined-only", "-g", str(second.build_dir / "flnn_thm1.o")],
                             check=True, capture_output=True, text=True).stdout.split("\n")
    names = [line.split()[-1] for line in defined if line.strip()]
    assert names and all(n.startswith("flnn_thm1_") for n in names), names
    main_c = tmp_path / "both.c"
    main_c.write_text(textwrap.dedent("""\
        #include "flnn.h"
        #include "flnn_thm1.h"
        int main(void)
        {
            flnn_state a;
            flnn_thm1_state b;
            double z[2] = {0.0, 0.0}, tau[2];
            int bad = flnn_init(&a, FLNN_THM2) != FLNN_OK;
            bad |= flnn_thm1_init(&b, FLNN_THM1_THM1) != FLNN_THM1_OK;
            bad |= flnn_torque(&a, 0.0, z, z, z, z, z, tau) != FLNN_OK;
            bad |= flnn_step(&a, 1e-3) != FLNN_OK;
            bad |= flnn_thm1_torque(&b, 0.0, z, z, z, z, z, tau) != FLNN_THM1_OK;
            bad |= flnn_thm1_step(&b, 1e-3) != FLNN_THM1_OK;
            return bad;
        }
        """))
    program = tmp_path / "both"
    subprocess.run([gcc, *STRICT_CFLAGS, "-I", str(library), "-I", str(other), "-o",
                    str(program), str(main_c), str(compiled.build_dir / "flnn.o"),
                    str(second.build_dir / "flnn_thm1.o"), "-lm"], check=True)
    assert subprocess.run([str(program)]).returncode == 0


# --------------------------------------------------------------------------- numbers
def test_1000_random_inputs_through_the_c_api(compiled, paper_scenario, design, tmp_path):
    """Issue 6: wrapper + kernels vs the Python casadi.Functions, ≥ 1000 seeded inputs."""
    vectors = write_test_vectors(path=tmp_path / "vectors.csv", scenario=paper_scenario,
                                 design=design, count=1000, seed=SEED)
    result = run_test_vectors(executable=compiled.test_vectors, csv=vectors,
                              rtol=CODEGEN_RTOL)
    assert result["returncode"] == 0, result["stderr"][-2000:]
    assert result["rows"] == 2 * (1000 + NONFINITE_ROWS)
    assert result["api_failures"] == 0 and result["status_failures"] == 0
    assert set(result["max_rel_error"]) == {"tau", "u_c", "f_hat", "dW_hat", "dDelta_hat",
                                            "W_hat_next", "Delta_hat_next"}
    worst = max(result["max_rel_error"].values())
    assert worst <= CODEGEN_RTOL
    print(f"C API vs Python over {result['rows']} rows: max relative error {worst:.3g}")


def test_dense_gains_take_the_general_path(paper_scenario, gcc, tmp_path):
    """Full (non-diagonal) F and Γ: no structural zeros, (I + hL)⁻¹ a dense block solve."""
    import dataclasses

    rng = np.random.default_rng(SEED)
    A, B = rng.normal(size=(9, 9)), rng.normal(size=(5, 5))
    F, Gamma = 20.0 * np.eye(9) + A @ A.T, 5.0 * np.eye(5) + B @ B.T
    scenario = dataclasses.replace(
        paper_scenario, name="dense-gains",
        theorem1=dataclasses.replace(paper_scenario.theorem1, F=tuple(map(tuple, F))),
        theorem2=dataclasses.replace(paper_scenario.theorem2, Gamma=tuple(map(tuple, Gamma))))
    design = controller_design(scenario)
    out = tmp_path / "dense"
    limits = dataclasses.replace(default_limits(scenario), h_max=10.0)   # steps up to 10 s
    generate_library(scenario=scenario, out_dir=out, design=design, test_vector_count=200,
                     limits=limits)
    kf = kernel_functions(controller="thm2", scenario=scenario, design=design)
    # the distinct entries of a dense (I + hL)^-1 per block: no entry is shared by symmetry
    # (CasADi's solve gives S_ij and S_ji apart), the two blocks of W_hat are one
    assert kf.leakage.sparsity_out(0).nnz() == 81 and kf.leakage.sparsity_out(1).nnz() == 25
    assert not kf.uniform_step
    with open(out / "test_vectors.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert sum(float(r["h"]) > 1.0 and r["step_status"] == "0.0" for r in rows) >= 5
    built = compile_library(library_dir=out, build_dir=tmp_path / "build", cc=gcc)
    result = run_test_vectors(executable=built.test_vectors, csv=out / "test_vectors.csv",
                              rtol=CODEGEN_RTOL)
    assert result["returncode"] == 0, result["stderr"][-2000:]
    assert max(result["max_rel_error"].values()) <= CODEGEN_RTOL


def test_casadi_external_round_trip(compiled, paper_scenario, design):
    """STYLE 6: load the compiled kernels with casadi.external, compare them at 1000 inputs."""
    rng = np.random.default_rng(SEED)
    count = 1000
    for controller in ("thm1", "thm2"):
        kf = kernel_functions(controller=controller, scenario=paper_scenario, design=design)
        for fn in kf.all():
            ext = ca.external(fn.name(), str(compiled.shared))
            assert ext.n_in() == fn.n_in() and ext.n_out() == fn.n_out()
            args = []
            for i in range(fn.n_in()):
                sp = fn.sparsity_in(i)
                nz = rng.normal(0.0, 1.0, (sp.nnz(), count))
                if fn.name_in(i) == "k":
                    nz = design.constants()[:, None] + 0.1 * nz
                elif fn.name_in(i) == "h":
                    nz = 10.0 ** rng.uniform(-4.0, 1.0, (1, count))
                args.append(ca.DM(ca.repmat(sp, 1, count), nz.ravel(order="F")))
            want, got = fn.map(count)(*args), ext.map(count)(*args)
            want = [want] if isinstance(want, ca.DM) else want
            got = [got] if isinstance(got, ca.DM) else got
            for g, w in zip(got, want, strict=True):
                assert _rel_error(np.array(g), np.array(w)) <= CODEGEN_RTOL, fn.name()


def test_nonfinite_inputs_give_zero_torque_and_a_status(library, compiled):
    """The documented behaviour: the vectors hold NaN/inf/overflow rows, signals beyond each
    plausibility limit and refused periods, with their statuses; a refused torque latches
    (the step then says so) and commits nothing."""
    with open(library / "test_vectors.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    statuses = {int(float(r["status"])) for r in rows}
    assert {STATUS_CODES[name] for name in (
        "OK", "ERR_NONFINITE_INPUT", "ERR_NONFINITE_OUTPUT", "ERR_INPUT_RANGE",
        "ERR_SPEED_RANGE", "ERR_TIME")} <= statuses
    assert STATUS_CODES["ERR_PERIOD"] in {int(float(r["step_status"])) for r in rows}
    for row in rows:
        if int(float(row["status"])) != STATUS_CODES["OK"]:
            assert float(row["tau1"]) == 0.0 and float(row["tau2"]) == 0.0
            assert int(float(row["step_status"])) == STATUS_CODES["ERR_FAULT_LATCHED"]
            assert row["W_hat_next1"] == row["W_hat1"]
    result = run_test_vectors(executable=compiled.test_vectors,
                              csv=library / "test_vectors.csv")
    assert result["returncode"] == 0, result["stderr"]
    assert result["status_failures"] == 0 and result["api_failures"] == 0


@pytest.mark.parametrize("controller, rate, bound", [
    ("thm1", 1000.0, FIXED_STEP_THM1_1KHZ_ATOL),
    ("thm1", 4000.0, FIXED_STEP_ATOL),
    ("thm2", 1000.0, FIXED_STEP_ATOL),
])
def test_fixed_step_loop_vs_continuous_simulation(compiled, paper_scenario, design,
                                                  controller, rate, bound):
    result = fixed_step_difference(scenario=paper_scenario, controller=controller,
                                   example=compiled.example, design=design, rate=rate)
    assert result["samples"] == int(round(paper_scenario.simulation.t_final * rate)) + 1
    print(f"{controller} at {rate:g} Hz: max |e_C - e_cont| = "
          f"{result['max_abs_e_difference']:.3g} rad, max |de_C - de_cont| = "
          f"{result['max_abs_de_difference']:.3g} rad/s (max |e_cont| = "
          f"{result['max_abs_e_continuous']:.3g})")
    assert result["max_abs_e_difference"] <= bound


# --------------------------------------------------------------------------- output dir
def test_failed_run_keeps_the_previous_library(library, paper_scenario, design, tmp_path,
                                               monkeypatch):
    out = tmp_path / "lib"
    shutil.copytree(library, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(**kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(library_module, "write_test_vectors", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        generate_library(scenario=paper_scenario, out_dir=out, design=design)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib"]   # no temporary left


def test_refuses_to_replace_a_directory_it_did_not_write(paper_scenario, design, tmp_path):
    out = tmp_path / "project"
    out.mkdir()
    (out / "precious.c").write_text("int main(void) { return 0; }\n")
    with pytest.raises(CodegenError, match="not a flnn-sym codegen output"):
        generate_library(scenario=paper_scenario, out_dir=out, design=design)
    assert (out / "precious.c").exists()


# --------------------------------------------------------------------------- C as C
def _api_template() -> Path:
    from importlib import resources

    return Path(str(resources.files("flnn_sym.codegen").joinpath("templates", "api.c")))


def test_api_template_is_plain_c_over_the_config_header(library, compiled, gcc, tmp_path):
    """api.c compiles as it is, against a generated <prefix>_config.h, with no rendering;
    and flnn.c is that same code: the two objects define the same symbols."""
    api = _api_template()
    text = api.read_text()
    assert "${" not in text and "flnn" not in text.lower().replace("flnn-sym", "")
    obj = tmp_path / "api.o"
    proc = subprocess.run([gcc, *STRICT_CFLAGS, "-include", str(library / "flnn_config.h"),
                           "-I", str(library), "-c", str(api), "-o", str(obj)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr

    def symbols(path):
        out = subprocess.run(["nm", str(path)], check=True, capture_output=True,
                             text=True).stdout
        return sorted(line.split()[-2:] for line in out.splitlines() if line.strip())

    assert symbols(obj) == symbols(compiled.build_dir / "flnn.o")
    assert (library / "flnn.c").read_text().endswith(text)


def test_api_template_alone_says_it_needs_the_config_header(gcc, tmp_path):
    proc = subprocess.run([gcc, "-std=c99", "-fsyntax-only", str(_api_template())],
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "configuration header" in proc.stderr


def test_status_table_and_the_c_enum_agree(library, compiled, gcc, tmp_path):
    """Every row of STATUS_TABLE is the enum value and the text the compiled library gives."""
    lines = [f'    printf("%d|%s\\n", (int)FLNN_{code.name}, flnn_status_string(FLNN_{code.name}));'
             for code in STATUS_TABLE]
    program_c = tmp_path / "status.c"
    program_c.write_text("#include <stdio.h>\n#include \"flnn.h\"\nint main(void)\n{\n"
                         + "\n".join(lines)
                         + '\n    printf("%s\\n", flnn_status_string(99));\n    return 0;\n}\n')
    program = tmp_path / "status"
    subprocess.run([gcc, *STRICT_CFLAGS, "-I", str(library), "-o", str(program), str(program_c),
                    str(compiled.build_dir / "flnn.o"), "-lm"], check=True)
    out = subprocess.run([str(program)], check=True, capture_output=True, text=True).stdout
    *rows, unknown = out.splitlines()
    assert [tuple(r.split("|", 1)) for r in rows] == \
        [(str(code.value), code.text) for code in STATUS_TABLE]
    assert unknown == "unknown status"
    assert STATUS_CODES == {code.name: code.value for code in STATUS_TABLE}
    assert len(set(STATUS_CODES.values())) == len(STATUS_TABLE)
    header = (library / "flnn.h").read_text()
    for code in STATUS_TABLE:      # the header comment documents each code with its value
        assert f" *   FLNN_{code.name} ({code.value}) " in header, code.name
        assert f"    FLNN_{code.name} = {code.value}" in header, code.name


def test_manifest_records_the_design_hash(library, design):
    import hashlib

    manifest = json.loads((library / "manifest.json").read_text())
    want = hashlib.sha256(np.asarray(design.constants(), dtype="<f8").tobytes()).hexdigest()
    assert manifest["design_sha256"] == want
    assert f'#define FLNN_DESIGN_SHA256 "{want}"' in (library / "flnn.h").read_text()
    assert "flnn_config.h" in manifest["library"]


def test_generation_is_deterministic(paper_scenario, design, tmp_path):
    outs = [tmp_path / name for name in ("a", "b")]
    for out in outs:
        generate_library(scenario=paper_scenario, out_dir=out, controllers="thm1",
                         prefix="arm", design=design, test_vector_count=3)
    files = sorted(p.name for p in outs[0].iterdir())
    assert files == sorted(p.name for p in outs[1].iterdir()) and "arm_config.h" in files
    for name in files:
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name


@pytest.mark.fast
def test_missing_template_is_a_clear_error():
    with pytest.raises(TemplateError, match=r"template nope\.c: is missing from the package"):
        render_module.render("nope.c", p="flnn")


@pytest.mark.fast
@pytest.mark.parametrize("text, values, message", [
    ("int ${p}_x;", {}, r"no value for \$\{p\}"),
    ("int flnn_x;", {"p": "flnn"}, r"has no \$\{p\} placeholder"),
    ("a\nb $(CC)", {}, r"line 2: a '\$' that is neither"),
    ("int ${p}_x; ${q}", {"p": "flnn"}, r"no value for \$\{q\}"),
])
def test_corrupted_template_is_a_clear_error(text, values, message):
    with pytest.raises(TemplateError, match=message) as err:
        render_module.fill(text, "broken.c", **values)
    assert str(err.value).startswith("template broken.c: ") and "\n" not in str(err.value)


@pytest.mark.fast
def test_templates_fill_with_dollars_escaped():
    assert render_module.fill("$$(CC) ${p}.c $${X}", "t", p="flnn") == "$(CC) flnn.c ${X}"


def test_a_corrupted_packaged_template_stops_generation(paper_scenario, design, tmp_path,
                                                        monkeypatch):
    real = render_module.template_text

    def corrupted(name):
        text = real(name)
        return text.replace("${status_enum}", "${status_enm}") if name == "header.h" else text

    monkeypatch.setattr(render_module, "template_text", corrupted)
    with pytest.raises(TemplateError, match=r"template header\.h: no value for"):
        generate_library(scenario=paper_scenario, out_dir=tmp_path / "lib", design=design,
                         controllers="thm1", test_vector_count=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == []      # nothing left behind


# --------------------------------------------------------------------------- command line
def test_cli_codegen_then_make_then_example(gcc, tmp_path):
    """Issue 6 "done when": flnn-sym codegen --out DIR && make -C DIR && DIR/example."""
    out = tmp_path / "lib"
    proc = subprocess.run([sys.executable, "-m", "flnn_sym.cli", "codegen", "--controller",
                           "thm1", "--out", str(out)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert f"make -C {out}" in proc.stdout
    subprocess.run(["make", "-C", str(out), f"CC={gcc}"], check=True, capture_output=True)
    run = subprocess.run([str(out / "example")], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and run.stdout.startswith("thm1: 20000 steps"), run.stderr


# --------------------------------------------------------------------------- issue 13
def _build_with_library_flags(library: Path, cc: str, extra: list[str], build: Path) -> Path:
    """The test driver, with flnn.c compiled under ``extra`` and the driver without."""
    build.mkdir(parents=True, exist_ok=True)
    obj = build / "flnn.o"
    subprocess.run([cc, *STRICT_CFLAGS, *extra, "-I", str(library), "-c",
                    str(library / "flnn.c"), "-o", str(obj)], check=True)
    program = build / "test_vectors"
    subprocess.run([cc, *STRICT_CFLAGS, "-I", str(library), "-o", str(program),
                    str(library / "test_vectors.c"), str(obj), "-lm"], check=True)
    return program


@pytest.mark.needs("clang")
def test_every_compile_unit_passes_clang_strict(library, float_library, tmp_path):
    """clang -Wall -Wextra -Wconversion … -Werror: library, example and driver, double and
    float (CasADi's (a?b:0) once gave 76 -Wfloat-conversion errors)."""
    assert "-Wconversion" in STRICT_CFLAGS and "-Werror" in STRICT_CFLAGS
    for lib, rtol in ((library, CODEGEN_RTOL), (float_library, None)):
        built = compile_library(library_dir=lib, build_dir=tmp_path / lib.name, cc="clang")
        result = run_test_vectors(executable=built.test_vectors, csv=lib / "test_vectors.csv",
                                  rtol=rtol if rtol is not None else 1.0)
        assert result["returncode"] == 0, result["stderr"][-2000:]
        assert result["status_failures"] == 0 and result["api_failures"] == 0


@pytest.mark.fast
@pytest.mark.parametrize("name", ["math", "stddef", "stdint", "string", "Math", "time",
                                  "strlen", "memo", "isx", "tolerance", "wcsfoo", "Eval",
                                  "engine", "e1", "EX", "sig", "LC_x", "atomic_arm",
                                  "cnd_x", "int_ctl"])
def test_prefixes_naming_standard_headers_or_reserved_names_are_refused(name):
    with pytest.raises(CodegenError) as err:
        validate_c_identifier(name)
    assert "\n" not in str(err.value) and str(err.value).startswith("prefix ")


@pytest.mark.fast
@pytest.mark.parametrize("name", ["flnn_thm1", "str", "is", "to", "robot", "arm_e",
                                  "my_string", "mathlib_x"])
def test_prefixes_near_the_reserved_ones_are_allowed(name):
    assert validate_c_identifier(name) == name


@pytest.mark.fast
def test_cli_refuses_prefix_math(tmp_path, capsys):
    assert main(["codegen", "--prefix", "math", "--out", str(tmp_path / "lib")]) == 2
    err = capsys.readouterr().err
    assert "--prefix" in err and "math.h" in err


@pytest.mark.needs("cmake")
def test_cmake_install_exports_a_target(library, gcc, tmp_path):
    """install() with an exported target; the public include directory holds flnn.h only."""
    build, prefix, app = tmp_path / "build", tmp_path / "usr", tmp_path / "app"
    env = dict(os.environ, CC=gcc)
    for command in (["cmake", "-S", str(library), "-B", str(build)],
                    ["cmake", "--build", str(build)],
                    ["cmake", "--install", str(build), "--prefix", str(prefix)]):
        proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(p.name for p in (prefix / "include").iterdir()) == ["flnn.h"]
    assert sorted(p.name for p in (build / "include").iterdir()) == ["flnn.h"]
    app.mkdir()
    (app / "CMakeLists.txt").write_text(textwrap.dedent("""\
        cmake_minimum_required(VERSION 3.10)
        project(app LANGUAGES C)
        find_package(flnn REQUIRED)
        add_executable(app app.c)
        target_link_libraries(app PRIVATE flnn::flnn)
        """))
    (app / "app.c").write_text(textwrap.dedent("""\
        #include <math.h>
        #include "flnn.h"
        int main(void)
        {
            flnn_state s;
            double z[2] = {0.0, 0.0}, tau[2];
            if (flnn_init(&s, FLNN_THM1) != FLNN_OK) return 1;
            return flnn_torque(&s, 0.0, z, z, z, z, z, tau) == FLNN_OK && isfinite(tau[0])
                   ? 0 : 1;
        }
        """))
    for command in (["cmake", "-S", str(app), "-B", str(app / "build"),
                     f"-DCMAKE_PREFIX_PATH={prefix}"],
                    ["cmake", "--build", str(app / "build")]):
        proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    assert subprocess.run([str(app / "build" / "app")]).returncode == 0


def test_make_lib_builds_the_archive_only(library, gcc, tmp_path):
    build = tmp_path / "make"
    shutil.copytree(library, build)
    subprocess.run(["make", "-C", str(build), f"CC={gcc}", "lib"], check=True,
                   capture_output=True, text=True)
    assert (build / "libflnn.a").exists() and not (build / "example").exists()


@pytest.mark.fast
def test_status_texts_say_what_they_mean():
    texts = {code.name: code.text for code in STATUS_TABLE}
    assert "(0, h_max]" in texts["ERR_PERIOD"] and "reset" in texts["ERR_FAULT_LATCHED"]
    assert "Delta_hat negative" in texts["ERR_WEIGHT_RANGE"]
    assert STATUS_CODES["ERR_INPUT_RANGE"] == 5          # the values of a release stay
    assert [code.value for code in STATUS_TABLE] == list(range(len(STATUS_TABLE)))
    assert set(LATCHING_STATUSES) == {"ERR_NONFINITE_INPUT", "ERR_NONFINITE_OUTPUT",
                                      "ERR_INPUT_RANGE", "ERR_SPEED_RANGE", "ERR_PERIOD",
                                      "ERR_TIME"}


def test_header_documents_the_real_time_fine_print(library):
    header = " ".join((library / "flnn.h").read_text().replace("\n * ", "\n").split())
    for phrase in ("sincos", "memcpy or memset", "libm's exp, sin and cos do cost more",
                   "tau_out may be the same array", "no pointer, no padding", "flnn_set_weights",
                   "FLNN_Q_MAX", "FLNN_DQ_MAX", "FLNN_DDQ_MAX", "FLNN_H_MAX",
                   "#define FLNN_VERSION", "#define FLNN_VERSION_NUMBER 1000",
                   "#define FLNN_DESIGN_SHA256", "typedef double flnn_real",
                   "typedef int32_t flnn_status", "uint32_t controller", "flnn_reset(&ctl)",
                   "#define FLNN_IMAGE_SIZE 252", "#define FLNN_STACK_TORQUE",
                   "FLNN_ERR_BUILD"):
        assert phrase in header, phrase
    struct = header[header.index("typedef struct flnn_state"):header.index("} flnn_state;")]
    assert "*" not in struct.replace("/*", "").replace("*/", "")   # no pointer in the state


def test_out_of_range_signal_is_a_status_not_a_huge_torque(library, paper_scenario):
    """q1 = 1e300 once returned OK with tau = 2e301 N m; a speed beyond DQ_MAX has its own
    status."""
    limits = default_limits(paper_scenario)
    with open(library / "test_vectors.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    huge = [r for r in rows if limits.q_max < abs(float(r["q_d1"])) < np.inf]
    assert huge and all(int(float(r["status"])) == STATUS_CODES["ERR_INPUT_RANGE"]
                        for r in huge)
    fast = [r for r in rows if limits.dq_max < abs(float(r["dq1"])) < np.inf]
    assert fast and all(int(float(r["status"])) == STATUS_CODES["ERR_SPEED_RANGE"]
                        for r in fast)



@pytest.mark.fast
def test_c_law_without_norm_guards_at_the_norms_zeros(compiled, paper_scenario, design,
                                                       tmp_path):
    """The kernels drop the guards of ‖v‖ = 0 (rewrites.unguarded_norms); through
    the C API, rows with e = ė = 0, squares that underflow, Ŵ = 0, Δ̂ = 0 and weights whose
    norms overflow give the guarded Python functions' values and statuses."""
    from flnn_sym.codegen.vectors import _reference_row, vector_csv_columns

    rng = np.random.default_rng(SEED)
    n = paper_scenario.flnn.neurons
    lines = [",".join(vector_csv_columns(n))]
    statuses = set()
    for controller in ("thm1", "thm2"):
        for x_scale in (0.0, 1e-170, 0.3):
            for W_scale in (0.0, 1.0, 1e200, 1e308):
                for D_scale in (0.0, 1.0, 1e300):
                    q_d, dq_d, ddq_d = (rng.normal(size=2) for _ in range(3))
                    case = dict(h=1e-3, t=0.5, q=q_d + x_scale * rng.normal(size=2),
                                dq=dq_d + x_scale * rng.normal(size=2), q_d=q_d, dq_d=dq_d,
                                ddq_d=ddq_d, W_hat=W_scale * rng.choice([-1.0, 1.0], 2 * n),
                                Delta_hat=(D_scale * rng.uniform(0.5, 1.0, 5)
                                           if controller == "thm2" else np.zeros(5)))
                    row = _reference_row(controller, paper_scenario, design,
                                         limits=default_limits(paper_scenario), **case)
                    statuses.add(int(row[1]))
                    lines.append(",".join([row[0]] + [repr(float(v)) for v in row[1:]]))
    (tmp_path / "edges.csv").write_text("\n".join(lines) + "\n")
    assert {STATUS_CODES["OK"], STATUS_CODES["ERR_NONFINITE_OUTPUT"]} <= statuses
    result = run_test_vectors(executable=compiled.test_vectors, csv=tmp_path / "edges.csv",
                              rtol=CODEGEN_RTOL)
    assert result["returncode"] == 0, result["stdout"][-2000:] + result["stderr"][-2000:]
    assert result["api_failures"] == 0 and result["status_failures"] == 0
    assert result["value_failures"] == 0


# --------------------------------------------------------------------------- single precision
@pytest.fixture(scope="session")
def float_library(tmp_path_factory, paper_scenario, design) -> Path:
    out = tmp_path_factory.mktemp("codegen_float") / "flnn"
    generate_library(scenario=paper_scenario, out_dir=out, design=design, real="float")
    return out


@pytest.fixture(scope="session")
def float_compiled(float_library, gcc, tmp_path_factory):
    return compile_library(library_dir=float_library,
                           build_dir=tmp_path_factory.mktemp("float_strict"), cc=gcc)


def test_float_library_is_single_precision_throughout(float_library):
    manifest = json.loads((float_library / "manifest.json").read_text())
    assert manifest["real"] == "float"
    header = (float_library / "flnn.h").read_text()
    assert "typedef float flnn_real;" in header and "#define FLNN_REAL_BITS 32" in header
    for name in ("flnn_kernels.h", "flnn_config.h"):
        code = (float_library / name).read_text()
        body = code[code.index("*/") + 2:]
        assert " double" not in body and "(double)" not in body, name
        for fn in ("sin(", "cos(", "exp(", "sqrt("):
            assert f" {fn}" not in body and f"={fn}" not in body, (name, fn)


def test_float_library_meets_its_derived_tolerance(float_library, float_compiled,
                                                   paper_scenario, design):
    """The float test vectors against a first-order rounding-error bound of CasADi's own
    instructions in single precision (flnn_sym.codegen.precision), not a guessed rtol."""
    from flnn_sym.codegen.precision import float_tolerance

    derived = float_tolerance(csv=float_library / "test_vectors.csv",
                              scenario=paper_scenario, design=design)
    assert derived["rows"] >= 2 * 25
    assert 1e-7 < derived["rtol"] < 1e-3      # single precision, not double, not garbage
    # the driver's own tolerances (no RTOL argument) are the derived ones, per quantity
    result = run_test_vectors(executable=float_compiled.test_vectors,
                              csv=float_library / "test_vectors.csv")
    assert result["returncode"] == 0, result["stderr"][-2000:]
    assert result["status_failures"] == 0 and result["api_failures"] == 0
    assert result["rtol"] == pytest.approx(derived["by_group"], rel=1e-15)
    assert len(set(result["rtol"].values())) > 3               # not one number for all
    for group, err in result["max_rel_error"].items():
        assert err <= derived["by_group"][group], (group, err, derived["by_group"][group])
    assert max(result["max_rel_error"].values()) > 1e-9     # really float arithmetic
    # a tolerance below the float arithmetic's error is caught
    tight = run_test_vectors(executable=float_compiled.test_vectors,
                             csv=float_library / "test_vectors.csv", rtol=1e-12)
    assert tight["returncode"] == 1 and tight["value_failures"] > 0
    print(f"float vectors: max relative error {result['max_rel_error']}, derived bounds "
          f"{derived['by_group']}")


FLOAT_LOOP_RATE = 4000.0
"""The Cortex-M4F loop of the float library runs at 4 kHz."""


def _float_and_double_loops(compiled, float_compiled, controller, rate, tmp_path):
    runs = {}
    for name, built in (("double", compiled), ("float", float_compiled)):
        csv_path = tmp_path / f"{name}_{rate:g}.csv"
        subprocess.run([str(built.example), controller, str(csv_path), repr(rate)],
                       check=True, capture_output=True, text=True, timeout=300)
        runs[name] = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    return runs["double"], runs["float"]


@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_float_closed_loop_at_4khz_follows_the_double_one(compiled, float_compiled, controller,
                                                          tmp_path):
    """20 s at 4 kHz against the simulated arm: float and double libraries, same plant (RK4
    in double). The float API quantizes q itself to u_f |q| ~ 1e-7 rad; the loop must not
    amplify that (bound: ten times it)."""
    from flnn_sym.codegen.precision import FLOAT_UNIT_ROUNDOFF

    d, f = _float_and_double_loops(compiled, float_compiled, controller, FLOAT_LOOP_RATE,
                                   tmp_path)
    assert d.shape == f.shape and d.shape[0] == 80001
    deviation = float(np.abs(d[:, 1:3] - f[:, 1:3]).max())
    q_scale = 4.0          # |q| stays below 4 rad on the paper's trajectory
    assert deviation <= 10 * FLOAT_UNIT_ROUNDOFF * q_scale, deviation
    print(f"{controller}: max |e_float - e_double| over 20 s at 4 kHz = {deviation:.3g} rad")


@pytest.mark.parametrize("controller, bound", [("thm1", 2 * FIXED_STEP_THM1_1KHZ_ATOL),
                                               ("thm2", 2 * FIXED_STEP_ATOL)])
def test_float_closed_loop_at_1khz(compiled, float_compiled, controller, bound, tmp_path):
    """20 s at the default 1 kHz: there the sampled loop of Theorem 1 chatters (its
    robustifying term switches at the sample rate), so float and double part in the
    transient by far more than the rounding of q; each stays within the documented distance
    of the continuous loop (test_fixed_step_loop_vs_continuous_simulation), so they stay
    within twice it of each other. Measured (gcc 12 -O2): Theorem 1 1.45e-3 rad in the
    transient (t = 0.14 s), 4.1e-4 rad over the last quarter; Theorem 2 1.8e-4 rad, 2e-8
    rad over the last quarter."""
    d, f = _float_and_double_loops(compiled, float_compiled, controller, 1000.0, tmp_path)
    assert d.shape == f.shape and d.shape[0] == 20001
    gap = np.abs(d[:, 1:3] - f[:, 1:3]).max(axis=1)
    tail = d[:, 0] >= 15.0
    assert gap.max() <= bound, gap.max()
    assert gap[tail].max() <= gap.max()
    print(f"{controller}: max |e_float - e_double| at 1 kHz = {gap.max():.3g} rad at t = "
          f"{d[gap.argmax(), 0]:.3g} s; over t >= 15 s: {gap[tail].max():.3g} rad")


# --------------------------------------------------------------------------- torque limits
TAU_MAX = (50.0, 26.0)
"""Below the unsaturated 4 kHz loop's peaks (≈ 104 and 46 N m in Theorem 1's transient, 53 and
27 in Theorem 2's), near the 99th percentiles of its torques (≈ 50 and 26 N m)."""


@pytest.mark.fast
@pytest.mark.parametrize("tau_max", [(0.0, 1.0), (1.0, -2.0), (1.0, float("inf")),
                                     (float("nan"), 1.0), (1.0,), (1.0, 2.0, 3.0), "x", 5])
def test_bad_torque_limits_are_refused(tau_max):
    from flnn_sym.codegen.names import validate_tau_max

    with pytest.raises(CodegenError) as err:
        validate_tau_max(tau_max)
    assert str(err.value).startswith("tau_max ")


@pytest.mark.fast
def test_cli_refuses_bad_tau_max(tmp_path, capsys):
    assert main(["codegen", "--tau-max", "10", "--out", str(tmp_path / "lib")]) == 2
    assert "--tau-max" in capsys.readouterr().err
    assert not (tmp_path / "lib").exists()


def test_saturation_is_off_by_default(library):
    assert "API_TAU_MAX" not in (library / "flnn_config.h").read_text()
    assert json.loads((library / "manifest.json").read_text())["tau_max"] is None


@pytest.fixture(scope="session")
def saturated_compiled(tmp_path_factory, paper_scenario, design, gcc):
    out = tmp_path_factory.mktemp("codegen_sat") / "flnn"
    generate_library(scenario=paper_scenario, out_dir=out, design=design, tau_max=TAU_MAX,
                     test_vector_count=4)
    return compile_library(library_dir=out, build_dir=tmp_path_factory.mktemp("sat"), cc=gcc)


@pytest.mark.parametrize("controller", ["thm1", "thm2"])
def test_saturated_closed_loop_clamps_freezes_and_still_tracks(saturated_compiled, compiled,
                                                               controller, tmp_path):
    """20 s at 4 kHz with --tau-max: |tau| within the limits, W_hat unchanged by every step
    after a limited torque, and the tail error no worse than 1.5 times the free loop's."""
    runs = {}
    for name, built in (("free", compiled), ("limited", saturated_compiled)):
        path = tmp_path / f"{name}.csv"
        proc = subprocess.run([str(built.example), controller, str(path),
                               repr(FLOAT_LOOP_RATE)], check=True, capture_output=True,
                              text=True, timeout=300)
        runs[name] = (np.loadtxt(path, delimiter=",", skiprows=1), proc.stdout)
    data, stdout = runs["limited"]
    tau, w_norm = data[:-1, 5:7], data[:, 7]
    assert np.all(np.abs(tau) <= np.array(TAU_MAX))               # clamped
    at_limit = np.any(np.abs(tau) == np.array(TAU_MAX), axis=1)
    assert 0 < at_limit.sum() < 0.5 * len(at_limit), at_limit.sum()   # it did saturate
    steps = np.flatnonzero(at_limit)
    assert np.all(w_norm[steps + 1] == w_norm[steps])              # adaptation frozen
    assert " 0 faults" in stdout and " 0 saturated" not in stdout
    free_tail = np.abs(runs["free"][0][:, 1:3][data[:, 0] >= 15]).max()
    tail = np.abs(data[:, 1:3][data[:, 0] >= 15]).max()
    assert tail <= 1.5 * free_tail + 1e-3, (tail, free_tail)       # still tracks
    print(f"{controller}: {at_limit.sum()} saturated samples; tail max |e| {tail:.3g} rad "
          f"(free {free_tail:.3g})")


# --------------------------------------------------------------------------- Cortex-M4F
CORTEX_M4F_FLAGS = ("-std=c99", "-Os", "-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                    "-mfloat-abi=hard")
"""Issue 13: a Cortex-M4F-class part, single-precision FPU only."""

ARM_MAIN = """\
#include "flnn.h"
int main(void)
{
    static flnn_state s;
    static const flnn_real z[2] = {0.0f, 0.0f};
    flnn_real tau[2];
    unsigned i, bad = 0u;
    bad |= (unsigned)flnn_init(&s, FLNN_THM2);
    for (i = 0; i < 8u; ++i) {
        bad |= (unsigned)flnn_torque(&s, 0.0f, z, z, z, z, z, tau);
        bad |= (unsigned)flnn_step(&s, 2.5e-4f);
    }
    return (int)bad;
}
"""


def _arm_size(path: Path) -> dict:
    out = subprocess.run(["arm-none-eabi-size", str(path)], check=True, capture_output=True,
                         text=True).stdout.splitlines()[1].split()
    return {"text": int(out[0]), "data": int(out[1]), "bss": int(out[2])}


@pytest.mark.needs("arm-none-eabi-gcc")
def test_float_library_cross_builds_for_cortex_m4f(float_library, library, tmp_path):
    """arm-none-eabi-gcc, hard float ABI, -Os, warnings as errors: no double arithmetic
    (no __aeabi_d* software floating point), libm's float functions only, API symbols only;
    and a whole program (newlib, libm) links. The double library, for contrast, needs
    software floating point on this FPU."""
    warnings = [f for f in STRICT_CFLAGS if f.startswith("-W")]
    obj = tmp_path / "flnn.o"
    subprocess.run(["arm-none-eabi-gcc", *CORTEX_M4F_FLAGS, *warnings, "-I", str(float_library),
                    "-c", str(float_library / "flnn.c"), "-o", str(obj)], check=True)
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], check=True,
                               capture_output=True, text=True).stdout.split()
    undefined = {u for u in undefined if u != "U"}
    assert undefined <= {"sinf", "cosf", "expf", "sqrtf", "fabsf", "memcpy", "memset"}, undefined
    defined = subprocess.run(["arm-none-eabi-nm", "-g", "--defined-only", str(obj)], check=True,
                             capture_output=True, text=True).stdout.split()
    assert {d for d in defined if d.startswith("flnn")} == API_FUNCTIONS
    library_size = _arm_size(obj)
    main_c = tmp_path / "main.c"
    main_c.write_text(ARM_MAIN)
    elf = tmp_path / "controller.elf"
    subprocess.run(["arm-none-eabi-gcc", *CORTEX_M4F_FLAGS, *warnings, "-I", str(float_library),
                    str(main_c), str(obj), "--specs=nosys.specs", "-Wl,--gc-sections", "-lm",
                    "-o", str(elf)], check=True)
    program = _arm_size(elf)
    assert library_size["data"] == 0 and library_size["bss"] == 0
    assert library_size["text"] < 16 * 1024 and program["text"] + program["data"] < 64 * 1024
    double_obj = tmp_path / "flnn_double.o"
    subprocess.run(["arm-none-eabi-gcc", *CORTEX_M4F_FLAGS, "-I", str(library), "-c",
                    str(library / "flnn.c"), "-o", str(double_obj)], check=True)
    soft = subprocess.run(["arm-none-eabi-nm", "-u", str(double_obj)], check=True,
                          capture_output=True, text=True).stdout
    assert "__aeabi_dmul" in soft and "__aeabi_dmul" not in " ".join(undefined)
    print(f"Cortex-M4F, -Os: float library {library_size['text']} bytes of flash "
          f"(double: {_arm_size(double_obj)['text']}, with software floating point); a whole "
          f"program with newlib's libm: {program['text'] + program['data']} bytes of flash, "
          f"{program['data'] + program['bss']} of RAM")


@pytest.mark.needs("arm-none-eabi-gcc")
def test_make_lib_cross_builds(float_library, tmp_path):
    build = tmp_path / "make"
    shutil.copytree(float_library, build)
    flags = " ".join(CORTEX_M4F_FLAGS + ("-Wall", "-Wextra", "-Werror"))
    subprocess.run(["make", "-C", str(build), "CC=arm-none-eabi-gcc", "AR=arm-none-eabi-ar",
                    f"CFLAGS={flags}", "lib"], check=True, capture_output=True, text=True)
    assert (build / "libflnn.a").stat().st_size > 0


def test_float_make_check_uses_the_derived_tolerance(float_library, gcc, tmp_path,
                                                     paper_scenario, design):
    """make check (no RTOL argument) passes for the float library: the driver's default is
    the derived bound, baked in at generation."""
    from flnn_sym.codegen.precision import float_tolerance

    build = tmp_path / "make"
    shutil.copytree(float_library, build)
    proc = subprocess.run(["make", "-C", str(build), f"CC={gcc}",
                           f"CFLAGS={' '.join(STRICT_CFLAGS)}", "check"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "value failures: 0" in proc.stdout and "status failures: 0" in proc.stdout
    by_group = float_tolerance(csv=float_library / "test_vectors.csv", scenario=paper_scenario,
                               design=design)["by_group"]
    baked = ", ".join(repr(by_group[g]) for g in ("tau", "u_c", "f_hat", "dW_hat",
                                                 "dDelta_hat", "W_hat_next", "Delta_hat_next"))
    assert f"group_rtol[G_COUNT] = {{{baked}}};" in (float_library / "test_vectors.c").read_text()
    for group in by_group:
        assert f"max_rel_error {group} " in proc.stdout


def test_cli_codegen_real_float_and_tau_max(tmp_path, capsys):
    out = tmp_path / "lib"
    assert main(["codegen", "--controller", "thm1", "--real", "float", "--tau-max", "50,26",
                 "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["real"] == "float" and manifest["tau_max"] == [50.0, 26.0]
    config = (out / "flnn_config.h").read_text()
    assert "#define API_TAU_MAX {50.0f, 26.0f}" in config
    assert "TORQUE LIMITS" in (out / "flnn.h").read_text()


def test_float_library_under_finite_math_and_sanitizers(float_library, gcc, tmp_path):
    """The float library's checks survive -ffinite-math-only too; ASan and UBSan are quiet."""
    program = _build_with_library_flags(float_library, gcc, ["-ffinite-math-only"],
                                        tmp_path / "fm")
    result = run_test_vectors(executable=program, csv=float_library / "test_vectors.csv",
                              rtol=1.0)
    assert result["returncode"] == 0, result["stderr"][-2000:]
    assert result["status_failures"] == 0 and result["api_failures"] == 0
    built = compile_library(library_dir=float_library, build_dir=tmp_path / "san", cc=gcc,
                            cflags=STRICT_CFLAGS + SANITIZE_FLAGS, ldflags=SANITIZE_FLAGS)
    result = run_test_vectors(executable=built.test_vectors,
                              csv=float_library / "test_vectors.csv", env=_sanitizer_env(),
                              rtol=1.0)
    assert result["returncode"] == 0, result["stderr"][-2000:]
    assert "runtime error" not in result["stderr"] and result["status_failures"] == 0


# --------------------------------------------------------------------------- deployment
def _c_program(library: Path, compiled, source: str, tmp_path: Path, name: str,
               cflags: tuple[str, ...] = STRICT_CFLAGS, obj: Path | None = None) -> Path:
    """``source`` compiled against the library's header and linked with its object."""
    path = tmp_path / f"{name}.c"
    path.write_text(textwrap.dedent(source))
    program = tmp_path / name
    subprocess.run(["gcc", *cflags, "-I", str(library), "-o", str(program), str(path),
                    str(obj if obj is not None else compiled.build_dir / "flnn.o"), "-lm"],
                   check=True)
    return program


ENGINEER_CASES = """\
    #include <math.h>
    #include <stdio.h>
    #include "flnn.h"
    static void show(const char *what, flnn_status status, const double tau[2])
    {
        printf("%s %d %.17g %.17g\\n", what, (int)status, tau[0], tau[1]);
    }
    int main(void)
    {
        flnn_state s;
        const double W[FLNN_W_HAT_SIZE] = {0}, D[5] = {-0.05, 0.0, 0.0, 0.0, 0.0};
        const double q[2] = {0.8, 0.0}, z[2] = {0.0, 0.0};
        double tau[2] = {0.0, 0.0}, big[2], fast[2];
        flnn_init(&s, FLNN_THM2);
        show("negative_delta", flnn_set_weights(&s, W, D), tau);
        show("torque_after_refused_weights", flnn_torque(&s, 0.0, q, z, z, z, z, tau), tau);
        big[0] = FLNN_Q_MAX; big[1] = -FLNN_Q_MAX;
        fast[0] = FLNN_DQ_MAX; fast[1] = -FLNN_DQ_MAX;
        flnn_init(&s, FLNN_THM1);
        show("at_the_limits", flnn_torque(&s, 0.0, big, fast, z, fast, z, tau), tau);
        fast[0] = nextafter(FLNN_DQ_MAX, INFINITY);
        show("speed_beyond", flnn_torque(&s, 1.0, big, fast, z, z, z, tau), tau);
        show("latched", flnn_torque(&s, 2.0, q, z, z, z, z, tau), tau);
        show("reset", flnn_reset(&s), tau);
        show("torque", flnn_torque(&s, 3.0, q, z, z, z, z, tau), tau);
        show("h_1e6", flnn_step(&s, 1e6), tau);
        show("step_latched", flnn_step(&s, 1e-3), tau);
        flnn_reset(&s);
        show("t_nan", flnn_torque(&s, NAN, q, z, z, z, z, tau), tau);
        flnn_reset(&s);
        show("t_5", flnn_torque(&s, 5.0, q, z, z, z, z, tau), tau);
        show("t_4", flnn_torque(&s, 4.0, q, z, z, z, z, tau), tau);
        printf("fault %u\\n", s.fault);
        return 0;
    }
    """


def test_the_plausibility_cases_are_refused_and_latched(library, compiled, tmp_path):
    """A negative Delta_hat once gave tau_1 = 5.97e14 N m with OK, a speed at the input limit
    2.3e7 N m, h = 1e6 s and any t were accepted: now each has its status, a refused torque
    or step latches until reset, and at the limits the torque stays of physical size."""
    program = _c_program(library, compiled, ENGINEER_CASES, tmp_path, "cases")
    out = {}
    for line in subprocess.run([str(program)], check=True, capture_output=True,
                               text=True).stdout.splitlines():
        parts = line.split()
        out[parts[0]] = [float(v) for v in parts[1:]]
    codes = STATUS_CODES
    assert out["negative_delta"][0] == codes["ERR_WEIGHT_RANGE"]
    assert out["torque_after_refused_weights"][0] == codes["OK"]
    assert max(abs(v) for v in out["torque_after_refused_weights"][1:]) < 1e3
    assert out["at_the_limits"][0] == codes["OK"]
    assert max(abs(v) for v in out["at_the_limits"][1:]) < 1e5       # not 2.3e7 N m
    assert out["speed_beyond"] == [codes["ERR_SPEED_RANGE"], 0.0, 0.0]
    assert out["latched"] == [codes["ERR_FAULT_LATCHED"], 0.0, 0.0]
    assert out["reset"][0] == codes["OK"] and out["torque"][0] == codes["OK"]
    assert out["h_1e6"][0] == codes["ERR_PERIOD"]
    assert out["step_latched"][0] == codes["ERR_FAULT_LATCHED"]
    assert out["t_nan"][0] == codes["ERR_TIME"]
    assert out["t_5"][0] == codes["OK"] and out["t_4"][0] == codes["ERR_TIME"]
    assert out["fault"] == [codes["ERR_TIME"]]


@pytest.mark.fast
@pytest.mark.parametrize("argv, option, rule", [
    (["--real", "float", "--tau-max", "1e-50,1"], "--tau-max", "rounds to 0 in float"),
    (["--real", "float", "--tau-max", "1e39,1"], "--tau-max", "exceeds the largest float"),
    (["--tau-max", "1,1e-320"], "--tau-max", "subnormal in double"),
    (["--real", "float", "--h-max", "1e-40"], "--h-max", "subnormal in float"),
    (["--real", "float", "--ddq-max", "1e300"], "--ddq-max", "exceeds the largest float"),
    (["--q-max", "0"], "--q-max", "finite number > 0"),
    (["--dq-max", "nan"], "--dq-max", "finite number > 0"),
    (["--h-max", "soon"], "--h-max", "must be a number"),
])
def test_cli_refuses_constants_that_do_not_survive_rounding(argv, option, rule, tmp_path,
                                                            capsys):
    """--tau-max 1e-50,1 once wrote FLNN_TAU_MAX_1 0.0f (every torque clamped) and 1e39 ended
    in a traceback: every baked number is checked after the rounding to the real type."""
    assert main(["codegen", "--controller", "thm1", *argv, "--out", str(tmp_path / "lib")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flnn-sym: error: ") and option in err and rule in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "lib").exists()


@pytest.mark.parametrize("name, value, rule", [
    ("F", 1e-50, "design constant F[1,1] = 1e-50 rounds to 0 in float"),
    ("kappa", 1e39, "design constant kappa = 1e+39 exceeds the largest float"),
    ("nu", 1e-40, "design constant nu = 1e-40 is subnormal in float"),
])
def test_design_constants_are_checked_after_rounding(paper_scenario, design, tmp_path, name,
                                                     value, rule):
    import dataclasses

    field = np.asarray(getattr(design, name))
    bad = dataclasses.replace(design, **{name: value * np.eye(field.shape[0])
                                         if field.ndim == 2 else value})
    with pytest.raises(CodegenError) as err:
        generate_library(scenario=paper_scenario, out_dir=tmp_path / "lib", design=bad,
                         real="float", controllers="thm1", test_vector_count=1)
    assert err.value.field == "scenario" and rule in str(err.value), str(err.value)
    assert not (tmp_path / "lib").exists()
    from flnn_sym.codegen import baked_real

    assert baked_real("x", "x", value, "double") == value        # fine in double


@pytest.mark.needs("cmake")
def test_cmake_package_has_a_version(library, gcc, tmp_path):
    """find_package(flnn 0.1 REQUIRED) once failed (no version file): now 0.1 is found and
    another minor or major version is refused."""
    from flnn_sym.codegen.sources import version_parts

    major, minor, _ = version_parts()
    build, prefix = tmp_path / "build", tmp_path / "usr"
    env = dict(os.environ, CC=gcc)
    for command in (["cmake", "-S", str(library), "-B", str(build)],
                    ["cmake", "--build", str(build), "--target", "flnn"],
                    ["cmake", "--install", str(build), "--prefix", str(prefix)]):
        proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (prefix / "lib" / "cmake" / "flnn" / "flnnConfigVersion.cmake").exists()
    for wanted, ok in ((f"{major}.{minor}", True), (f"{major}.{minor + 1}", False),
                       (f"{major + 1}.0", False)):
        app = tmp_path / f"app_{wanted}"
        app.mkdir()
        (app / "CMakeLists.txt").write_text(
            "cmake_minimum_required(VERSION 3.11)\nproject(app LANGUAGES C)\n"
            f"find_package(flnn {wanted} REQUIRED)\n")
        proc = subprocess.run(["cmake", "-S", str(app), "-B", str(app / "build"),
                               f"-DCMAKE_PREFIX_PATH={prefix}"], capture_output=True, text=True,
                              env=env, timeout=300)
        assert (proc.returncode == 0) == ok, (wanted, proc.stdout + proc.stderr)
        if not ok:
            assert "version" in (proc.stdout + proc.stderr).lower()


# The arithmetic guard: each combination is refused at compile time (gcc's macros, clang's
# __FAST_MATH__), refused by flnn_init's self-test (clang's parts of -ffast-math, gcc's
# -fsingle-precision-constant), or harmless, and then every check holds.
FLAG_MATRIX = [
    ("gcc", "-ffast-math", "compile"),
    ("gcc", "-ffast-math -fno-finite-math-only", "compile"),
    ("gcc", "-ffast-math -fsigned-zeros", "compile"),
    ("gcc", "-Ofast", "compile"),
    ("gcc", "-funsafe-math-optimizations", "compile"),
    ("gcc", "-fassociative-math -fno-signed-zeros -fno-trapping-math", "compile"),
    ("gcc", "-freciprocal-math", "compile"),
    ("gcc", "-fno-signed-zeros", "compile"),
    ("gcc", "-fsingle-precision-constant", "init"),
    ("gcc", "-ffinite-math-only -fno-math-errno -fno-trapping-math", "works"),
    ("gcc", "-ffp-contract=fast", "works"),
    ("clang", "-ffast-math", "compile"),
    ("clang", "-ffast-math -fno-associative-math", "init"),
    ("clang", "-ffast-math -fno-finite-math-only", "init"),
    ("clang", "-ffast-math -fsigned-zeros", "init"),
    ("clang", "-fassociative-math -fno-signed-zeros -fno-trapping-math", "init"),
    ("clang", "-freciprocal-math", "init"),
    ("clang", "-fno-signed-zeros", "init"),
    ("clang", "-funsafe-math-optimizations", "init"),
    ("clang", "-ffinite-math-only -fno-honor-nans -fno-honor-infinities", "works"),
    ("clang", "-ffp-contract=fast", "works"),
]


@pytest.mark.needs("clang")
def test_the_arithmetic_guard_holds_under_every_flag_combination(library, tmp_path):
    """-ffast-math -fno-finite-math-only, -ffast-math -fsigned-zeros and clang's -ffast-math
    -fno-associative-math once slipped past the #error: a combination that changes the
    arithmetic is now refused when compiled or when initialised (FLNN_ERR_BUILD), and under
    a harmless one the test vectors and every check of the API pass."""
    results = {}
    driver = {}
    for cc in ("gcc", "clang"):                   # the driver without flags, compiled once
        driver[cc] = tmp_path / f"test_vectors_{cc}.o"
        subprocess.run([cc, *STRICT_CFLAGS, "-I", str(library), "-c",
                        str(library / "test_vectors.c"), "-o", str(driver[cc])], check=True)
    for cc, flags, _ in FLAG_MATRIX:
        build = tmp_path / f"{cc}{len(results)}"
        build.mkdir()
        obj = build / "flnn.o"
        proc = subprocess.run([cc, "-std=c99", "-O2", *flags.split(), "-I", str(library), "-c",
                               str(library / "flnn.c"), "-o", str(obj)], capture_output=True,
                              text=True)
        if proc.returncode != 0:
            assert "IEEE 754 arithmetic" in proc.stderr, proc.stderr
            results[(cc, flags)] = "compile"
            continue
        program = build / "test_vectors"
        subprocess.run([cc, "-o", str(program), str(driver[cc]), str(obj), "-lm"], check=True)
        result = run_test_vectors(executable=program, csv=library / "test_vectors.csv")
        if "api: FAILED init\n" in result["stderr"]:
            results[(cc, flags)] = "init"
            assert result["returncode"] == 1
            continue
        assert result["returncode"] == 0, (cc, flags, result["stderr"][-1500:])
        assert result["status_failures"] == 0 and result["api_failures"] == 0
        results[(cc, flags)] = "works"
    assert results == {(cc, flags): want for cc, flags, want in FLAG_MATRIX}


def _warning_free(cc: str, flags: tuple[str, ...], library: Path, files: list[str],
                  tmp_path: Path) -> None:
    # clang warns before optimising (-fsyntax-only suffices); gcc's -Wnull-dereference and
    # the like need its optimiser
    output = ["-fsyntax-only"] if cc == "clang" else ["-O2", "-c", "-o", str(tmp_path / "x.o")]
    for name in files:
        proc = subprocess.run([cc, "-std=c99", *flags, "-I", str(library), str(library / name),
                               *output], capture_output=True, text=True)
        assert proc.returncode == 0 and "warning" not in proc.stderr, (cc, name, proc.stderr)


SHIPPED_C = ["flnn.c", "main.c", "test_vectors.c", "flnn_casadi.c", "flnn_plant.c"]
"""Every C file a generated library ships."""


@pytest.mark.parametrize("real", ["double", "float"])
def test_every_shipped_c_file_is_gcc_warning_free(library, float_library, gcc, real,
                                                 tmp_path):
    """flnn_casadi.c once failed gcc -Wall -Wextra -Werror with 20 unused parameters,
    flnn_plant.c with 8: every shipped file compiles under the documented set."""
    _warning_free(gcc, GCC_WARNINGS, library if real == "double" else float_library,
                  SHIPPED_C, tmp_path)


@pytest.mark.needs("clang")
@pytest.mark.parametrize("real", ["double", "float"])
def test_every_shipped_c_file_is_clang_weverything_clean(library, float_library, real,
                                                        tmp_path):
    """clang -Weverything -Werror once failed on the library itself."""
    _warning_free("clang", CLANG_WARNINGS, library if real == "double" else float_library,
                  SHIPPED_C, tmp_path)


@pytest.mark.needs("arm-none-eabi-gcc")
def test_the_library_is_warning_free_for_cortex_m4f(float_library, tmp_path):
    _warning_free("arm-none-eabi-gcc", CORTEX_M4F_FLAGS + GCC_WARNINGS + ("-fshort-enums",),
                  float_library, ["flnn.c"], tmp_path)


def test_status_and_state_do_not_depend_on_short_enums(library, gcc, tmp_path):
    """The status and controller types are 4-byte integers: an object built with
    -fshort-enums and a program built without (and the other way round) agree."""
    for lib_flags, main_flags in ((["-fshort-enums"], []), ([], ["-fshort-enums"])):
        build = tmp_path / ("lib_short" if lib_flags else "main_short")
        build.mkdir()
        obj = build / "flnn.o"
        subprocess.run([gcc, *STRICT_CFLAGS, *lib_flags, "-I", str(library), "-c",
                        str(library / "flnn.c"), "-o", str(obj)], check=True)
        program = build / "test_vectors"
        subprocess.run([gcc, *STRICT_CFLAGS, *main_flags, "-I", str(library), "-o",
                        str(program), str(library / "test_vectors.c"), str(obj), "-lm"],
                       check=True)
        result = run_test_vectors(executable=program, csv=library / "test_vectors.csv")
        assert result["returncode"] == 0, result["stderr"][-1500:]
        assert result["api_failures"] == 0 and result["status_failures"] == 0


STATE_BYTES = """\
    #include <stdio.h>
    #include <string.h>
    #include "flnn.h"
    int main(void)
    {
        flnn_state a, b;
        unsigned char image[FLNN_IMAGE_SIZE];
        const double q[2] = {0.3, -0.2}, z[2] = {0.0, 0.0};
        double tau[2], W[FLNN_W_HAT_SIZE], D[5] = {0.5, 0.25, 0.0, 1.0, 2.0};
        size_t i;
        memset(&a, 0x00, sizeof a);
        memset(&b, 0xA5, sizeof b);
        flnn_init(&a, FLNN_THM2);
        flnn_init(&b, FLNN_THM2);
        printf("init_bytes_equal %d\\n", memcmp(&a, &b, sizeof a) == 0);
        for (i = 0; i < FLNN_W_HAT_SIZE; ++i) W[i] = 0.125 * (double)i - 1.0;
        flnn_set_weights(&a, W, D);
        flnn_torque(&a, 1.25, q, z, z, z, z, tau);
        flnn_step(&a, 1e-3);
        flnn_step(&a, -1.0);               /* latch a fault: the image keeps it */
        printf("save %d\\n", (int)flnn_save(&a, image, sizeof image));
        printf("image ");
        for (i = 0; i < sizeof image; ++i) printf("%02x", image[i]);
        printf("\\nW ");
        for (i = 0; i < FLNN_W_HAT_SIZE; ++i) printf("%.17g ", a.W_hat[i]);
        printf("\\nD ");
        for (i = 0; i < 5; ++i) printf("%.17g ", a.Delta_hat[i]);
        printf("\\nversion %u %s\\n", flnn_version_number(), flnn_design_sha256());
        return 0;
    }
    """

RESTORE = """\
    #include <stdio.h>
    #include <stdlib.h>
    #include "flnn.h"
    int main(int argc, char **argv)
    {
        flnn_state s;
        unsigned char image[4096];
        size_t n = 0;
        const char *hex = argv[1];
        (void)argc;
        while (hex[2 * n] && hex[2 * n + 1]) {
            unsigned v;
            sscanf(hex + 2 * n, "%2x", &v);
            image[n++] = (unsigned char)v;
        }
        printf("%d\\n", (int)flnn_restore(&s, image, n));
        return 0;
    }
    """


def test_the_save_image_is_what_the_header_says(library, compiled, design, tmp_path):
    """Read back in Python, independently: magic, format, real bits, version, design hash,
    fault, the numbers, zlib's CRC-32; a corrupted or foreign image is refused."""
    import struct
    import zlib

    from flnn_sym.codegen import design_sha256
    from flnn_sym.codegen.sources import version_parts

    dump = _c_program(library, compiled, STATE_BYTES, tmp_path, "dump")
    lines = dict(line.split(" ", 1) for line in subprocess.run(
        [str(dump)], check=True, capture_output=True, text=True).stdout.splitlines())
    assert lines["init_bytes_equal"] == "1"       # no byte of the state is left undefined
    image = bytes.fromhex(lines["image"])
    major, minor, patch = version_parts()
    number = major * 1_000_000 + minor * 1000 + patch
    assert len(image) == 56 + (18 + 5 + 1) * 8 + 4
    assert image[:4] == b"FLNS" and struct.unpack("<HH", image[4:8]) == (1, 64)
    assert struct.unpack("<II", image[8:16]) == (number, 2)
    assert image[16:48] == bytes.fromhex(design_sha256(design))
    assert struct.unpack("<II", image[48:56]) == (STATUS_CODES["ERR_PERIOD"], 0)
    numbers = struct.unpack("<24d", image[56:56 + 24 * 8])
    assert list(numbers[:18]) == [float(v) for v in lines["W"].split()]
    assert list(numbers[18:23]) == [float(v) for v in lines["D"].split()]
    assert numbers[23] == 1.25                                     # t of the last torque
    assert struct.unpack("<I", image[-4:])[0] == zlib.crc32(image[:-4])
    assert lines["version"].split() == [str(number), design_sha256(design)]
    restore = _c_program(library, compiled, RESTORE, tmp_path, "restore")

    def status(data: bytes) -> int:
        return int(subprocess.run([str(restore), data.hex()], check=True, capture_output=True,
                                  text=True).stdout)

    def sealed(data: bytes) -> bytes:
        return data[:-4] + struct.pack("<I", zlib.crc32(data[:-4]))

    assert status(image) == STATUS_CODES["OK"]
    assert status(image[:-1]) == STATUS_CODES["ERR_IMAGE"]                   # truncated
    assert status(image[:100] + bytes([image[100] ^ 4]) + image[101:]) == \
        STATUS_CODES["ERR_IMAGE"]                                          # corrupted
    foreign = bytearray(image)
    foreign[16] ^= 0xFF                                                    # another design
    assert status(sealed(bytes(foreign))) == STATUS_CODES["ERR_IMAGE_FOREIGN"]
    foreign = bytearray(image)
    foreign[8:12] = struct.pack("<I", number + 1)                          # another version
    assert status(sealed(bytes(foreign))) == STATUS_CODES["ERR_IMAGE_FOREIGN"]
    negative = bytearray(image)
    negative[56 + 18 * 8:56 + 19 * 8] = struct.pack("<d", -0.5)           # Delta_hat_1 < 0
    assert status(sealed(bytes(negative))) == STATUS_CODES["ERR_IMAGE"]


def _stack_chains(obj: Path, su: Path, objdump: str, return_address: int) -> dict[str, int]:
    """Per function of ``obj``: its frame (-fstack-usage) plus the deepest chain of the
    functions of ``obj`` it calls or jumps to (objdump), ``return_address`` bytes per call
    where the compiler's count leaves it out."""
    import re
    from collections import defaultdict

    frames = {}
    for line in su.read_text().splitlines():
        where, size, kind = line.split("\t")
        assert kind == "static" or "bounded" in kind, line           # no VLA, no alloca
        frames[where.rsplit(":", 1)[-1]] = int(size)
    text = subprocess.run([objdump, "-d", str(obj)], check=True, capture_output=True,
                          text=True).stdout
    calls, current = defaultdict(set), None
    for line in text.splitlines():
        head = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if head:
            current = head.group(1)
            calls[current]
            continue
        call = re.search(r"\s(?:call|bl|blx|b\.w|b|jmp)(?:\s+\S+)?\s+[0-9a-f]+ <([^>+]+)>\s*$",
                         line)
        if call and current and call.group(1) != current:
            calls[current].add(call.group(1))

    def chain(f, seen=()):
        deeper = [chain(g, seen + (f,)) for g in calls[f] if g in calls and g not in seen]
        return frames.get(f, 0) + return_address + max(deeper, default=0)

    return {f: chain(f) for f in calls}


@pytest.mark.needs("clang", "arm-none-eabi-gcc")
@pytest.mark.parametrize("real", ["double", "float"])
def test_the_headers_stack_bounds_hold(library, float_library, real, tmp_path):
    """FLNN_STACK_*: measured with -fstack-usage and the object's call graph (gcc and clang
    on x86-64 for the double library, arm-none-eabi-gcc on a Cortex-M4F for the float one,
    at -O0, -O2 and -Os), every API call's deepest chain of the library's frames stays
    within the header's number."""
    import re

    lib = library if real == "double" else float_library
    header = (lib / "flnn.h").read_text()
    bound = {name: int(re.search(rf"#define FLNN_STACK_{name} (\d+)", header).group(1))
             for name in ("TORQUE", "STEP", "SAVE", "RESTORE", "INIT", "MAX")}
    which = {"flnn_torque": "TORQUE", "flnn_step": "STEP", "flnn_save": "SAVE",
             "flnn_restore": "RESTORE"}
    assert bound["MAX"] == max(v for k, v in bound.items() if k != "MAX")
    worst: dict[str, int] = {}
    arm = ("arm-none-eabi-gcc", CORTEX_M4F_FLAGS[2:], "arm-none-eabi-objdump", 0)
    targets = ([("gcc", (), "objdump", 0), ("clang", (), "objdump", 8)] if real == "double"
               else [arm])                          # float is the Cortex-M4F's library
    for cc, flags, objdump, ret in targets:
        for level in ("-O0", "-O2", "-Os"):
            build = tmp_path / f"{cc}{level}"
            build.mkdir()
            obj = build / "flnn.o"
            subprocess.run([cc, "-std=c99", level, *flags, "-fstack-usage", "-I", str(lib),
                            "-c", str(lib / "flnn.c"), "-o", str(obj)], check=True)
            chains = _stack_chains(obj, build / "flnn.su", objdump, ret)
            for name in API_FUNCTIONS:
                used = chains[name]
                limit = bound[which.get(name, "INIT")]
                assert used <= limit, (cc, level, name, used, limit)
                worst[name] = max(worst.get(name, 0), used)
    assert worst["flnn_torque"] > 200          # measured, not a broken count
    print(f"{real}: stack measured (worst of gcc/clang/ARM, -O0/-O2/-Os) {worst}; header "
          f"{bound}")
