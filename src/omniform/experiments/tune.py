"""Gain tuning with Optuna: a seeded TPE search over chosen scenario parameters.

Objective (one scalar, maximized)::

    success_rate - 0.01 * median(formation_rmse)

over the trial's episodes (all trials use the same seeds, ``seed .. seed+episodes-1``: common
random numbers). A formation RMSE is ~0.1-1 m, so the second term only breaks ties between
gains of (nearly) equal success rate: maximize success first, then minimize formation RMSE.

With ``storage`` (e.g. ``sqlite:///tune.db``) the study is stored and the same command resumes
it: ``trials`` is the total number of finished trials wanted. A new study first evaluates the
scenario's own gains (clipped into the search ranges), so the best is never worse than them.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import statistics
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from omniform.config import Scenario, load_scenario, scenario_hash
from omniform.experiments.sweep import override
from omniform.metrics.stats import wilson_interval

#: Weight of the median formation RMSE (m) in the objective.
RMSE_WEIGHT = 0.01

GAINS = ("c_f", "c_p", "c_i", "c_d", "c_alpha", "c_zeta")


@dataclass(frozen=True)
class ParamSpec:
    """One searched parameter: ``key`` (dotted scenario key) in ``[low, high]``, log scale or not."""

    name: str
    key: str
    low: float
    high: float
    log: bool = False

    def text(self) -> str:
        return f"{self.name}={self.low:g}:{self.high:g}" + (":log" if self.log else "")


DEFAULT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("c_f", "controller.gains.c_f", 2.0, 20.0),
    ParamSpec("c_p", "controller.gains.c_p", 0.2, 5.0, log=True),
    ParamSpec("c_i", "controller.gains.c_i", 0.0, 2.0),
    ParamSpec("c_alpha", "controller.gains.c_alpha", 50.0, 1500.0, log=True),
    ParamSpec("c_zeta", "controller.gains.c_zeta", 0.5, 30.0, log=True),
)


def parse_param(text: str) -> ParamSpec:
    """``c_f=5:15`` or ``controller.gains.c_alpha=100:1000:log`` -> :class:`ParamSpec`."""
    name, sep, rng = text.partition("=")
    name = name.strip()
    parts = rng.split(":")
    if not sep or not name or len(parts) not in (2, 3) or (len(parts) == 3 and parts[2].strip() != "log"):
        raise ValueError(f"--param: expected NAME=LO:HI or NAME=LO:HI:log, got {text!r}")
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"--param {text!r}: LO and HI must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        raise ValueError(f"--param {text!r}: need finite LO < HI")
    log = len(parts) == 3
    if log and low <= 0:
        raise ValueError(f"--param {text!r}: a log range needs LO > 0")
    key = name if "." in name else (f"controller.gains.{name}" if name in GAINS else name)
    if "." not in key:
        import difflib

        close = difflib.get_close_matches(name, GAINS, n=1, cutoff=0.6)
        hint = (
            f"; did you mean '{close[0]}'?"
            if close
            else f" (gains: {', '.join(GAINS)}, or a dotted scenario key)"
        )
        raise ValueError(f"--param {text!r}: unknown parameter {name!r}{hint}")
    return ParamSpec(short_name(key), key, low, high, log)


def short_name(key: str) -> str:
    return key.rsplit(".", 1)[-1] if key.startswith("controller.gains.") else key


@dataclass
class Evaluation:
    """Measured outcome of one set of parameters."""

    successes: int
    episodes: int
    median_formation_rmse: float
    seed: int

    @property
    def rate(self) -> float:
        return self.successes / self.episodes if self.episodes else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)

    @property
    def objective(self) -> float:
        return self.rate - RMSE_WEIGHT * self.median_formation_rmse

    @classmethod
    def of_trial(cls, trial: Any, seed: int) -> Evaluation:
        """The evaluation an Optuna trial stored in its user attributes."""
        a = trial.user_attrs
        return cls(int(a["successes"]), int(a["episodes"]), float(a["median_formation_rmse"]), seed)


@dataclass
class TuneResult:
    study_name: str
    storage: str | None
    trials: int
    best_number: int
    best_params: dict[str, float]
    keys: dict[str, str]
    best: Evaluation
    baseline: Evaluation | None = None
    validation: Evaluation | None = None
    extra: dict[str, Any] = field(default_factory=dict)


def evaluate(scenario: Scenario, episodes: int, seed: int) -> Evaluation:
    """Run ``episodes`` episodes from ``seed`` and measure success and median formation RMSE."""
    from omniform.simulation.engine import run_batch

    batch = run_batch(scenario, episodes=episodes, seed=seed, log_episodes=(), chunk=max(episodes, 1))
    rs = batch.results
    rmse = [r.formation_rmse for r in rs if math.isfinite(r.formation_rmse)]
    med = statistics.median(rmse) if rmse else 0.0
    return Evaluation(sum(r.success for r in rs), len(rs), float(med), seed)


def _gains_overrides(params: Sequence[ParamSpec], values: dict[str, float]) -> list[str]:
    return [override(p.key, float(values[p.name])) for p in params]


def _check_params(source: str, overrides: Sequence[str], params: Sequence[ParamSpec]) -> Scenario:
    names = [p.name for p in params]
    if len(set(names)) != len(names):
        raise ValueError("--param: a parameter is given twice")
    load_scenario(source, [*overrides, *(override(p.key, p.low) for p in params)])
    load_scenario(source, [*overrides, *(override(p.key, p.high) for p in params)])
    return load_scenario(source, overrides)


def _current_value(scenario: Scenario, key: str) -> Any:
    node: Any = scenario.model_dump(mode="json")
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def tune(
    source: str,
    trials: int,
    episodes: int = 100,
    seed: int = 0,
    params: Sequence[ParamSpec] | None = None,
    overrides: Sequence[str] = (),
    storage: str | None = None,
    study_name: str | None = None,
    validate: int = 0,
    progress: bool = False,
) -> TuneResult:
    """Run (or resume) a TPE study until it has ``trials`` finished trials; see the module doc."""
    import optuna

    if trials < 1:
        raise ValueError("--trials must be at least 1")
    if episodes < 1:
        raise ValueError("--episodes must be at least 1")
    if seed < 0 or validate < 0:
        raise ValueError("--seed and --validate must be non-negative")
    space = list(params) if params else list(DEFAULT_PARAMS)
    base = _check_params(source, overrides, space)
    if study_name is None:
        ident = json.dumps([scenario_hash(base), [p.text() for p in space], episodes, seed])
        study_name = f"tune-{base.name}-{hashlib.sha256(ident.encode()).hexdigest()[:10]}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed)
    with storage_errors(storage):
        study = optuna.create_study(
            study_name=study_name,
            storage=None if storage is None else optuna.storages.get_storage(storage),
            direction="maximize",
            sampler=sampler,
            load_if_exists=True,
        )
    with storage_errors(storage):
        return _run_study(
            study, storage, source, trials, episodes, seed, space, overrides, base, validate, progress
        )


def _run_study(
    study: Any,
    storage: str | None,
    source: str,
    trials: int,
    episodes: int,
    seed: int,
    space: Sequence[ParamSpec],
    overrides: Sequence[str],
    base: Scenario,
    validate: int,
    progress: bool,
) -> TuneResult:
    """The trials of an opened study, then its best and baseline evaluations (see :func:`tune`)."""
    import optuna

    study_name = str(study.study_name)
    finished = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not study.trials:
        _enqueue_baseline(study, base, space)

    def objective(trial: optuna.Trial) -> float:
        values = {p.name: trial.suggest_float(p.name, p.low, p.high, log=p.log) for p in space}
        scenario = load_scenario(source, [*overrides, *_gains_overrides(space, values)])
        ev = evaluate(scenario, episodes, seed)
        for key in ("successes", "episodes", "median_formation_rmse"):  # what Evaluation.of_trial reads
            trial.set_user_attr(key, getattr(ev, key))
        return ev.objective

    remaining = max(0, trials - len(finished))
    if remaining:
        from tqdm import tqdm

        with tqdm(
            total=trials,
            initial=len(finished),
            desc=study_name,
            unit="trial",
            file=sys.stderr,
            disable=not progress,
        ) as bar:
            study.optimize(objective, n_trials=remaining, callbacks=[lambda _s, _t: bar.update(1)])
    best = study.best_trial
    ev = Evaluation.of_trial(best, seed)
    baseline = None
    for t in study.trials:
        if t.user_attrs.get("baseline") and t.state == optuna.trial.TrialState.COMPLETE:
            baseline = Evaluation.of_trial(t, seed)
    validation = None
    best_params = {p.name: float(best.params[p.name]) for p in space}
    if validate:
        scenario = load_scenario(source, [*overrides, *_gains_overrides(space, best_params)])
        validation = evaluate(scenario, validate, seed + episodes)
    n_done = sum(1 for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE)
    return TuneResult(
        study_name=study_name,
        storage=storage,
        trials=n_done,
        best_number=best.number,
        best_params=best_params,
        keys={p.name: p.key for p in space},
        best=ev,
        baseline=baseline,
        validation=validation,
    )


def _enqueue_baseline(study: Any, base: Scenario, space: Sequence[ParamSpec]) -> None:
    """A new study first evaluates the scenario's own values, clipped into the search ranges."""
    start: dict[str, float] = {}
    for p in space:
        v = _current_value(base, p.key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            start[p.name] = min(max(float(v), p.low), p.high)
    if len(start) == len(space):
        study.enqueue_trial(start, user_attrs={"baseline": True})


@contextlib.contextmanager
def storage_errors(storage: str | None) -> Iterator[None]:
    """Turn what a bad ``--storage`` URL makes Optuna/SQLAlchemy raise into a ``ValueError`` that
    names the option, says what is wrong and gives an example of a good URL."""
    if storage is None:
        yield
        return
    import sqlalchemy.exc

    try:
        yield
    except sqlalchemy.exc.SQLAlchemyError as err:
        raise ValueError(f"--storage {storage!r}: {_storage_reason(err)}; e.g. sqlite:///tune.db") from None
    except ImportError as err:  # Optuna: the URL's database driver is not installed
        raise ValueError(
            f"--storage {storage!r}: the database driver for this URL is not installed ({err}); install it "
            "(e.g. psycopg2 for postgresql://, pymysql for mysql+pymysql://) or use sqlite:///tune.db"
        ) from None


def _storage_reason(err: Exception) -> str:
    import sqlalchemy.exc

    orig = getattr(err, "orig", None)
    text = str(orig if orig is not None else err).splitlines()[0]
    if isinstance(err, sqlalchemy.exc.NoSuchModuleError):
        return f"unknown database dialect ({text})"
    if isinstance(err, sqlalchemy.exc.ArgumentError):
        return f"not a database URL ({text})"
    low = text.lower()
    if "not a database" in low:
        return "the file is not an SQLite database (give a new file or an Optuna study database)"
    if "unable to open" in low:
        return (
            "the database file cannot be opened (its folder is missing or not writable, or the path "
            "runs through a file)"
        )
    if "readonly" in low:
        return "the database is read-only (make it writable)"
    if "malformed" in low:
        return f"the database is corrupt ({text})"
    return f"the storage failed ({type(err).__name__}: {text})"


def _line(label: str, ev: Evaluation) -> str:
    lo, hi = ev.interval
    return (
        f"{label}: {ev.successes}/{ev.episodes} = {100 * ev.rate:.1f} % [Wilson 95 %: {100 * lo:.1f}, "
        f"{100 * hi:.1f}] (seeds {ev.seed}..{ev.seed + ev.episodes - 1}), "
        f"median formation RMSE {ev.median_formation_rmse:.4f} m"
    )


def format_result(res: TuneResult) -> str:
    """The terminal summary of a study."""
    where = f" in {res.storage}" if res.storage else " (in memory: pass --storage to make it resumable)"
    lines = [
        f"study {res.study_name}{where}: {res.trials} trials",
        f"best trial {res.best_number}: objective {res.best.objective:.4f}",
    ]
    for name, v in res.best_params.items():
        lines.append(f"  {res.keys[name]} = {v:.6g}")
    lines.append(_line("success", res.best))
    if res.validation is not None:
        lines.append(_line("held-out", res.validation))
    if res.baseline is not None:
        lines.append(_line("scenario's own gains", res.baseline))
    lines.append("use: " + " ".join(f"--set {res.keys[n]}={v:.6g}" for n, v in res.best_params.items()))
    return "\n".join(lines)
