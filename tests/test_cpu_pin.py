"""The CPU pin (``socialnav_lib.pin_cpu_kernels``): what it sets, that it overrides what the
environment asks for, and that it is what makes a result the same under other kernels."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

import socialnav_lib
from socialnav_lib import pipeline

x86 = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="the pin is for x86-64"
)


@x86
def test_the_pin_overrides_the_environment_but_not_a_machines_openblas_core():
    env = {"ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41"}
    pin = socialnav_lib.pin_cpu_kernels(env)
    assert env["ATEN_CPU_CAPABILITY"] == "avx2" and env["ONEDNN_MAX_CPU_ISA"] == "AVX2"
    assert env["NPY_DISABLE_CPU_FEATURES"].split()[0] == "X86_V4"
    assert env["OPENBLAS_CORETYPE"] == "Haswell" and pin == {k: env[k] for k in pin}
    kept = {"OPENBLAS_CORETYPE": "Zen"}
    socialnav_lib.pin_cpu_kernels(kept)
    assert kept["OPENBLAS_CORETYPE"] == "Zen"  # a machine's own workaround is left alone
    perturbed = {socialnav_lib.ATEN_VARIABLE: "default"}
    socialnav_lib.pin_cpu_kernels(perturbed)
    assert perturbed["ATEN_CPU_CAPABILITY"] == "default"
    assert perturbed["ONEDNN_MAX_CPU_ISA"] == "AVX2"  # the rest of the pin holds


def test_the_pin_can_be_turned_off_and_names_a_bad_value():
    off = {socialnav_lib.PIN_VARIABLE: "off", "ATEN_CPU_CAPABILITY": "default"}
    assert socialnav_lib.pin_cpu_kernels(off) == {}
    assert off["ATEN_CPU_CAPABILITY"] == "default"
    with pytest.raises(ValueError, match="SOCIALNAV_CPU_PIN='avx512'"):
        socialnav_lib.pin_cpu_kernels({socialnav_lib.PIN_VARIABLE: "avx512"})


SOFTMAX = (
    "import socialnav_lib, torch, numpy as np\n"
    "x = torch.linspace(-30, 30, 100003, dtype=torch.float32).sin() * 7\n"
    "y = x.softmax(0) + x.tanh() + x.exp().log1p()\n"
    "print(y.double().sum().item().hex(), torch.backends.cpu.get_cpu_capability())\n"
)
"""A computation whose ATen kernels round differently by instruction set (softmax, tanh, exp)."""


def _run(code: str, **env: str) -> list[str]:
    environ = {k: v for k, v in os.environ.items() if not k.startswith("SOCIALNAV_")}
    out = subprocess.run(
        [sys.executable, "-c", code], env=environ | env, capture_output=True, text=True, check=True
    )
    return out.stdout.split()


@x86
def test_a_process_asking_for_other_kernels_computes_with_the_pinned_ones():
    pinned = _run(SOFTMAX)
    if pinned[1] != "AVX2":
        pytest.skip(f"this CPU runs {pinned[1]}: no AVX2")
    assert _run(SOFTMAX, ATEN_CPU_CAPABILITY="default") == pinned
    unpinned = _run(SOFTMAX, ATEN_CPU_CAPABILITY="default", SOCIALNAV_CPU_PIN="off")
    assert unpinned[1] == "DEFAULT" and unpinned[0] != pinned[0]  # the pin is what holds it


@x86
def test_a_process_that_imports_the_package_first_records_the_pinned_kernels():
    code = (
        "from socialnav_lib import pipeline\n"
        "k = pipeline.cpu_kernels()\n"
        "print(k['variables']['ATEN_CPU_CAPABILITY'], k['aten_capability'], "
        "'X86_V4' in k['numpy_dispatch'], repr(pipeline.cpu_pin_problem(k)))\n"
    )
    asked, in_use, numpy_v4, problem = _run(code, ATEN_CPU_CAPABILITY="default")
    assert (asked, numpy_v4) == ("avx2", "False")
    if in_use == "AVX2":
        assert problem == "''"
    kernels = pipeline.cpu_kernels()
    late = dict(kernels, aten_capability="AVX2", numpy_dispatch=["X86_V3", "X86_V4"])
    assert "numpy dispatches X86_V4" in pipeline.cpu_pin_problem(late)
    assert "the CPU pin is off" in pipeline.cpu_pin_problem(dict(kernels, variables={}))
    off = dict(kernels["variables"], SOCIALNAV_CPU_PIN="off")
    assert "SOCIALNAV_CPU_PIN=off" in pipeline.cpu_pin_problem(dict(kernels, variables=off))
    other = dict(kernels, aten_capability="DEFAULT", numpy_dispatch=[])
    assert "ATen runs DEFAULT kernels" in pipeline.cpu_pin_problem(other)
