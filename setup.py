"""Build hook for the one compiled part: the optional extension of arsmc/model/native.py.

Everything else is configured in pyproject.toml. The extension runs Pinocchio's own
algorithms (header-only, from the ``pin`` and ``cmeel-eigen`` build requirements) over
a batch in C++. It is optional: without a C++ compiler, or if the build fails, the
package installs without it and batches use the composite-model path, with the same
results to round-off.

What is compiled, and why it is cheap enough to compile at install (docs/install.md):

* three translation units, each a few hundred lines on Pinocchio's headers:
  ``arm.cpp`` (the double arm and the C interface), ``lanes.cpp`` at width 1 (a run
  alone) and at width 4 (a batch), each an object of its own, compiled side by side;
* on x86-64 one more object, ``lanes.cpp`` at width 4 with AVX2, linked with the same
  other two into a second module that arsmc/model/native.py loads where the processor has
  AVX2. Only the lanes of a batch gain from AVX2, so only they are compiled twice;
* every object has its own path under the build folder (its name), so two builds
  never link each other's objects;
* the modules are kept in a cache keyed by a hash of everything that goes into them
  (sources, flags, compiler, Pinocchio's version): a second install, from this
  checkout or a fresh clone, copies them instead of compiling. ``ARSMC_BUILD_CACHE``
  names the cache folder (default ``~/.cache/arsmc/native``; ``0`` turns it off).

Then the freshly built package runs ``python -m arsmc.cli.warmup`` once, so that the wheel
carries the compiled Numba kernels of the first runs (arsmc/cli/warmup.py says why that is
safe); ``ARSMC_WARMUP=0`` skips it. A failed warm-up is reported and changes nothing
else: the kernels are then compiled at their first use, as Numba does.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, distribution, version
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).parent
NATIVE = Path("arsmc/_native")

# Pinocchio's own compile definitions (its CMake config, INTERFACE_COMPILE_DEFINITIONS),
# and relaxed boost::get: the reduced joint collections of arms.hpp hold no mimic joint,
# which Pinocchio's Data asks about (the answer is then "none" at run time).
_DEFINES = [
    ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
    ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
    ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
    ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ("BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT", None),
    ("NDEBUG", None),
]
_HEADERS = (
    ("pin", "cmeel.prefix/include"),
    ("cmeel-boost", "cmeel.prefix/include"),
    ("cmeel-eigen", "cmeel.prefix/include/eigen3"),
)
# No fused multiply-add contraction, whatever CFLAGS add (-march=native): the per-run
# calls must give Pinocchio's own bits, and a lane of four runs the bits of the same run
# alone (arsmc/_native/lanes.hpp). -mavx2 brings no FMA either.
_FLAGS = ["-std=c++17", "-O3", "-g0", "-ffp-contract=off", "-fvisibility=hidden", "-Wno-psabi"]
_SOURCES = ("arm.cpp", "lanes.cpp", "arms.hpp", "lanes.hpp", "lane_api.hpp")


@dataclass(frozen=True)
class _Object:
    """One compiled object: its name (its folder under the build folder), its source,
    its macros and extra flags."""

    name: str
    source: str
    macros: tuple = ()
    flags: tuple = ()


@dataclass(frozen=True)
class _Module:
    """One extension module: its suffix after ``batch_regressor`` and its objects."""

    suffix: str
    objects: tuple[_Object, ...] = field(default_factory=tuple)


_ARM = _Object("arm", "arm.cpp")
_LANES1 = _Object("lanes1", "lanes.cpp", (("ARSMC_LANE_WIDTH", "1"),))
_LANES4 = _Object("lanes4", "lanes.cpp", (("ARSMC_LANE_WIDTH", "4"),))
_LANES4_AVX2 = _Object("lanes4_avx2", "lanes.cpp", (("ARSMC_LANE_WIDTH", "4"),), ("-mavx2",))

_MODULES = [_Module("", (_ARM, _LANES1, _LANES4))]
if platform.machine().lower() in ("x86_64", "amd64"):
    _MODULES.append(_Module("_avx2", (_ARM, _LANES1, _LANES4_AVX2)))


def _include_dirs() -> list[str] | None:
    dirs = []
    for name, folder in _HEADERS:
        try:
            path = distribution(name).locate_file(folder)
        except PackageNotFoundError:
            return None
        dirs.append(str(path))
    return dirs


def _cache_folder() -> Path | None:
    setting = os.environ.get("ARSMC_BUILD_CACHE", "")
    if setting == "0":
        return None
    if setting:
        return Path(setting).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "arsmc" / "native"


def _compiler_identity(command: list[str]) -> str:
    try:
        return subprocess.run(
            [command[0], "--version"], capture_output=True, text=True, check=False, timeout=30
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return command[0]


class NativeBuild(build_ext):
    """build_ext for the extension's modules: each object compiled once, in its own
    folder, side by side on the machine's cores; the modules linked from them, taken
    from the cache where an identical build was made before. A failed build is
    reported, and the install goes on without the extension."""

    def run(self) -> None:
        super().run()
        if not self.inplace and os.environ.get("ARSMC_WARMUP", "1") != "0":
            _warm(Path(self.build_lib).resolve())

    def build_extensions(self) -> None:
        if not self.extensions:
            return
        try:
            self._build_all()
        except Exception as exc:  # no compiler, a failed compile or link
            _skipped(exc)

    def _build_all(self) -> None:
        include = _include_dirs()
        if include is None:
            raise RuntimeError("pin or cmeel-eigen headers not found")
        compiler = self.compiler
        compiler_id = _compiler_identity(compiler.compiler_so)
        targets = {
            module.suffix: Path(
                self.get_ext_fullpath(f"arsmc._native.batch_regressor{module.suffix}")
            )
            for module in _MODULES
        }
        key = self._key(compiler_id)
        cache = _cache_folder()
        cached = cache / key if cache is not None else None
        if cached is not None and all((cached / p.name).is_file() for p in targets.values()):
            for target in targets.values():
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(cached / target.name, target)
            print(f"arsmc: the extension comes from the build cache ({cached})")
            return

        objects = {o for module in _MODULES for o in module.objects}
        temp = Path(self.build_temp) / "arsmc-native"

        def compile_one(obj: _Object) -> tuple[_Object, str]:
            out = temp / obj.name
            out.mkdir(parents=True, exist_ok=True)
            (path,) = compiler.compile(
                [str(NATIVE / obj.source)],
                output_dir=str(out),
                macros=[*_DEFINES, *obj.macros],
                include_dirs=include,
                extra_postargs=[*_FLAGS, *obj.flags],
                depends=[str(NATIVE / s) for s in _SOURCES],
            )
            return obj, path

        workers = max(1, min(len(objects), os.cpu_count() or 1))
        with ThreadPoolExecutor(workers) as pool:
            built = dict(pool.map(compile_one, sorted(objects, key=lambda o: o.name)))
        for module in _MODULES:
            target = targets[module.suffix]
            target.parent.mkdir(parents=True, exist_ok=True)
            compiler.link_shared_object(
                [built[o] for o in module.objects],
                str(target),
                target_lang="c++",
                extra_postargs=["-fvisibility=hidden"],
            )
        if cached is not None:
            _store(cached, list(targets.values()))

    def _key(self, compiler_id: str) -> str:
        digest = hashlib.sha256()
        for name in _SOURCES:
            digest.update(name.encode() + b"\0" + (HERE / NATIVE / name).read_bytes())
        for module in _MODULES:
            digest.update(repr(module).encode())
        # Not the include folders: pip's build environment is a new temporary folder each
        # time; the headers are named by their packages' versions below.
        for item in (_DEFINES, _FLAGS, compiler_id, sys.version, platform.machine()):
            digest.update(repr(item).encode())
        for name, _ in _HEADERS:
            digest.update(f"{name}=={version(name)}".encode())
        return digest.hexdigest()[:24]


def _store(cached: Path, modules: list[Path]) -> None:
    """Put ``modules`` in the cache folder ``cached`` whole or not at all: copied into a
    folder of this process's, then renamed, so an install that is stopped, or one beside
    it, never finds a module half-copied."""
    staging = cached.with_name(f".{cached.name}.{os.getpid()}.tmp")
    try:
        staging.mkdir(parents=True, exist_ok=True)
        for module in modules:
            shutil.copy2(module, staging / module.name)
        staging.rename(cached)
    except OSError as exc:  # read-only, full, or another install stored it first
        shutil.rmtree(staging, ignore_errors=True)
        if not cached.is_dir():
            print(f"arsmc: the build cache {cached} is not written ({exc})")


_WARMUP_RUNS = 2  # len(arsmc.cli.warmup.RUNS): one process each, side by side


def _not_warmed(index: int, why: object) -> str:
    return f"arsmc: warm-up run {index} failed ({why}); its kernels compile at first use"


def _warm(build_lib: Path) -> None:
    """``python -m arsmc.cli.warmup N`` on the package in ``build_lib``, one process per
    run, side by side (each compiles its own loop; Numba writes each kernel's cache
    file whole): the Numba cache, in the modules' ``__pycache__`` folders, goes into the
    wheel with them."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "ARSMC_NATIVE")}
    env["PYTHONPATH"] = os.pathsep.join([str(build_lib), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep
    )
    env["MPLBACKEND"] = "Agg"

    def run(index: int) -> str:
        try:
            done = subprocess.run(
                [sys.executable, "-m", "arsmc.cli.warmup", str(index)],
                cwd=build_lib,
                env=env,
                capture_output=True,
                text=True,
                timeout=900,
                check=False,
            )
        except (OSError, subprocess.SubprocessError) as exc:
            return _not_warmed(index, exc)
        if done.returncode != 0:
            last = (
                done.stderr.strip().splitlines()
                or done.stdout.strip().splitlines()
                or ["no output"]
            )[-1]
            return _not_warmed(index, last)
        return done.stdout.strip()

    workers = max(1, min(_WARMUP_RUNS, os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for line in pool.map(run, range(_WARMUP_RUNS)):
            print(line)


def _skipped(exc: Exception) -> None:
    print(
        f"arsmc: the compiled extension was not built ({type(exc).__name__}: {exc}); "
        "batches use the composite-model path"
    )


def _extensions() -> list[Extension]:
    # Placeholders that tell setuptools there are modules to build (NativeBuild builds them
    # from _MODULES); the sources are listed so that a change to one rebuilds.
    sources = [str(NATIVE / s) for s in ("arm.cpp", "lanes.cpp")]
    return [
        Extension(f"arsmc._native.batch_regressor{m.suffix}", sources=sources, optional=True)
        for m in _MODULES
    ]


setup(ext_modules=_extensions(), cmdclass={"build_ext": NativeBuild})
