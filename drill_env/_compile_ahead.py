"""Compile one kernel in a helper process while this process compiles another (cold cache only).

A cold first ``reset`` compiles two independent chains of Numba functions one after the
other: the ETD2 tile loop (:mod:`drill_env.kernels`) and the post-processing of the env step
(:mod:`drill_env.envs.post`).  Numba compiles under one lock per process, so threads cannot
overlap them; two processes can, since both write the same on-disk cache.
:class:`CompileAhead` watches a block of code (the reset's kernel calls): when this process
starts compiling a drill_env function there (a cache miss), it launches
``python -m drill_env._compile_ahead`` (:func:`start`) to compile a given dispatcher for the
argument types of a call this process makes after the block; :meth:`CompileAhead.wait`
waits for it before that call, which then loads the helper's machine code from the cache
(the same code as a compile here: Numba caches the object code it compiled).

It starts nothing unless all of these hold: this process compiles something else meanwhile
(otherwise the helper's imports would only add to the wait), the dispatcher has no compiled
or cached code for those types (a warm cache never starts a process), drill_env's functions
are cached (not the no-cache fallback of :mod:`drill_env._numba_cache`), the process may use
at least two CPUs, it is not a frozen application, and ``DRILL_ENV_COMPILE_AHEAD`` is not
``0``.  The helper runs with this process's import path (and, on Python 3.11+, without the
working directory ahead of it) and checks that it imported the same drill_env.  If it fails
or runs past :data:`WAIT_LIMIT_S`, this process compiles the function itself, as it would
have without it (only the time differs, never the result), and says so on the ``drill_env``
logger with the end of the helper's error output.
"""

from __future__ import annotations

import importlib
import logging
import os
import pickle
import subprocess
import sys
import tempfile
import threading
import time

ENV_VAR = "DRILL_ENV_COMPILE_AHEAD"
"""Set to ``0`` to compile everything in the calling process (no helper process)."""

WAIT_LIMIT_S = 300.0
"""Longest :meth:`Pending.wait` waits for a helper before compiling in this process (s)."""

logger = logging.getLogger("drill_env")

_started: dict = {}  # (dispatcher, signature) -> its Pending, so that a second caller waits on the same helper
_started_lock = threading.Lock()


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the OS reports one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def enabled(environ=None) -> bool:
    """Whether compiling ahead is allowed: ``DRILL_ENV_COMPILE_AHEAD`` is not ``0``, this is
    not a frozen application, Numba's JIT is on and this process may use two CPUs or more."""
    environ = os.environ if environ is None else environ
    if environ.get(ENV_VAR, "1").strip() == "0" or getattr(sys, "frozen", False):
        return False  # (a frozen application's sys.executable is the application)
    from numba.core import config

    return not config.DISABLE_JIT and usable_cpus() >= 2


def signature_of(args) -> tuple:
    """The Numba argument types a call with ``args`` from Python dispatches on."""
    from numba import typeof

    return tuple(typeof(a) for a in args)


def is_available(dispatcher, sig) -> bool | None:
    """Whether ``dispatcher`` has code for the argument types ``sig``: compiled in this
    process, or in its on-disk cache (True); neither (False); None when it is not a cached
    Numba dispatcher (no cache to share with a helper)."""
    from numba.core.caching import FunctionCache
    from numba.core.dispatcher import Dispatcher

    if not isinstance(dispatcher, Dispatcher) or not isinstance(getattr(dispatcher, "_cache", None), FunctionCache):
        return None
    if tuple(sig) in dispatcher.overloads:
        return True
    cache = dispatcher._cache
    key = cache._index_key(tuple(sig), dispatcher.targetctx.codegen())
    return key in cache._cache_file._load_index()


class Pending:
    """A helper process compiling ``dispatcher`` for ``sig`` into the shared cache."""

    def __init__(self, dispatcher, sig, process: subprocess.Popen, errors=None):
        self.dispatcher = dispatcher
        self.sig = sig
        self.process = process
        self.errors = errors  # the helper's stderr (a temporary file), read when it failed
        self.started = time.monotonic()
        self.returncode: int | None = None

    def _error_tail(self) -> str:
        if self.errors is None:
            return ""
        try:
            self.errors.seek(0)
            return self.errors.read().decode(errors="replace")[-2000:].strip()
        except (OSError, ValueError):
            return ""

    def wait(self, timeout_s: float = WAIT_LIMIT_S) -> bool:
        """Wait for the helper (at most ``timeout_s``; then it is killed).  True when it
        compiled and cached the function; otherwise this process compiles it at its call."""
        if self.returncode is None:
            try:
                self.returncode = self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.returncode = self.process.wait()
                logger.info("drill_env: the helper compiling %s ran past %.0f s; compiling it here",
                            self.dispatcher.__name__, timeout_s)
                return False
        if self.returncode != 0:
            logger.info("drill_env: the helper compiling %s exited with status %s; compiling it here\n%s",
                        self.dispatcher.__name__, self.returncode, self._error_tail())
        if self.errors is not None:
            self.errors.close()
            self.errors = None
        return self.returncode == 0


