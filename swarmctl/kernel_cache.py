"""Where numba keeps the compiled kernels: one directory per version of the kernel sources.

numba's ``cache=True`` checks only the source file that defines a function: a kernel
cached in one file keeps the code of the kernels it calls from the version it was
compiled with, and within one process the first copy of a callee that is loaded is the
one every later compilation links to. After an edit of ``control/safety.py`` the cache
of a kernel elsewhere brought the old QP solver back into the safety filter (its answer
1.3 % off the optimum in a unit test run after a simulation). So unless the user chose
``NUMBA_CACHE_DIR``, the cache lives under ``~/.cache/swarmctl/numba/<stamp>``, the
stamp a hash of the path, size and modification time of every file that defines a
kernel: any change to one of them starts a fresh cache (about 30 s of compiling once).
It must run before numba is imported (numba reads the variable then).
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

ROOTS = (Path(__file__).resolve().parent, Path(__file__).resolve().parent.parent / "sitl_bridge")


def kernel_sources(roots=ROOTS) -> list[Path]:
    """The Python files under ``roots`` that use numba."""
    out = []
    for root in roots:
        if root.is_dir():
            for f in sorted(root.rglob("*.py")):
                try:
                    if b"numba" in f.read_bytes():
                        out.append(f)
                except OSError:
                    continue
    return out


def kernel_stamp(files) -> str:
    h = hashlib.blake2b(digest_size=8)
    for f in files:
        st = f.stat()
        h.update(f"{f}\0{st.st_size}\0{st.st_mtime_ns}\n".encode())
    return h.hexdigest()


def use_versioned_cache(environ=os.environ, roots=ROOTS) -> str | None:
    """Set NUMBA_CACHE_DIR to this version's directory (None: left as it was: the user set
    it, or numba is already imported and has read it)."""
    if "NUMBA_CACHE_DIR" in environ or "numba" in sys.modules:
        return None
    base = Path(environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    path = base / "swarmctl" / "numba" / kernel_stamp(kernel_sources(roots))
    environ["NUMBA_CACHE_DIR"] = str(path)
    return str(path)
