"""``pg.falsify``: a falsification search from Python, its evaluations handed back as a table
(docs/python.md, docs/falsify.md)."""
from dataclasses import dataclass
from pathlib import Path


@dataclass
class FalsifyRun:
    """What a search came to: ``found`` {requirement: [rows of each run]}, ``out`` its
    directory (evaluations.parquet, counterexamples, report.md)."""

    found: dict
    out: Path

    @property
    def falsified(self):
        """{requirement: True where some run broke it}."""
        return {name: any(r["falsified"] for rows in runs for r in rows)
                for name, runs in self.found.items()}

    @property
    def counterexamples(self):
        """{requirement: the suite file that replays its first falsifying drive}."""
        return {name: self.out / f"counterexample_{name}.yaml"
                for name, hit in self.falsified.items() if hit}

    def to_pandas(self):
        """Every evaluation, a row: as ``evaluations.parquet`` (docs/falsify.md)."""
        import pandas as pd
        return pd.read_parquet(self.out / "evaluations.parquet")


def falsify(search, out, budget=None, seed=0, runs=1, requirements=None, workers=None,
            scheduler=None, serial=False, progress=False):
    """Search for the drives that break the requirements of `search`, as ``pgbox-sim
    falsify`` does.

    Parameters
    ----------
    search : str or Path
        A search file (docs/falsify.md).
    out : str or Path
        Where its evaluations, counterexamples and report go.
    budget, seed, runs, requirements, workers, scheduler, serial
        As the command's options (``--budget`` ...); `serial` runs the drives in this process.

    Returns
    -------
    FalsifyRun

    Raises
    ------
    ConfigError
        A bad search file, naming the field.
    """
    from ..falsification.search_file import load_search
    from ..falsification.search_run import run_search
    found = run_search(load_search(search), out, budget=budget, seed=seed, runs=runs,
                       requirements=requirements, workers=workers, scheduler=scheduler,
                       serial=serial, progress=progress)
    return FalsifyRun(found, Path(out))
