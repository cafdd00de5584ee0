"""Choice of the Mitsuba 3 variant for the validation (docs/design.md "Ground truth").

`llvm_ad_rgb` needs an LLVM shared library that Dr.Jit can load at run time; the project
uses Debian's `libllvm19` (which `setup_venv.sh` installs when it is missing, as root or with
sudo). Without a loadable LLVM the validation falls back to `scalar_rgb`, which needs nothing
but runs the Python BSDF plugin once per ray (slower, same results within Monte Carlo noise).

Dr.Jit looks for LLVM when it is first imported, so the library path is fixed here before the
import: `DRJIT_LIBLLVM_PATH` when the caller set it, else Debian's libLLVM 19 when present,
else Dr.Jit's own search (which may find another LLVM the machine has).
"""

import os

# Where Debian 12's `libllvm19` puts the library (`dpkg -L libllvm19`).
DEBIAN_LIBLLVM19 = tuple(
    f"/usr/lib/{arch}/{name}"
    for arch in ("x86_64-linux-gnu", "aarch64-linux-gnu")
    for name in ("libLLVM-19.so", "libLLVM.so.19.1")
)

VARIANTS = ("llvm_ad_rgb", "scalar_rgb")


def _pin_llvm_path():
    """Sets DRJIT_LIBLLVM_PATH to Debian's libLLVM 19 unless the caller chose one; returns the
    path Dr.Jit will be told about, or None when it searches by itself."""
    chosen = os.environ.get("DRJIT_LIBLLVM_PATH")
    if chosen:
        return chosen
    for p in DEBIAN_LIBLLVM19:
        if os.path.exists(p):
            os.environ["DRJIT_LIBLLVM_PATH"] = p
            return p
    return None


def select_variant(requested=None):
    """Activates and returns a Mitsuba variant, with a dict describing the choice.

    `requested` is None or "auto" (llvm_ad_rgb when Dr.Jit's LLVM backend loads, else
    scalar_rgb), or one of VARIANTS; a requested llvm_ad_rgb without a loadable LLVM is a
    RuntimeError naming the variant and the library path tried.
    """
    if requested not in (None, "auto") and requested not in VARIANTS:
        raise ValueError(f"--variant must be auto or one of {', '.join(VARIANTS)}, got {requested!r}")
    llvm_path = _pin_llvm_path()
    import drjit as dr
    import mitsuba as mi

    llvm_ok = bool(dr.has_backend(dr.JitBackend.LLVM))
    if requested in (None, "auto"):
        variant = "llvm_ad_rgb" if llvm_ok else "scalar_rgb"
    else:
        variant = requested
    if variant == "llvm_ad_rgb" and not llvm_ok:
        raise RuntimeError(
            f"variant llvm_ad_rgb: Dr.Jit found no LLVM library "
            f"(DRJIT_LIBLLVM_PATH={llvm_path or 'unset'}); run setup_venv.sh (installs libllvm19) "
            f"or use --variant scalar_rgb"
        )
    mi.set_variant(variant)
    info = {
        "variant": variant,
        "llvm_backend": llvm_ok,
        "libllvm": llvm_path,
        "mitsuba": mi.__version__,
        "drjit": dr.__version__,
    }
    return variant, info
