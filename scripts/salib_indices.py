"""An ensemble's indices computed by SALib (PyPI SALib 1.6) from its own files, for
tests/ensemble.rs to hold pipesnake's estimators against: `python salib_indices.py DIR`.

Reads DIR/ensemble.json (the design: Morris or Sobol'), DIR/design.csv (each set's unit
coordinates) and DIR/samples.csv (each set's outcomes) and prints, per outcome and factor,
SALib's `sobol.analyze` S1, ST and their confidence half-widths (no second order), or
`morris.analyze`'s mu, mu_star and sigma, as JSON.
"""

import csv
import json
import sys
import warnings

import numpy as np
from SALib.analyze import morris, sobol

from peer_json import clean


def main(d):
    meta = json.load(open(f"{d}/ensemble.json"))
    factors = meta["varied"]
    with open(f"{d}/design.csv") as f:
        design = list(csv.reader(f))[1:]
    with open(f"{d}/samples.csv") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    outcomes = header[1 + len(factors):]
    x = np.array([[float(v) for v in r[1:]] for r in design])
    problem = {
        "num_vars": len(factors),
        "names": factors,
        "bounds": [[0.0, 1.0]] * len(factors),
    }
    method = meta["method"]
    out = {}
    for k, name in enumerate(outcomes):
        y = np.array([float(r[1 + len(factors) + k]) for r in rows])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if "Sobol" in method:
                s = sobol.analyze(problem, y, calc_second_order=False, num_resamples=200, seed=1)
                out[name] = {
                    f: {
                        "s1": s["S1"][i],
                        "st": s["ST"][i],
                        "s1_conf": s["S1_conf"][i],
                        "st_conf": s["ST_conf"][i],
                    }
                    for i, f in enumerate(factors)
                }
            else:
                levels = method["Morris"]["levels"]
                s = morris.analyze(problem, x, y, num_levels=levels, num_resamples=200, seed=1)
                out[name] = {
                    f: {"mu": s["mu"][i], "mu_star": s["mu_star"][i], "sigma": s["sigma"][i]}
                    for i, f in enumerate(factors)
                }
    json.dump(clean(out), sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
