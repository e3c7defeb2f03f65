"""Where Numba caches drill_env's compiled kernels, and a one-time notice while it compiles.

drill_env's kernels are ``@njit(cache=True)`` / ``@vectorize(cache=True)``.  Numba looks
for a writable cache directory when a module defines such a function: ``NUMBA_CACHE_DIR``
if set, else the ``__pycache__`` folder beside the source, else its user-wide folder
(``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba`` on Linux).  If none is writable (a
read-only install with a read-only home, e.g. a locked-down container) it raises
``RuntimeError: cannot cache function ...: no locator available`` at import, so that
``gym.make`` fails.  :func:`configure` runs first thing in ``drill_env/__init__.py``,
before any Numba-decorated module is imported, and falls back in this order:

1. ``NUMBA_CACHE_DIR`` set by the user: left alone.
2. The package's ``__pycache__`` folders writable: nothing to do (Numba's default).
3. Numba's user-wide cache folder writable: nothing to do (Numba falls back to it itself).
4. A private folder in the temporary directory, ``<tmp>/drill_env-numba-<uid>`` (created
   with mode 0700, refused if another user owns it or can write to it, since Numba's
   cache files are pickles): ``NUMBA_CACHE_DIR`` is pointed at it, with one warning
   (the cache is lost when the temporary directory is cleaned).
5. Nothing writable: drill_env's functions compile without a cache (every new process
   compiles again), with one warning.  Other libraries' Numba functions are not touched.

Numba keys a cached function on its own source file only (that file's modification time and
size, and the function's bytecode): a kernel that calls, inlines or reads a constant of another
module would load its stale machine code after that module changed (an editable install, a
checkout of another commit).  :func:`stamp_with_package_sources` adds a digest of every source
file of the package's Numba folders to the stamp of drill_env's cached functions, so that a
change to any of them recompiles every kernel; :func:`configure` installs it.

:func:`install_compile_notice` says once per process, the first time a drill_env function
actually compiles (a cache miss), that it is compiling: a :class:`CompileNotice` warning
(and an INFO record on the ``drill_env`` logger), so that the minute of a cold first
``reset`` are not silent; the command line prints it on stderr instead.
"""

from __future__ import annotations

import hashlib
import logging
import os
import sys
import tempfile
import types
import warnings
from dataclasses import dataclass
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
"""The installed ``drill_env`` folder."""

NUMBA_MODULE_DIRS = ("", "envs")
"""Sub-folders of the package (relative) that hold ``cache=True`` Numba functions."""

CACHE_ENV_VAR = "NUMBA_CACHE_DIR"

logger = logging.getLogger("drill_env")


class NumbaCacheWarning(UserWarning):
    """drill_env could not use a persistent Numba cache in the usual places."""


class CompileNotice(UserWarning):
    """drill_env's kernels are being compiled (a cold Numba cache: the first use after
    installing or changing the package).  Informational; silence it with
    ``warnings.filterwarnings("ignore", category=CompileNotice)``."""


@dataclass(frozen=True)
class CacheChoice:
    """Outcome of :func:`choose_cache_dir`.

    source : "user-set" (NUMBA_CACHE_DIR given), "in-tree" (the package's __pycache__),
        "numba-user" (Numba's own user-wide folder), "temp" (a private temporary folder)
        or "none" (no writable folder: compile without a cache).
    path : the folder drill_env must point NUMBA_CACHE_DIR at (only for "temp"), the
        folder in use for the others where known, None for "none".
    """

    source: str
    path: str | None


def _writable_dir(path: Path, create: bool = True, mode: int = 0o777) -> bool:
    """True when ``path`` is (or can be made) a folder a temporary file can be created in,
    Numba's own test (makedirs, then TemporaryFile)."""
    try:
        if create:
            os.makedirs(path, mode=mode, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError:
        return False
    return True


def _private_dir(path: Path) -> bool:
    """True when ``path`` is a folder owned by this user that nobody else can write to
    (created with mode 0700 if missing)."""
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return False
    if not os.path.isdir(path) or os.path.islink(path):
        return False
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return False
    if st.st_mode & 0o022:  # group- or world-writable: someone else could plant cache files
        return False
    return _writable_dir(path, create=False)


def numba_user_cache_dir(environ=None) -> Path:
    """Numba's user-wide cache folder (its ``UserWideCacheLocator``): on Linux
    ``$XDG_CACHE_HOME/numba`` or ``~/.cache/numba``, on macOS ``~/Library/Caches/numba``,
    on Windows ``%LOCALAPPDATA%/numba/numba/cache`` (what ``numba.misc.appdirs`` gives)."""
    environ = os.environ if environ is None else environ
    home = Path(environ.get("HOME") or os.path.expanduser("~"))
    if sys.platform.startswith("win"):
        base = environ.get("LOCALAPPDATA") or str(home / "AppData" / "Local")
        return Path(base) / "numba" / "numba" / "cache"
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "numba"
    xdg = environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else home / ".cache") / "numba"


