"""Same seed, same bits, on every x86-64 CPU with AVX2: the numeric pins.

The CPU build of torch picks its kernels at run time by instruction set: MKL (matrix
products), oneDNN (convolutions) and ATen's own vectorised loops (exp, softmax, sums) take
AVX-512 code where the CPU has it and AVX2 code where it does not, and the two sum in a
different order. A seed then fixes a run's bits only on one CPU model. numpy does the same
with its BLAS (OpenBLAS) and its ufunc loops. Each library has a switch that caps the
instruction set or asks for reproducible results; :func:`pin` sets them all to the AVX2
level, which every x86-64 CPU of the last ten years has. ``import kgrl_min`` calls it, so
every entry point (the CLIs, the sweep's workers, chapters, proofs, tests, benchmarks) is
pinned before torch runs its first operation.

* The switches are environment variables that each library reads once, at its first use
  (numpy's two: when numpy is imported). Setting them after ``import torch`` still works as
  long as no tensor operation ran; :func:`state` says what is in force.
* ``KGRL_NUMERICS=portable`` (the default) gives the same bits on every x86-64 CPU with
  AVX2, Intel or AMD; ``avx2`` takes MKL's AVX2 path instead (the same bits across one
  vendor's CPUs, faster for SAC's wide layers); ``fast`` leaves the libraries their own
  choice (bits then depend on the CPU model). A variable you set yourself is kept, with a
  one-line note on stderr. Either way the run's provenance records what was in force.
* Threads: one torch thread is the default of every trainer (``--threads``); a different
  count sums in a different order too. The run's config records it beside the pins.
  numpy's OpenBLAS gets one thread as well (``OPENBLAS_NUM_THREADS=1`` unless set): the
  Fetch networks multiply through it (:func:`kgrl_min.nets.blas_matmul`, at about three
  times MKL's portable speed), and measured here, its products come out with other bits
  on two threads than on one.
"""
from __future__ import annotations

import os
import platform
import sys

MODES = ("portable", "avx2", "fast")

#: variable -> the portable value; each line says what it pins
PINS = {
    # MKL's conditional numerical reproducibility, its vendor-neutral code path: measured
    # (benchmarks/numerics_cost.py's notes), its "AVX2" path still takes other branches on
    # Intel than on AMD, and so gives other bits
    "MKL_CBWR": "COMPATIBLE",
    # oneDNN (torch's convolutions): JIT kernels no wider than AVX2, fp32 math kept fp32
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "ONEDNN_DEFAULT_FPMATH_MODE": "STRICT",
    # ATen's vectorised loops (elementwise math, reductions, softmax)
    "ATEN_CPU_CAPABILITY": "avx2",
    # numpy's BLAS (read when numpy loads): the AVX2 kernels
    "OPENBLAS_CORETYPE": "Haswell",
    # numpy's own SIMD loops (read when numpy loads): none of its AVX-512 builds
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}
#: ``KGRL_NUMERICS=avx2``: the same pins but MKL's AVX2 path, which keeps bits equal across
#: the CPUs of one vendor (AVX2 or AVX-512) and costs little speed, where the portable one
#: costs SAC's wide layers much more (benchmarks/numerics_cost.py)
AVX2_PINS = {**PINS, "MKL_CBWR": "AVX2,STRICT"}
#: read when numpy is imported: too late to pin in a process that imported numpy first
NUMPY_VARS = ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")

_STATE: dict = {}


def cpu_info() -> dict:
    """The CPU model, vendor and the instruction sets that decide the kernels."""
    info = {"machine": platform.machine(), "model": None, "vendor": None}
    flags: set[str] = set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                key, value = key.strip(), value.strip()
                if key == "model name" and info["model"] is None:
                    info["model"] = value
                elif key == "vendor_id" and info["vendor"] is None:
                    info["vendor"] = value
                elif key == "flags" and not flags:
                    flags = set(value.split())
                if info["model"] and info["vendor"] and flags:
                    break
    except OSError:  # not Linux: the platform module's word is all there is
        info["model"] = platform.processor() or None
    info["avx2"] = "avx2" in flags if flags else None
    info["avx512f"] = "avx512f" in flags if flags else None
    return info


