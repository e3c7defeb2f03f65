"""drill_env on a read-only install: where Numba's cache goes (drill_env._numba_cache)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import pytest

from drill_env import _numba_cache as nc

PACKAGE = Path(nc.__file__).resolve().parent


def _read_only(path: Path) -> None:
    for root, dirs, files in os.walk(path):
        for name in files:
            os.chmod(os.path.join(root, name), 0o444)
        os.chmod(root, 0o555)


def _writable_again(path: Path) -> None:
    for root, dirs, files in os.walk(path):
        os.chmod(root, 0o755)


# ------------------------------------------------------------- the choice, unit tests
def test_user_setting_is_left_alone(tmp_path):
    choice = nc.choose_cache_dir(tmp_path, environ={"NUMBA_CACHE_DIR": "/somewhere"}, tmp_root=str(tmp_path))
    assert choice == nc.CacheChoice("user-set", "/somewhere")


def test_writable_package_uses_numba_default(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "envs").mkdir(parents=True)
    choice = nc.choose_cache_dir(pkg, environ={"HOME": str(tmp_path / "home")}, tmp_root=str(tmp_path))
    assert choice.source == "in-tree"
    assert (pkg / "__pycache__").is_dir() and (pkg / "envs" / "__pycache__").is_dir()


def _unwritable(monkeypatch, *paths):
    """Make the writability test fail under the given folders (root writes everywhere)."""
    real = nc._writable_dir
    blocked = [str(p) for p in paths]

    def fake(path, create=True, mode=0o777):
        if any(str(path).startswith(b) for b in blocked):
            return False
        return real(path, create, mode)

    monkeypatch.setattr(nc, "_writable_dir", fake)


def test_read_only_package_falls_back_to_numba_user_folder(tmp_path, monkeypatch):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    _unwritable(monkeypatch, pkg)
    env = {"HOME": str(tmp_path / "home"), "XDG_CACHE_HOME": str(tmp_path / "xdg")}
    choice = nc.choose_cache_dir(pkg, environ=env, tmp_root=str(tmp_path))
    assert choice == nc.CacheChoice("numba-user", str(tmp_path / "xdg" / "numba"))


def test_read_only_package_and_home_fall_back_to_a_private_temp_folder(tmp_path, monkeypatch):
    pkg, home = tmp_path / "pkg", tmp_path / "home"
    pkg.mkdir()
    _unwritable(monkeypatch, pkg, home)
    choice = nc.choose_cache_dir(pkg, environ={"HOME": str(home)}, tmp_root=str(tmp_path / "tmp"))
    assert choice.source == "temp"
    folder = Path(choice.path)
    assert folder.parent == tmp_path / "tmp" and folder.name.startswith("drill_env-numba-")
    assert stat.S_IMODE(folder.stat().st_mode) & 0o077 == 0  # private: Numba's cache files are pickles


def test_a_world_writable_temp_folder_is_refused(tmp_path, monkeypatch):
    pkg, home = tmp_path / "pkg", tmp_path / "home"
    pkg.mkdir()
    _unwritable(monkeypatch, pkg, home)
    planted = nc.temp_cache_dir(str(tmp_path))
    planted.mkdir()
    os.chmod(planted, 0o777)  # someone else could have planted cache files here
    choice = nc.choose_cache_dir(pkg, environ={"HOME": str(home)}, tmp_root=str(tmp_path))
    assert choice == nc.CacheChoice("none", None)


def test_numba_user_folder_follows_xdg(tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("XDG layout is Linux's")
    assert nc.numba_user_cache_dir({"HOME": "/h", "XDG_CACHE_HOME": "/x"}) == Path("/x/numba")
    assert nc.numba_user_cache_dir({"HOME": "/h"}) == Path("/h/.cache/numba")
    # the same folder as Numba's own locator
    from numba.misc.appdirs import AppDirs

    env = {"HOME": os.environ.get("HOME", ""), **({"XDG_CACHE_HOME": os.environ["XDG_CACHE_HOME"]}
                                                  if "XDG_CACHE_HOME" in os.environ else {})}
    assert nc.numba_user_cache_dir(env) == Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)


def test_disable_caching_compiles_our_functions_without_a_cache(tmp_path, monkeypatch):
    """The last resort: cache=True becomes a no-op for the named modules only."""
    src = tmp_path / "nc_probe_mod.py"
    src.write_text(textwrap.dedent("""
        from numba import njit, vectorize

        @njit(cache=True)
        def twice(x):
            return 2 * x

        @vectorize(["float64(float64)"], cache=True)
        def thrice(x):
            return 3 * x
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    from numba.core.caching import NullCache

    nc.disable_caching("nc_probe_mod")
    try:
        import nc_probe_mod

        assert nc_probe_mod.twice(21) == 42 and nc_probe_mod.thrice(2.0) == 6.0
        assert isinstance(nc_probe_mod.twice._cache, NullCache)
        cached = [p.name for p in tmp_path.rglob("*") if p.suffix in (".nbi", ".nbc")]
        assert cached == []
    finally:
        nc.restore_caching()
        sys.modules.pop("nc_probe_mod", None)