def temp_cache_dir(tmp_root: str | None = None) -> Path:
    """The private temporary fallback folder, ``<tmp>/drill_env-numba-<uid>``."""
    root = Path(tmp_root if tmp_root is not None else tempfile.gettempdir())
    uid = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return root / f"drill_env-numba-{uid}"


def choose_cache_dir(package_dir: Path | str = PACKAGE_DIR, environ=None, tmp_root: str | None = None) -> CacheChoice:
    """Pick the cache folder for drill_env's Numba functions (see the module docstring for
    the order).  Creates the folder it picks; changes no setting."""
    environ = os.environ if environ is None else environ
    if environ.get(CACHE_ENV_VAR):
        return CacheChoice("user-set", environ[CACHE_ENV_VAR])
    package_dir = Path(package_dir)
    in_tree = [package_dir / sub / "__pycache__" for sub in NUMBA_MODULE_DIRS if (package_dir / sub).is_dir()]
    if in_tree and all(_writable_dir(p) for p in in_tree):
        return CacheChoice("in-tree", str(in_tree[0]))
    user = numba_user_cache_dir(environ)
    if _writable_dir(user):
        return CacheChoice("numba-user", str(user))
    temp = temp_cache_dir(tmp_root)
    if _private_dir(temp):
        return CacheChoice("temp", str(temp))
    return CacheChoice("none", None)


_configured: CacheChoice | None = None
_caching_disabled = False


def configure(package_dir: Path | str = PACKAGE_DIR, environ=None) -> CacheChoice:
    """Apply :func:`choose_cache_dir` once per process (later calls return the first
    choice): set ``NUMBA_CACHE_DIR`` for "temp" (and Numba's live setting if Numba is
    already imported), disable caching of drill_env's functions for "none"; one
    :class:`NumbaCacheWarning` in both cases.  Unless "none", stamps the cache of drill_env's
    functions with the package's sources (:func:`stamp_with_package_sources`)."""
    global _configured
    if _configured is not None:
        return _configured
    environ = os.environ if environ is None else environ
    choice = choose_cache_dir(package_dir, environ)
    if choice.source == "temp":
        environ[CACHE_ENV_VAR] = choice.path
        numba_config = sys.modules.get("numba.core.config")
        if numba_config is not None:
            numba_config.CACHE_DIR = choice.path
        warnings.warn(
            f"drill_env: neither the package folder nor {numba_user_cache_dir(environ)} is writable; "
            f"Numba caches the compiled kernels in {choice.path} (lost when the temporary folder is "
            f"cleaned; set {CACHE_ENV_VAR} to choose a folder)",
            NumbaCacheWarning, stacklevel=2,
        )
    elif choice.source == "none":
        disable_caching()
        warnings.warn(
            f"drill_env: no writable folder for Numba's cache (package folder, "
            f"{numba_user_cache_dir(environ)}, temporary folder); the kernels are compiled without a "
            f"cache in every new process (20-50 s for a single env; set {CACHE_ENV_VAR} to a writable folder)",
            NumbaCacheWarning, stacklevel=2,
        )
    if choice.source != "none":
        stamp_with_package_sources(package_dir=package_dir)
    _configured = choice
    return choice


def package_source_digest(package_dir: Path | str = PACKAGE_DIR, sub_dirs=NUMBA_MODULE_DIRS) -> str:
    """sha256 (hex) of the names and contents of every ``.py`` file in the folders ``sub_dirs``
    of ``package_dir`` (sorted; a missing folder counts as empty)."""
    h = hashlib.sha256()
    package_dir = Path(package_dir)
    for sub in sub_dirs:
        folder = package_dir / sub
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob("*.py")):
            h.update(f"{sub}/{path.name}\0".encode())
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


def keyed_data_name(cache_file, key) -> str:
    """The data file of cache entry ``key``: the index's base name and a hash of the key."""
    return f"{cache_file._index_name[:-len('.nbi')]}.k{hashlib.sha256(repr(key).encode()).hexdigest()[:16]}.nbc"


def keyed_save(cache_file, key, data) -> None:
    """Numba's ``IndexDataCacheFile.save`` with the data file named by its key
    (:func:`keyed_data_name`) and written before the index.  Numba numbers the data files from
    the index it loaded, and writes the index first: two processes compiling different
    signatures of one function at the same time (two test workers, a vector env's workers) can
    both take number 1, and the index entry of one signature then names the other's machine
    code.  Keyed names cannot collide; a concurrent save can still drop the other's index entry,
    which costs a compile, never a wrong load."""
    name = keyed_data_name(cache_file, key)
    cache_file._save_data(name, data)
    overloads = cache_file._load_index()
    if overloads.get(key) != name:
        overloads[key] = name
        cache_file._save_index(overloads)