def pin(environ=None) -> dict:
    """Set the portable pins (``KGRL_NUMERICS=portable``, the default); see the module doc.

    Returns what was decided: the mode, the variables set, the ones the user had set
    otherwise (kept, with a note), and whether numpy was already loaded. Safe to call
    again: the first call decides.
    """
    if _STATE and environ is None:
        return _STATE
    env = os.environ if environ is None else environ
    mode = env.get("KGRL_NUMERICS", "portable")
    if mode not in MODES:  # the safest choice, said in one line (an import cannot exit 2)
        print(f"kgrl_min: KGRL_NUMERICS={mode!r} is none of {', '.join(MODES)}; using "
              "portable", file=sys.stderr)
        mode = "portable"
    decided = {"mode": mode, "set": [], "user": {}, "numpy_loaded_first": False}
    # one BLAS thread, as one torch thread; read when numpy loads. Measured: a product's
    # bits differ between one and two OpenBLAS threads, so the count is part of the pins
    if "OPENBLAS_NUM_THREADS" not in env:
        env["OPENBLAS_NUM_THREADS"] = "1"
    if mode in ("portable", "avx2"):
        pins = PINS if mode == "portable" else AVX2_PINS
        cpu = cpu_info()
        if cpu["avx2"] is False:  # pinning AVX2 kernels on a CPU without AVX2 would crash
            decided["mode"] = "unpinned (no AVX2)"
        else:
            decided["numpy_loaded_first"] = "numpy" in sys.modules
            for var, value in pins.items():
                have = env.get(var)
                if have is None:
                    env[var] = value
                    decided["set"].append(var)
                elif have != value:
                    decided["user"][var] = have
            if decided["numpy_loaded_first"] and not _numpy_pinned(_numpy_simd()):
                print("kgrl_min: numpy was imported before kgrl_min, so its AVX-512 loops "
                      "are not pinned; import kgrl_min first for bits that are the same "
                      "on every CPU", file=sys.stderr)
            if decided["user"]:
                mine = ", ".join(f"{k}={v}" for k, v in decided["user"].items())
                print(f"kgrl_min: keeping your {mine} ({mode} pins: "
                      f"{', '.join(f'{k}={pins[k]}' for k in decided['user'])}); "
                      "bits may then differ on another CPU", file=sys.stderr)
    if environ is None:
        _STATE.update(decided)
    return decided


def _numpy_simd() -> list[str] | None:
    """numpy's SIMD levels in use (None: a numpy that does not say)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        return None
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def _numpy_pinned(simd) -> bool:
    """numpy runs none of its AVX-512 loops (true on a CPU without them, too)."""
    return simd is not None and not any(f in simd for f in _NUMPY_WIDE)


_NUMPY_WIDE = ("X86_V4", "AVX512F", "AVX512_SKX", "AVX512_ICL", "AVX512_SPR")


def state() -> dict:
    """What is in force now, for provenance: mode, pins, torch's kernel level, numpy's
    SIMD level, threads and the CPU (imports torch and numpy)."""
    import numpy as np
    import torch

    decided = pin()
    numpy_simd = _numpy_simd()
    portable = decided["mode"] == "portable" and not decided["user"]
    return {
        "mode": decided["mode"],
        "portable": portable and _numpy_pinned(numpy_simd),
        "pins": {var: os.environ.get(var) for var in PINS},
        # numpy's BLAS multiplies the Fetch networks (kgrl_min.nets.blas_matmul); its
        # thread count changes how it sums
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "user_set": dict(decided["user"]),
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "numpy_simd": numpy_simd,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "cpu": cpu_info(),
    }
