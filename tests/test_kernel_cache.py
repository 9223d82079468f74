"""numba's cache=True keeps a stale copy of a kernel's callees (swarmctl/kernel_cache.py).

Two modules in a scratch directory: ``a.f`` returns 1, ``b.g`` returns ``10 * a.f()``, both
cached. After ``a.f`` is changed to return 2 (``b.py`` untouched), a fresh process that
imports ``b`` first gets 10 from numba's own cache (``__pycache__``): ``b``'s entry is
still valid by its own file and carries the old ``f``. That is how an edited QP solver in
control/safety.py came back old into the safety filter. With the versioned cache (a
directory per stamp of the kernel files) it gets 20."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from swarmctl import kernel_cache

MODULE = Path(kernel_cache.__file__)
A = "import numba\n@numba.njit(cache=True)\ndef f():\n    return {}\n"
B = "import numba\nfrom a import f\n@numba.njit(cache=True)\ndef g():\n    return f() * 10\n"
# the versioned cache set up as swarmctl's __init__ does, without importing swarmctl
# (which would version its own kernels' cache first)
VERSIONED = ("import importlib.util, sys; from pathlib import Path; "
             f"s = importlib.util.spec_from_file_location('kc', {str(MODULE)!r}); "
             "kc = importlib.util.module_from_spec(s); s.loader.exec_module(kc); "
             "kc.use_versioned_cache(roots=[Path('.')]); ")


def _g(d: Path, env: dict, prelude: str = "") -> int:
    r = subprocess.run([sys.executable, "-c", prelude + "import b; print(b.g())"], cwd=d,
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return int(r.stdout)


def _edit_f(d: Path) -> None:
    time.sleep(0.01)                      # a new modification time, whatever the clock
    (d / "a.py").write_text(A.format(2))


def test_numba_alone_keeps_the_old_callee_and_the_versioned_cache_does_not(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "xdg"), PYTHONPATH=".")
    plain, versioned = tmp_path / "plain", tmp_path / "versioned"
    for d in (plain, versioned):
        d.mkdir()
        (d / "a.py").write_text(A.format(1))
        (d / "b.py").write_text(B)
    assert _g(plain, env) == 10 and _g(versioned, env, VERSIONED) == 10
    _edit_f(plain)
    _edit_f(versioned)
    assert _g(plain, env) == 10                       # numba's cache: the stale f
    assert _g(versioned, env, VERSIONED) == 20        # a new stamp: compiled afresh


def test_the_stamp_follows_the_kernel_files_only_and_a_users_cache_dir_is_kept(tmp_path):
    (tmp_path / "k.py").write_text("import numba\n")
    (tmp_path / "plain.py").write_text("x = 1\n")
    files = kernel_cache.kernel_sources([tmp_path])
    assert files == [tmp_path / "k.py"]
    before = kernel_cache.kernel_stamp(files)
    (tmp_path / "plain.py").write_text("x = 2\n")
    assert kernel_cache.kernel_stamp(kernel_cache.kernel_sources([tmp_path])) == before
    (tmp_path / "k.py").write_text("import numba  # edited\n")
    assert kernel_cache.kernel_stamp(kernel_cache.kernel_sources([tmp_path])) != before
    env = {"NUMBA_CACHE_DIR": "/somewhere/mine"}
    assert kernel_cache.use_versioned_cache(env) is None and env == {"NUMBA_CACHE_DIR":
                                                                      "/somewhere/mine"}
