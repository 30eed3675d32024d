"""Build hook for the one compiled part: the optional batch regressor (arsmc/native.py).

Everything else is configured in pyproject.toml. The extension loops Pinocchio's own
regressor over a batch in C++ (header-only, from the ``pin`` and ``cmeel-eigen`` build
requirements). It is optional: without a C++ compiler, or if the build fails, the
package installs without it and batches use the composite-model path, with the same
results to round-off.
"""

from __future__ import annotations

import platform
from importlib.metadata import PackageNotFoundError, distribution

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

# Pinocchio's own compile definitions (its CMake config, INTERFACE_COMPILE_DEFINITIONS).
_DEFINES = [
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("NDEBUG", None),
]
_HEADERS = (
    ("pin", "cmeel.prefix/include"),
    ("cmeel-boost", "cmeel.prefix/include"),
    ("cmeel-eigen", "cmeel.prefix/include/eigen3"),
)


def _include_dirs() -> list[str] | None:
    dirs = []
    for name, folder in _HEADERS:
        try:
            path = distribution(name).locate_file(folder)
        except PackageNotFoundError:
            return None
        dirs.append(str(path))
    return dirs


class OptionalBuildExt(build_ext):
    """build_ext that reports a failed build instead of failing the install, and builds
    the extension's variants side by side on the machine's cores."""

    def finalize_options(self) -> None:
        super().finalize_options()
        if not self.parallel:
            self.parallel = True  # one compiler per core (os.cpu_count())

    def run(self) -> None:
        try:
            super().run()
        except Exception as exc:  # no compiler at all
            _skipped(exc)

    def build_extension(self, ext) -> None:
        try:
            super().build_extension(ext)
        except Exception as exc:
            _skipped(exc)


def _skipped(exc: Exception) -> None:
    print(
        f"arsmc: the compiled batch regressor was not built ({type(exc).__name__}: {exc}); "
        "batches use the composite-model path"
    )


# Each variant: its module's suffix and the flags it adds. The same source twice on
# x86-64: a baseline build, which any x86-64 processor runs, and one for processors with
# AVX2, where a lane of four doubles (arsmc/_native/lanes.hpp) is one 256-bit instruction
# instead of two 128-bit ones. arsmc/native.py loads the second where the processor has
# AVX2. -mavx2 does not enable fused multiply-add (-mfma), and -ffp-contract=off forbids
# it anyway: both builds give the same bits (tests/test_lanes.py).
_VARIANTS = [("", [])]
if platform.machine().lower() in ("x86_64", "amd64"):
    _VARIANTS.append(("_avx2", ["-mavx2"]))


def _extensions() -> list[Extension]:
    include = _include_dirs()
    if include is None:
        print("arsmc: pin or cmeel-eigen headers not found; the batch regressor is not compiled")
        return []
    return [
        Extension(
            f"arsmc._native.batch_regressor{suffix}",
            sources=["arsmc/_native/batch_regressor.cpp"],
            depends=["arsmc/_native/lanes.hpp"],
            include_dirs=include,
            define_macros=_DEFINES,
            # No fused multiply-add contraction, whatever CFLAGS add (-march=native): the
            # per-run calls must give Pinocchio's own bits, and a lane of four runs the
            # bits of the same run alone (arsmc/_native/lanes.hpp).
            extra_compile_args=["-std=c++17", "-O3", "-g0", *flags, "-ffp-contract=off"],
            language="c++",
            optional=True,
        )
        for suffix, flags in _VARIANTS
    ]


setup(ext_modules=_extensions(), cmdclass={"build_ext": OptionalBuildExt})
