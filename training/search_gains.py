"""Search Z-Torque's gains in simulation for every scenario of a suite, and write the table.

    python -m training.search_gains [--env DrillEnv/SetPoint-v1] [--suite heldout] [--scenario K=V,...]
        [--table agents/data/searched_z_torque.json] [--check N]

For each scenario the benchmark's classical env (torque mode, 0.02 s, the scenario's sensor
noise on the surface env) is built as ``training.evaluate`` builds it, and
:func:`agents.gain_search.search_z_torque_gains` scores the (Z, kp) grid on the scenario's
string and set points (tuning seeds 1000 and 1001, disjoint from the benchmark's).  The
results are merged into ``--table`` (default the shipped one, which the benchmark's
``z-torque-searched`` controller reads); entries already there are kept unless
``--refresh``.  ``--check N`` instead re-runs the search of N table entries (the first N
keys in sorted order) and exits 1 when any differs from the table: the table is current.
Cost: about 30-60 s per scenario on one core (208 pairs x 2 seeds as rows of one vector env).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time

from agents.gain_search import (DEFAULT_TABLE, GainSearchConfig, load_table, search_inputs, search_key,
                                search_z_torque_gains, write_table)

from .suites import SUITES, scenarios_from_args

CONTROLLER = "z-torque-searched"


def scenario_inputs(env_id: str, scenario) -> tuple[str, dict, dict]:
    """(env_id, env_kwargs, scenario dict) of the search for one benchmark scenario: the env the
    benchmark makes for the classical controller (``training.evaluate.env_kwargs``)."""
    from .evaluate import RunSpec, make_env

    spec = RunSpec(CONTROLLER, "classical", CONTROLLER, scenario, 0, 60.0, 20.0, env_id)
    env, _ = make_env(spec)
    try:
        from .evaluate import scenario_tuning

        return search_inputs(env, scenario.rpm, scenario.wob_n, scenario_tuning(scenario))
    finally:
        env.close()


def missing_entries(env_id: str, scenarios, table: str | None, config: GainSearchConfig | None = None) -> list:
    """The scenarios whose search is not in ``table``: ``[(scenario, key, inputs)]``."""
    config = config or GainSearchConfig()
    have = load_table(table) if table else {}
    out = []
    for sc in scenarios:
        inputs = scenario_inputs(env_id, sc)
        key = search_key(*inputs, config)
        if key not in have:
            out.append((sc, key, inputs))
    return out


def search_suite(env_id: str, scenarios, table: str, refresh: bool = False, log=print,
                 config: GainSearchConfig | None = None, write_to: str | None = None) -> dict:
    """Search every scenario missing from ``table`` (all with ``refresh``) and write the merged
    table to ``write_to`` (default ``table``).  Returns the merged entries."""
    config = config or GainSearchConfig()
    entries = dict(load_table(table)) if table else {}
    todo = [(sc, search_key(*scenario_inputs(env_id, sc), config), scenario_inputs(env_id, sc))
            for sc in scenarios] if refresh else missing_entries(env_id, scenarios, table, config)
    for k, (sc, key, inputs) in enumerate(todo, 1):
        log(f"[{k}/{len(todo)}] {sc.name}: searching")
        result = search_z_torque_gains(*inputs, config, log=log)
        result["scenario_name"] = sc.name
        entries[key] = result
        write_table(entries, write_to or table, meta=_meta(config))  # after every scenario: nothing lost
    if not todo and write_to and write_to != table:
        write_table(entries, write_to, meta=_meta(config))
    return entries


def _meta(config: GainSearchConfig) -> dict:
    from drill_env.determinism import numerics_record

    return {"written_by": "python -m training.search_gains", "search": config.to_json(),
            "numerics": numerics_record()}


def check_table(table: str, n: int, log=print) -> list[str]:
    """Re-run the search of ``n`` entries of ``table``; the keys whose result differs."""
    entries = load_table(table)
    differ = []
    for key in sorted(entries)[:n]:
        e = entries[key]
        cfg = GainSearchConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in e["search"].items()})
        kw = {k: v for k, v in e["env_kwargs"].items() if k != "episode_s"}
        again = search_z_torque_gains(e["env_id"], kw, e["scenario"], cfg)
        same = all(again[k] == e[k] for k in ("impedance_n_m_s", "kp_n_m_s", "score_mean_ssi", "grid_mean_ssi"))
        log(f"{key} ({e.get('scenario_name')}): {'same' if same else 'DIFFERS'}")
        if not same:
            differ.append(key)
    return differ


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m training.search_gains",
                                description="Search Z-Torque's gains in simulation per scenario (the benchmark's "
                                            "z-torque-searched reference).")
    p.add_argument("--env", default="DrillEnv/SetPoint-v1")
    p.add_argument("--suite", choices=sorted(SUITES), default=None)
    p.add_argument("--scenario", nargs="+", action="extend", default=[], metavar="KEY=VALUE[,KEY=VALUE...]")
    p.add_argument("--table", default=DEFAULT_TABLE, help=f"the table to merge into (default {DEFAULT_TABLE})")
    p.add_argument("--refresh", action="store_true", help="search again the scenarios already in the table")
    p.add_argument("--check", type=int, default=None, metavar="N",
                   help="re-run N entries of the table and exit 1 if any differs")
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    log = lambda *a: print(*a, file=sys.stderr, flush=True)  # noqa: E731
    if args.check is not None:
        if args.check < 1:
            parser.error(f"--check must be >= 1, got {args.check}")
        try:
            differ = check_table(args.table, args.check, log)
        except (OSError, ValueError, KeyError) as exc:
            parser.exit(2, f"search_gains: error: {exc}\n")
        print(json.dumps({"checked": args.check, "differ": differ}))
        return 1 if differ else 0
    scenarios = scenarios_from_args(parser, args.scenario, args.suite)
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(sys.stderr):
            entries = search_suite(args.env, scenarios, args.table, refresh=args.refresh, log=log)
    except (OSError, ValueError) as exc:
        parser.exit(2, f"search_gains: error: {exc}\n")
    print(f"{len(entries)} entries in {args.table} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
