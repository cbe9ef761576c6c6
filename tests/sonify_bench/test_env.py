"""The benchmark environment: the BLAS-slowing variables are found, removed from a child's
environment, and reported; the child flag stops a second re-run."""

import os
from pathlib import Path

from sonify.bench.env import (BLAS_SLOWDOWN_VARS, CHILD_FLAG, PACKAGE_ROOT, clean_env, needs_clean_rerun,
                              slowdown_vars)

SLOW = {"OPENBLAS_L2_SIZE": "1", "OPENBLAS_CORETYPE": "haswell", "HOME": "/h"}


def test_slowdown_vars_in_fixed_order():
    assert slowdown_vars(SLOW) == ["OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"]
    assert slowdown_vars({"HOME": "/h"}) == []
    assert set(BLAS_SLOWDOWN_VARS) == {"OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"}


def test_rerun_only_once_and_only_when_needed():
    assert needs_clean_rerun(SLOW)
    assert not needs_clean_rerun({**SLOW, CHILD_FLAG: "1"})
    assert not needs_clean_rerun({"HOME": "/h", "OPENBLAS_NUM_THREADS": "1"})
    assert needs_clean_rerun({"HOME": "/h"})  # BLAS on more than one thread: re-run on one
    assert needs_clean_rerun({"HOME": "/h", "OPENBLAS_NUM_THREADS": "2"})


def test_clean_env_removes_the_variables_and_adds_extra():
    env, unset = clean_env(SLOW, OMP_NUM_THREADS="1")
    assert unset == ["OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE"]
    assert env == {"HOME": "/h", "OMP_NUM_THREADS": "1"}
    assert "OPENBLAS_CORETYPE" in SLOW  # the input mapping is untouched


def test_clean_env_puts_this_package_first_on_pythonpath():
    env, _ = clean_env({"PYTHONPATH": "/elsewhere"}, pythonpath=True)
    first, rest = env["PYTHONPATH"].split(os.pathsep, 1)
    assert rest == "/elsewhere"
    assert (Path(first) / "sonify" / "__init__.py").is_file() and Path(first) == PACKAGE_ROOT
    env, _ = clean_env({}, pythonpath=True)
    assert env["PYTHONPATH"] == str(PACKAGE_ROOT)