_stamped_prefixes: set = set()


def stamp_with_package_sources(module_prefix: str = "drill_env", package_dir: Path | str = PACKAGE_DIR,
                               sub_dirs=NUMBA_MODULE_DIRS) -> None:
    """From now on, the cache index of every cached Numba function of a ``module_prefix...``
    module carries :func:`package_source_digest` beside Numba's own stamp of its file, so that
    an index written before any of those files changed is stale (Numba then compiles again and
    overwrites it), and saves its entries with :func:`keyed_save`.  The digest is taken once, at
    the first such function.  Other modules'
    functions keep Numba's behaviour; once per prefix.  Imports Numba."""
    if module_prefix in _stamped_prefixes:
        return
    from numba.core.dispatcher import Dispatcher
    from numba.np.ufunc.ufuncbuilder import UFuncDispatcher

    digest: list = []

    for cls, attr in ((Dispatcher, "_cache"), (UFuncDispatcher, "cache")):
        original = cls.enable_caching

        def enable_caching(self, _original=original, _attr=attr):
            _original(self)
            if not _is_ours(self.py_func, module_prefix):
                return
            cache_file = getattr(getattr(self, _attr, None), "_cache_file", None)
            if cache_file is None or not hasattr(cache_file, "_source_stamp"):
                return  # NullCache (caching disabled), or a Numba without this attribute
            if not digest:
                digest.append(package_source_digest(package_dir, sub_dirs))
            cache_file._source_stamp = (cache_file._source_stamp, digest[0])
            if hasattr(cache_file, "_save_data") and hasattr(cache_file, "_save_index"):
                cache_file.save = types.MethodType(keyed_save, cache_file)

        cls.enable_caching = enable_caching
    _stamped_prefixes.add(module_prefix)


def _is_ours(py_func, prefix: str) -> bool:
    return (getattr(py_func, "__module__", "") or "").startswith(prefix)


_saved_methods: dict = {}


def disable_caching(module_prefix: str = "drill_env") -> None:
    """Make ``cache=True`` a no-op for the Numba functions of modules named
    ``module_prefix...`` (they compile in memory only); other modules' functions keep
    Numba's behaviour.  Imports Numba.  Undone by :func:`restore_caching`."""
    global _caching_disabled
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher
    from numba.np.ufunc.ufuncbuilder import UFuncDispatcher

    if _saved_methods:
        return
    for cls, attr in ((Dispatcher, "_cache"), (UFuncDispatcher, "cache")):
        original = cls.enable_caching
        _saved_methods[cls] = original

        def enable_caching(self, _original=original, _attr=attr):
            if _is_ours(self.py_func, module_prefix):
                setattr(self, _attr, NullCache())
            else:
                _original(self)

        cls.enable_caching = enable_caching
    _caching_disabled = True


def restore_caching() -> None:
    """Undo :func:`disable_caching` (functions defined meanwhile stay uncached)."""
    global _caching_disabled
    for cls, original in _saved_methods.items():
        cls.enable_caching = original
    _saved_methods.clear()
    _caching_disabled = False


_notice_installed = False
COMPILE_NOTICE = ("drill_env: compiling the numerical kernels (first use after installing or changing the "
                  "package; about 20-50 s for a single env, 2-4 minutes for a vector env, depending on the "
                  "machine; then cached)")


def compile_listener(callback, module_prefix: str = "drill_env"):
    """A Numba event listener (``numba:compile``) that calls ``callback(COMPILE_NOTICE)``
    the first time a function of a ``module_prefix`` module compiles (a cache miss: a
    cache load emits no compile event), and never again; its ``given`` attribute says
    whether it has.  Imports Numba."""
    from numba.core import event

    class _Listener(event.Listener):
        given = False

        def on_start(self, ev):
            if self.given:
                return
            dispatcher = (ev.data or {}).get("dispatcher")
            if dispatcher is not None and _is_ours(getattr(dispatcher, "py_func", None), module_prefix):
                self.given = True
                callback(COMPILE_NOTICE)

        def on_end(self, ev):
            pass

    return _Listener()


def _warn_compiling(message: str) -> None:
    logger.info(message)
    warnings.warn(message, CompileNotice, stacklevel=2)


def install_compile_notice(callback=None) -> None:
    """Once per process: the first time a drill_env Numba function compiles, issue
    :data:`COMPILE_NOTICE` as a :class:`CompileNotice` warning (and an INFO record on the
    ``drill_env`` logger), or call ``callback(message)`` instead (the callback of the
    first call is kept; the command line prints on stderr).  Imports Numba."""
    global _notice_installed
    if _notice_installed:
        return
    from numba.core import event

    event.register("numba:compile", compile_listener(callback if callback is not None else _warn_compiling))
    _notice_installed = True


configure()  # at import: drill_env/__init__.py imports this module before any Numba module