def test_compile_notice_once_on_a_cache_miss_only(tmp_path, monkeypatch):
    from numba.core import event

    src = tmp_path / "nc_notice_mod.py"
    src.write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def one(x):
            return x + 1

        @njit(cache=True)
        def two(x):
            return x + 2
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    heard = []
    listener = nc.compile_listener(heard.append, module_prefix="nc_notice_mod")
    try:
        with event.install_listener("numba:compile", listener):
            import nc_notice_mod

            assert nc_notice_mod.one(1) == 2 and nc_notice_mod.two(1) == 3
        assert heard == [nc.COMPILE_NOTICE]  # two compiles, one notice
        # a fresh process-like load from the cache: no compile event, no notice
        sys.modules.pop("nc_notice_mod")
        again = []
        with event.install_listener("numba:compile", nc.compile_listener(again.append, "nc_notice_mod")):
            import nc_notice_mod

            assert nc_notice_mod.one(1) == 2
        assert again == []
    finally:
        sys.modules.pop("nc_notice_mod", None)


def test_compile_notice_ignores_other_modules(tmp_path, monkeypatch):
    from numba import njit
    from numba.core import event

    heard = []
    with event.install_listener("numba:compile", nc.compile_listener(heard.append, "drill_env_no_such_module")):
        assert njit(lambda x: x * 3)(2) == 6
    assert heard == []


# ---------------------------------------------------- a real read-only install (subprocess)
def _read_only_runner():
    """argv prefix that runs a command unable to write to read-only folders: as root,
    without the capabilities that override file permissions."""
    if not hasattr(os, "geteuid") or os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: cannot make a folder read-only")
    caps = "-dac_override,-dac_read_search"
    return [setpriv, f"--bounding-set={caps}", f"--inh-caps={caps}", "--"]


