"""Build, at first use, the C ABI shim over Pinocchio (``shim_*.cpp``) and load it.

The shim is compiled once per machine against the very ``pin`` the Python package imports
(its headers under ``cmeel.prefix/include``, ``libpinocchio_default`` under
``cmeel.prefix/lib``, Eigen from ``cmeel-eigen``) with the system's C++ compiler (``$CXX``,
else ``g++``, ``c++`` or ``clang++``), into a cache folder (``$SCARA_NATIVE_CACHE``, else
``$XDG_CACHE_HOME/scara/native``, else ``~/.cache/scara/native``). The library's name holds a
digest of the source, the Pinocchio version and library, the compiler and its flags: an
upgraded ``pin`` or an edited shim builds a new one, and a library is never loaded against
a Pinocchio it was not built for (its version is checked at load as well). Concurrent first
uses (test workers, campaign workers) wait for one build under a file lock. The shim calls
each algorithm with the argument types Pinocchio instantiates in ``libpinocchio``, so it
compiles none of them: its two translation units (the model handle, through Boost's
serialization, and the algorithms) build side by side in about 3 minutes of CPU and 3.5 GB of
memory; a missing compiler or header is one line naming the fix.
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import importlib.metadata
import logging
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pinocchio as pin

from scara.core.errors import NativeBuildError

#: The shim's translation units, compiled side by side, and their shared header.
SOURCES = tuple(Path(__file__).with_name(n) for n in ("shim_model.cpp", "shim_algorithms.cpp"))
HEADER = Path(__file__).with_name("shim.hpp")
#: Pinocchio's CMake config's compile definitions (its targets' INTERFACE_COMPILE_DEFINITIONS).
DEFINES = (
    "BOOST_MPL_LIMIT_LIST_SIZE=30",
    "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "BOOST_FUSION_INVOKE_MAX_ARITY=12",
    "PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
    "NDEBUG",
)
#: No -march=native: Eigen's alignment and vector width must match the library's build.
FLAGS = ("-O3", "-std=c++17", "-fPIC")
LIBRARY = "pinocchio_default"
#: What the first build takes on two cores (its two translation units side by side).
BUILD_TIME = "2 minutes"

_loaded: ctypes.CDLL | None = None


def prefix() -> Path:
    """The ``cmeel.prefix`` folder that holds the imported Pinocchio's headers and library."""
    for folder in Path(pin.__file__).resolve().parents:
        if (folder / "include" / "pinocchio" / "config.hpp").is_file():
            return folder
    raise NativeBuildError(
        f"the Pinocchio headers of the installed pin {pin.__version__} were not found above "
        f"{Path(pin.__file__).parent}: reinstall it with 'pip install --force-reinstall pin'"
    )


def eigen_include() -> Path:
    """Eigen's include folder, from the files of the ``cmeel-eigen`` distribution."""
    try:
        files = importlib.metadata.files("cmeel-eigen") or []
    except importlib.metadata.PackageNotFoundError:
        files = []
    for f in files:
        if str(f).endswith("eigen3/Eigen/Core"):
            return Path(str(f.locate())).resolve().parents[1]
    raise NativeBuildError(
        "Eigen's headers are missing (the compiled loop's build needs them): pip install "
        "cmeel-eigen"
    )


def compiler() -> str:
    """The C++ compiler: ``$CXX``, else the first of g++, c++, clang++ on PATH."""
    for name in (os.environ.get("CXX", ""), "g++", "c++", "clang++"):
        if name and shutil.which(name):
            return shutil.which(name)  # type: ignore[return-value]
    raise NativeBuildError(
        "the compiled loop needs a C++ compiler once, to build its Pinocchio shim, and none was "
        "found (CXX, g++, c++, clang++): install one (Debian/Ubuntu: apt-get install g++)"
    )


def _flags() -> list[str]:
    root = prefix()
    return [
        *FLAGS,
        *(f"-D{d}" for d in DEFINES),
        f"-I{root / 'include'}",
        f"-I{eigen_include()}",
    ]


def _link(cxx: str) -> list[str]:
    lib = prefix() / "lib"
    if not any(lib.glob(f"lib{LIBRARY}.so*")):
        raise NativeBuildError(f"lib{LIBRARY}.so is missing from {lib}: reinstall pin")
    return [f"-L{lib}", f"-l{LIBRARY}", f"-Wl,-rpath,{lib}"]


def command(cxx: str, out: Path, source: Path) -> list[str]:
    """The compiler's command line building one C++ file ``source`` into the shared library
    ``out``, against the imported Pinocchio (the benchmarks' C++ loop is built so)."""
    link = _link(cxx)
    return [cxx, *_flags(), "-shared", str(source), "-o", str(out), *link]