def helper_environment(environ=None) -> dict:
    """The helper's environment: ``environ`` (default this process's, whose
    ``NUMBA_CACHE_DIR`` :mod:`drill_env._numba_cache` may have set), with this process's
    ``sys.path`` ahead of its ``PYTHONPATH`` (an empty entry, the working directory, made
    absolute), so that the helper imports the same drill_env (and writes the cache this
    process reads)."""
    env = dict(os.environ if environ is None else environ)
    paths = [p or os.getcwd() for p in sys.path] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    return env


def start(dispatcher, args, environ=None) -> Pending | None:
    """Start compiling ``dispatcher`` for the types of ``args`` in a helper process now, when
    it has no code for them (see the module docstring); None when nothing was started.  A
    helper of this process already at it is returned instead of a second one."""
    try:
        if not enabled(environ):
            return None
        sig = signature_of(args)
        if is_available(dispatcher, sig) is not False:
            return None
        with _started_lock:
            if (dispatcher, sig) in _started:
                return _started[(dispatcher, sig)]
            module = dispatcher.py_func.__module__
            name = next(k for k, v in vars(sys.modules[module]).items() if v is dispatcher)  # closures too
            import drill_env

            payload = pickle.dumps((module, name, sig, os.path.abspath(drill_env.__file__)))
            errors = tempfile.TemporaryFile()
            safe_path = ["-P"] if sys.version_info >= (3, 11) else []  # no working directory ahead of the path
            process = subprocess.Popen([sys.executable, *safe_path, "-m", __name__], stdin=subprocess.PIPE,
                                       stdout=subprocess.DEVNULL, stderr=errors, env=helper_environment(environ))
            process.stdin.write(payload)
            process.stdin.close()
            pending = _started[(dispatcher, sig)] = Pending(dispatcher, sig, process, errors)
    except Exception as exc:  # an optimisation only: the call compiles here as before
        logger.info("drill_env: no helper process for %s (%s: %s)", getattr(dispatcher, "__name__", dispatcher),
                    type(exc).__name__, exc)
        return None
    logger.debug("drill_env: compiling %s in a helper process (pid %s)", dispatcher.__name__, process.pid)
    return pending


class CompileAhead:
    """Within ``with CompileAhead(dispatcher, args):``, the first time this process starts
    compiling another function of a ``watch_prefix`` module (a cache miss), :func:`start` the helper for
    ``dispatcher`` and ``args``; :meth:`wait` for it after the block, before the call.
    Inert when compiling ahead is off, ``dispatcher`` has code for those types, or ``look``
    is False (the caller knows that it has)."""

    def __init__(self, dispatcher, args, environ=None, look: bool = True, watch_prefix: str = "drill_env"):
        self.dispatcher = dispatcher
        self.watch_prefix = watch_prefix  # the modules whose compiles start the helper
        self.pending: Pending | None = None
        self._args = None
        self._environ = environ
        self._listener = None
        try:
            if look and enabled(environ) and is_available(dispatcher, signature_of(args)) is False:
                self._args = args
        except Exception as exc:  # as in start(): never more than a lost speed-up
            logger.info("drill_env: no helper process for %s (%s: %s)", getattr(dispatcher, "__name__", dispatcher),
                        type(exc).__name__, exc)

    def __enter__(self):
        if self._args is not None:
            from numba.core import event

            ahead = self

            class _OnCompile(event.Listener):
                def on_start(self, ev):
                    d = (ev.data or {}).get("dispatcher")
                    if (ahead._args is not None and d is not None and d is not ahead.dispatcher
                            and (getattr(getattr(d, "py_func", None), "__module__", "") or "").startswith(
                                ahead.watch_prefix)):
                        args, ahead._args = ahead._args, None
                        ahead.pending = start(ahead.dispatcher, args, ahead._environ)

                def on_end(self, ev):
                    pass

            self._listener = _OnCompile()
            event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc_info):
        if self._listener is not None:
            from numba.core import event

            event.unregister("numba:compile", self._listener)
            self._listener = None
        self._args = None
        return False

    def wait(self) -> bool:
        """Wait for the helper, if one started (True when it compiled the function)."""
        return self.pending.wait() if self.pending is not None else False


DIFFERENT_PACKAGE = 3
"""The helper's exit status when it imported another drill_env than its parent's."""


def main(stream=None) -> int:
    """The helper: read (module, attribute name, signature, the parent's drill_env file) from
    ``stream`` (stdin) and compile that module attribute's dispatcher for the signature, into
    the cache; exit with :data:`DIFFERENT_PACKAGE` if this drill_env is not the parent's."""
    stream = sys.stdin.buffer if stream is None else stream
    module, name, sig, parent_package = pickle.load(stream)  # written by start() in the parent process
    import drill_env

    if os.path.abspath(drill_env.__file__) != parent_package:
        print(f"drill_env: the helper imported {drill_env.__file__}, not {parent_package}", file=sys.stderr)
        return DIFFERENT_PACKAGE
    getattr(importlib.import_module(module), name).compile(sig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
