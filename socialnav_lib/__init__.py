"""socialnav_lib: a replication of "Trajectory Learning with Graph Representations for Social
Robot Navigation" (Kartal, Kilic, Yildirim, Ugur).

The world (``socialnav_lib.world.sim``, ``scenarios``) and the methods (``gfae``, ``cnmp``, ``bc``,
``diffusion``) meet only through the batched :class:`~socialnav_lib.world.rollout.Policy` interface;
``metrics`` and ``stats`` turn episode records into the paper's tables.

Importing the package pins the CPU kernels (:func:`pin_cpu_kernels`): torch's ATen, oneDNN, MKL
and numpy each pick their vectorised code by the CPU they run on, and code for another instruction
set rounds differently; on x86-64 every library is held to AVX2 here, so that the same seed gives
the same numbers on every host that has AVX2 (docs/protocol.md, Reproducibility). The package is
imported before numpy or torch by every process of the pipeline (its entry points, the workers it
spawns and the notebooks' kernels, which inherit the environment set here).
"""

import os
import platform

__version__ = "0.1.0"

PIN_VARIABLE = "SOCIALNAV_CPU_PIN"
"""``off`` leaves every library its own choice of kernels (to time the pin, or on a host where it
fails); unset or ``avx2``: the pin; any other value is a ValueError at import."""
ATEN_VARIABLE = "SOCIALNAV_ATEN_CAPABILITY"
"""Within the pin, another ATen capability (``default``, ``avx512``): the one float-level
perturbation of the robustness run (docs/protocol.md, Reproducibility); unset: ``avx2``."""

CPU_PIN = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "DNNL_MAX_CPU_ISA": "AVX2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}
"""What the pin sets, overriding the environment: torch's own kernels (ATen), its convolutions
(oneDNN, both names of the variable), its BLAS (MKL), and numpy's dispatched loops (numpy 2's
feature groups above AVX2; a name a CPU lacks is ignored)."""
CPU_PIN_DEFAULTS = {"OPENBLAS_CORETYPE": "Haswell"}
"""Set only where the environment sets nothing: numpy's BLAS (OpenBLAS) at its AVX2 kernels. A
machine may set its own core type to avoid an OpenBLAS bug; the pin does not overrule it."""


def pin_cpu_kernels(environ: dict | None = None) -> dict[str, str]:
    """Set the CPU pin in ``environ`` (default ``os.environ``) and return what it set; nothing on
    a CPU other than x86-64 or with ``SOCIALNAV_CPU_PIN=off``. It takes effect in a process that
    has not imported numpy or torch yet, and in every process started after it."""
    env = os.environ if environ is None else environ
    choice = env.get(PIN_VARIABLE, "avx2")
    if choice not in ("avx2", "off"):
        raise ValueError(f"{PIN_VARIABLE}={choice!r}: expected 'avx2' (the pin) or 'off'")
    if choice == "off" or platform.machine().lower() not in ("x86_64", "amd64"):
        return {}
    pin = dict(CPU_PIN, ATEN_CPU_CAPABILITY=env.get(ATEN_VARIABLE, "avx2"))
    env.update(pin)
    for name, value in CPU_PIN_DEFAULTS.items():
        pin[name] = env.setdefault(name, value)
    return pin


pin_cpu_kernels()
