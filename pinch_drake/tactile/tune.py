"""Bayesian hyperparameter search (Optuna's TPE sampler, median pruning), as the paper tuned its
network (Table tbl:deepcnn), on a CPU-sized budget: each trial trains for a few minutes at most."""

from __future__ import annotations

import dataclasses as dc

from pinch_drake.tactile.data import TactileData
from pinch_drake.tactile.model import CONFIGS
from pinch_drake.tactile.train import train


def suggest(trial) -> dict:
    """The search space: architecture and training hyperparameters."""
    return {
        "conv_layers": trial.suggest_int("conv_layers", 4, 6),
        "filters": trial.suggest_categorical("filters", [8, 12, 16, 24]),
        "dense_layers": trial.suggest_int("dense_layers", 1, 3),
        "dense_units": trial.suggest_categorical("dense_units", [32, 64, 128]),
        "dropout": trial.suggest_float("dropout", 0.0, 0.1),
        "l1": trial.suggest_float("l1", 1e-8, 1e-4, log=True),
        "l2": trial.suggest_float("l2", 1e-8, 1e-2, log=True),
        "batch_size": trial.suggest_categorical("batch_size", [16, 32, 64]),
        "learning_rate": trial.suggest_float("learning_rate", 3e-4, 5e-3, log=True),
    }


def tune(data: TactileData, trials: int, minutes_per_trial: float, seed: int = 0,
         progress: bool = False) -> dict:
    """Minimises the best validation MSE; returns the best trial and every trial's result."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def objective(trial) -> float:
        config = dc.replace(CONFIGS["default"], max_minutes=minutes_per_trial, **suggest(trial))

        def report(epoch, val):
            trial.report(val, epoch)
            if trial.should_prune():
                raise optuna.TrialPruned()

        _, history = train(data, config, seed, report=report)
        return min(history.val_loss)

    study = optuna.create_study(direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=seed),
                                pruner=optuna.pruners.MedianPruner(n_warmup_steps=3))
    study.optimize(objective, n_trials=trials, show_progress_bar=progress)
    return {
        "sensor": data.sensor, "data": data.config, "trials": trials,
        "minutes_per_trial": minutes_per_trial, "seed": seed,
        "sampler": "optuna TPESampler", "pruner": "MedianPruner(n_warmup_steps=3)",
        "best_trial": study.best_trial.number, "best_value": study.best_value,
        "best_params": study.best_params,
        "all_trials": [{"number": t.number, "state": t.state.name, "value": t.value,
                        "params": t.params} for t in study.trials],
    }