@pytest.fixture
def read_only_install():
    """A copy of the package (no caches) in a read-only folder, a read-only HOME and cache
    home, and a private writable TMPDIR; yields (env, tmp_dir)."""
    base = Path(tempfile.mkdtemp(prefix="drill_env_ro_"))
    try:
        site = base / "site"
        shutil.copytree(PACKAGE, site / "drill_env", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        home = base / "home"
        (home / ".cache").mkdir(parents=True)
        tmp = base / "tmp"
        tmp.mkdir()
        _read_only(site)
        _read_only(home)
        env = dict(os.environ, PYTHONPATH=str(site), HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"),
                   TMPDIR=str(tmp), PYTHONDONTWRITEBYTECODE="1")
        env.pop("NUMBA_CACHE_DIR", None)
        yield env, tmp, site
    finally:
        _writable_again(base)
        shutil.rmtree(base, ignore_errors=True)


def _run(code, env):
    """Run ``code`` in a fresh interpreter from the read-only folder (not the checkout:
    ``-c`` puts the working folder first on sys.path)."""
    # an editable install of the checkout (scikit-build-core's redirecting finder, ahead of
    # sys.path) would import the checkout's drill_env instead of the copy under test
    code = ("import sys; sys.meta_path[:] = [f for f in sys.meta_path "
            "if type(f).__name__ != 'ScikitBuildRedirectingFinder']\n" + code)
    cmd = _read_only_runner() + [sys.executable, "-W", "always", "-c", code]
    return subprocess.run(cmd, env=env, cwd=env["HOME"], capture_output=True, text=True, timeout=600)


def test_read_only_install_caches_in_a_private_temp_folder(read_only_install):
    env, tmp, site = read_only_install
    code = textwrap.dedent("""
        import drill_env, drill_env.metrics as m
        assert drill_env.__file__.startswith(%r), drill_env.__file__
        print(m.teale_mse(1.0, 2.0, 1.0, 1.0), drill_env._numba_cache._configured.source)
    """ % str(site))
    done = _run(code, env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["3.0", "temp"]  # WOB / A + TOB w / (A ROP)
    warned = [line for line in done.stderr.splitlines() if "NumbaCacheWarning" in line]
    assert len(warned) == 1 and str(tmp) in warned[0]
    folder = nc.temp_cache_dir(str(tmp))
    assert any(folder.rglob("*.nbi"))  # the kernel was cached there
    assert not any((site / "drill_env").rglob("*.nbi"))


@pytest.mark.slow
def test_read_only_install_gym_make(read_only_install):
    """The issue's case: gym.make on a read-only install with a read-only home (a cold
    compile: about a minute on two busy cores)."""
    env, tmp, site = read_only_install
    code = ("import gymnasium as gym, drill_env\n"
            "env = gym.make('DrillEnv/StickSlip-v0'); env.reset(seed=0); env.step(env.action_space.sample())\n"
            "print('ok')")
    done = _run(code, env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith("ok")
    assert sum("NumbaCacheWarning" in line for line in done.stderr.splitlines()) == 1


def test_package_source_digest_follows_every_source_file(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "envs").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "envs" / "b.py").write_text("y = 1\n")
    (pkg / "notes.txt").write_text("not a source")
    d0 = nc.package_source_digest(pkg, ("", "envs"))
    (pkg / "notes.txt").write_text("changed")
    assert nc.package_source_digest(pkg, ("", "envs")) == d0
    (pkg / "envs" / "b.py").write_text("y = 2\n")
    d1 = nc.package_source_digest(pkg, ("", "envs"))
    assert d1 != d0
    (pkg / "a.py").write_text("x = 2\n")
    assert nc.package_source_digest(pkg, ("", "envs")) not in (d0, d1)
    assert nc.package_source_digest(pkg, ("", "missing")) != d0


def test_drill_env_kernels_carry_the_package_digest():
    from drill_env import kernels

    stamp = kernels._run_tile_one._cache._cache_file._source_stamp
    assert isinstance(stamp, tuple) and stamp[1] == nc.package_source_digest()


def test_a_changed_callee_module_recompiles_its_caller(tmp_path):
    """Numba alone keys a cached function on its own file: a caller whose callee (in another
    file) changed loads its stale machine code.  With the package stamp it compiles again."""
    pkg = tmp_path / "ncdep_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    leaf = "from numba import njit\n\n\n@njit(cache=True)\ndef value():\n    return {}\n"
    (pkg / "leaf.py").write_text(leaf.format(1))
    (pkg / "caller.py").write_text("from numba import njit\n\nfrom .leaf import value\n\n\n"
                                   "@njit(cache=True)\ndef call():\n    return value()\n")
    script = textwrap.dedent(f"""
        import importlib.util, sys
        sys.path.insert(0, {str(tmp_path)!r})
        if sys.argv[1] == "stamp":
            spec = importlib.util.spec_from_file_location("nc_standalone", {str(nc.__file__)!r})
            mod = sys.modules["nc_standalone"] = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)  # alone: drill_env's own import is not needed here
            mod.stamp_with_package_sources("ncdep_pkg", {str(pkg)!r}, ("",))
        from ncdep_pkg.caller import call
        print(call())
    """)

    def run(mode):
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / f"cache-{mode}"))
        out = subprocess.run([sys.executable, "-c", script, mode], env=env, capture_output=True, text=True,
                             check=True, timeout=300)
        return int(out.stdout.split()[-1])

    assert run("numba") == 1 and run("stamp") == 1
    (pkg / "leaf.py").write_text(leaf.format(2))
    assert run("numba") == 1  # the stale cache this guards against
    assert run("stamp") == 2


def test_keyed_saves_never_point_one_signature_at_anothers_code(tmp_path):
    """Two writers with stale views of one index (two processes compiling different signatures
    at once): every entry that survives loads its own data; Numba's numbering gave both the
    same data file."""
    from numba.core.caching import IndexDataCacheFile

    def cache_file():
        return IndexDataCacheFile(str(tmp_path), "probe-1.py311", ("stamp", "digest"))

    a, b = cache_file(), cache_file()
    assert nc.keyed_data_name(a, ("sig1",)) == nc.keyed_data_name(b, ("sig1",))
    assert nc.keyed_data_name(a, ("sig1",)) != nc.keyed_data_name(a, ("sig2",))
    stale = b._load_index()
    nc.keyed_save(a, ("sig1",), "code of sig1")
    b._load_index = lambda: dict(stale)  # b has not seen a's entry
    nc.keyed_save(b, ("sig2",), "code of sig2")
    reader = cache_file()
    assert reader.load(("sig2",)) == "code of sig2"
    assert reader.load(("sig1",)) in (None, "code of sig1")  # dropped (a recompile), never sig2's
    nc.keyed_save(reader, ("sig1",), "code of sig1")
    assert cache_file().load(("sig1",)) == "code of sig1" and cache_file().load(("sig2",)) == "code of sig2"


def test_drill_env_kernels_save_with_keyed_names():
    from drill_env import kernels

    cache_file = kernels._run_tile_one._cache._cache_file
    assert cache_file.save.__func__ is nc.keyed_save
