"""The optimisers a falsification search minimises a requirement's robustness with, each on the
unit cube and seeded: CMA-ES by ``cma``, TPE by ``optuna``, and uniform random sampling, the
baseline. Each proposes a batch of points (:meth:`ask`) and takes their robustness
(:meth:`tell`); a batch's size is the optimiser's own (CMA-ES: its population) or the
search's, never the number of workers, so that a seed gives the same points on a laptop and on
a cluster.
"""
import numpy as np


class RandomSearch:
    """Uniform random points, `batch` at a time, from one seeded generator."""

    def __init__(self, dim, seed, batch, **_):
        self.dim, self.batch = dim, batch
        self.rng = np.random.default_rng(seed)

    def ask(self):
        return [row for row in self.rng.random((self.batch, self.dim))]

    def tell(self, points, values):
        pass


class CMAES:
    """CMA-ES (``cma``) within the cube's bounds, from its centre; `sigma` the initial step
    (a part of the cube's side), `population` its size (default cma's, 4 + 3 ln n)."""

    def __init__(self, dim, seed, batch, sigma=0.3, population=None, **_):
        import cma
        options = {"bounds": [0.0, 1.0], "seed": int(seed) + 1, "verbose": -9,
                   "verb_log": 0, "verb_disp": 0}
        if population:
            options["popsize"] = int(population)
        self.es = cma.CMAEvolutionStrategy([0.5] * dim, float(sigma), options)
        self._asked = None

    def ask(self):
        self._asked = self.es.ask()
        return [np.asarray(p, dtype=float) for p in self._asked]

    def tell(self, points, values):
        # a robustness of +-inf (nothing measured) is a large finite value to CMA-ES
        finite = [float(np.clip(v, -1e12, 1e12)) for v in values]
        self.es.tell(self._asked, finite)


class TPE:
    """Optuna's tree-structured Parzen estimator, `batch` trials asked at a time (a constant
    liar among them), after `startup` random ones (default optuna's 10)."""

    def __init__(self, dim, seed, batch, startup=None, **_):
        import optuna
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        kw = {"seed": int(seed), "constant_liar": True, "multivariate": True}
        if startup:
            kw["n_startup_trials"] = int(startup)
        self.study = optuna.create_study(direction="minimize",
                                         sampler=optuna.samplers.TPESampler(**kw))
        self.dim, self.batch, self._trials = dim, batch, []

    def ask(self):
        self._trials = [self.study.ask() for _ in range(self.batch)]
        return [np.array([t.suggest_float(f"x{k}", 0.0, 1.0) for k in range(self.dim)])
                for t in self._trials]

    def tell(self, points, values):
        for trial, v in zip(self._trials, values):
            self.study.tell(trial, float(np.clip(v, -1e12, 1e12)))


OPTIMIZERS = {"random": RandomSearch, "cmaes": CMAES, "tpe": TPE}


def make_optimizer(spec, dim, seed, batch):
    """The optimiser of a search file's ``optimizer`` mapping (``kind`` and its options)."""
    options = {k: v for k, v in spec.items() if k != "kind"}
    return OPTIMIZERS[spec.get("kind", "cmaes")](dim, seed, batch, **options)