def compile_command(cxx: str, source: Path, obj: Path) -> list[str]:
    """The compiler's command line for one of the shim's translation units."""
    return [cxx, *_flags(), "-c", str(source), "-o", str(obj)]


def link_command(cxx: str, objects: list[Path], out: Path) -> list[str]:
    """The command line linking the shim's objects into the shared library ``out``."""
    return [cxx, "-shared", *map(str, objects), "-o", str(out), *_link(cxx)]


def cache_dir() -> Path:
    """Where built shims are kept (see the module's docstring)."""
    env = os.environ.get("SCARA_NATIVE_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "scara" / "native"


def _digest(cxx: str) -> str:
    """A digest of all that the built library depends on."""
    try:
        version = subprocess.run(
            [cxx, "--version"], capture_output=True, text=True, timeout=60
        ).stdout.splitlines()[:1]
    except (OSError, subprocess.SubprocessError) as exc:
        raise NativeBuildError(
            f"the C++ compiler {cxx} does not run ({exc}): reinstall it"
        ) from None
    lib = next((prefix() / "lib").glob(f"lib{LIBRARY}.so*"), None)
    stat = lib.stat() if lib else None
    parts = [
        *(f.read_text() for f in (*SOURCES, HEADER)),
        pin.__version__,
        str(lib),
        f"{stat.st_size}:{stat.st_mtime_ns}" if stat else "",
        *version,
        " ".join((*FLAGS, *DEFINES)),
        sys.implementation.cache_tag,
    ]
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:16]


def _fail(target: Path, stderr: str) -> NativeBuildError:
    log = target.with_suffix(".log")
    log.write_text(stderr)
    first = next((ln for ln in stderr.splitlines() if "error" in ln), "")
    return NativeBuildError(
        f"building the Pinocchio shim failed ({first.strip()[:200] or 'see the log'}); "
        f"the compiler's output is in {log}"
    )


def _build(target: Path, cxx: str) -> None:
    """Compile the shim into ``target``: its translation units side by side, then one link
    (atomically: a temporary file renamed)."""
    import time

    target.parent.mkdir(parents=True, exist_ok=True)
    logging.getLogger("scara").warning(
        "compiling the compiled loop's Pinocchio shim once for pin %s (about %s) into %s",
        pin.__version__,
        BUILD_TIME,
        target.parent,
    )
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=".build-", dir=target.parent) as tmp:
        objects = [Path(tmp) / f"{src.stem}.o" for src in SOURCES]
        jobs = [
            subprocess.Popen(
                compile_command(cxx, src, obj),
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            for src, obj in zip(SOURCES, objects)
        ]
        errors = [job.communicate()[1] for job in jobs]
        for job, err in zip(jobs, errors):
            if job.returncode != 0:
                raise _fail(target, err)
        so = Path(tmp) / "shim.so"
        done = subprocess.run(link_command(cxx, objects, so), capture_output=True, text=True)
        if done.returncode != 0:
            raise _fail(target, done.stderr)
        os.replace(so, target)
    logging.getLogger("scara").warning(
        "built the Pinocchio shim in %.0f s: %s", time.perf_counter() - t0, target
    )


def library_path() -> Path:
    """The built shim for this Pinocchio and compiler, built now if it is not in the cache."""
    cxx = compiler()
    folder = cache_dir()
    target = folder / f"libscara_pin-{_digest(cxx)}.so"
    if target.is_file():
        return target
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with open(folder / ".lock", "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # one build; the others wait and load it
            if not target.is_file():
                _build(target, cxx)
    except OSError as exc:
        raise NativeBuildError(
            f"the compiled loop's cache folder {folder} cannot be written ({exc.strerror}): set "
            "SCARA_NATIVE_CACHE to a writable folder"
        ) from None
    return target


def library() -> ctypes.CDLL:
    """The shim, loaded (once per process) and checked against the imported Pinocchio."""
    global _loaded
    if _loaded is None:
        path = library_path()
        try:
            lib = ctypes.CDLL(str(path))
        except OSError as exc:
            raise NativeBuildError(
                f"the Pinocchio shim {path} does not load ({exc}): delete it to rebuild"
            ) from None
        lib.scara_pinocchio_version.restype = ctypes.c_char_p
        built = lib.scara_pinocchio_version().decode()
        if built != pin.__version__:
            raise NativeBuildError(
                f"the Pinocchio shim {path} was built for pinocchio {built}, but pin "
                f"{pin.__version__} is imported: delete {path} to rebuild it"
            )
        _loaded = lib
    return _loaded
