"""Published experimental results (cases/experiments.csv), kept apart from the inputs."""

from __future__ import annotations

import pandas as pd

from .paths import CASES


def load_experiments() -> pd.DataFrame:
    """Columns: mix, test, quantity, value (SI), unit, time_s (NaN: final value), note."""
    return pd.read_csv(CASES / "experiments.csv")


def for_mix(mix: str, test: str = "slump") -> pd.DataFrame:
    df = load_experiments()
    return df[(df["mix"] == mix) & (df["test"] == test)]
