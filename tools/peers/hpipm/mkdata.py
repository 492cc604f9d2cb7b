#!/usr/bin/env python3
"""Write the data file the HPIPM driver reads, for one fastmpc spec.

  mkdata.py SPEC.toml OUT.dat [CODEGEN]

Discrete A, B (and the state/input names, for the input-rate augmentation)
come from `fastmpc-codegen inspect SPEC`; weights, boxes, soft penalties and
terminal equalities from the spec itself; x0, the target and the run-time
bounds are the documented defaults of
codegen/src/instance/params_file/mod.rs (default_params):
  regulation: x0 = C' 1, no linear term;
  tracking:   x0 = 0, setpoint 1 on every output, xS = pinv([I-A; C]) [0; 1];
  run-time box sides: -0.25 / +0.25.
Scaling: fastmpc's cost is x'Qx + u'Ru + rho1 s + rho2 s^2 (no 1/2); HPIPM's is
1/2 x'Hx + g'x + 1/2 Z s^2 + z s, so H = 2Q, g = -2 Q xS, Z = 2 rho2, z = rho1
(the same numbers as the P and q of `fastmpc-codegen export-qp`).
Only diagonal weights and one axis (axes = 1) are handled; anything else is refused.
"""
import json
import subprocess
import sys
import tomllib

import numpy as np

DEFAULT_OFFSET = 1.0
DEFAULT_BAND = 0.25


def main():
    spec_path, out_path = sys.argv[1], sys.argv[2]
    codegen = sys.argv[3] if len(sys.argv) > 3 else "target/release/fastmpc-codegen"
    spec = tomllib.load(open(spec_path, "rb"))
    ins = json.loads(subprocess.check_output([codegen, "inspect", spec_path]))
    if ins["axes"] != 1 or ins["polytopes"]:
        sys.exit("mkdata: only one axis and no polytopes")
    A = np.array(ins["a"], dtype=float)
    B = np.array(ins["b"], dtype=float)
    C = np.array(ins["c"], dtype=float)
    nx, nu, T = ins["nx"], ins["nu"], ins["horizon"]
    states, inputs = ins["states"], ins["inputs"]
    cost = spec["cost"]

    def diag(key, n, default=None):
        v = cost.get(key, default)
        if v is None:
            return None
        v = np.array(v, dtype=float)
        if v.ndim != 1 or len(v) != n:
            sys.exit(f"mkdata: cost.{key} must be a diagonal of {n}")
        return v

    q = diag("q", nx)
    r = diag("r", nu)
    qf = diag("qf", nx, cost.get("q"))
    tracking = cost.get("tracking", True)
    if tracking:
        x0 = np.zeros(nx)
        K = np.vstack([np.eye(nx) - A, C])
        xs = np.linalg.pinv(K, rcond=1e-12) @ np.concatenate([np.zeros(nx), DEFAULT_OFFSET * np.ones(C.shape[0])])
    else:
        x0 = C.T @ (DEFAULT_OFFSET * np.ones(C.shape[0]))
        xs = np.zeros(nx)

    # boxes: (index, lower, upper, soft, rho1, rho2) on states / decisions
    xb, ub = [], []
    for box in spec.get("boxes", []):
        on = box["on"] if isinstance(box["on"], list) else [box["on"]]
        lo, up = box.get("lower"), box.get("upper")
        lo = -DEFAULT_BAND if lo == "runtime" else (-1e30 if lo is None else float(lo))
        up = DEFAULT_BAND if up == "runtime" else (1e30 if up is None else float(up))
        soft = box.get("soft")
        for name in on:
            rho1, rho2 = (soft["rho1"], soft["rho2"]) if soft else (0.0, 0.0)
            ent = [None, lo, up, 1 if soft else 0, rho1, rho2]
            if name in states:
                ent[0] = states.index(name)
                xb.append(ent)
            elif name in inputs:
                ent[0] = inputs.index(name)
                ub.append(ent)
            else:
                sys.exit(f"mkdata: box on unknown variable {name}")
    term = [(states.index(t["state"]), float(t["value"])) for t in ins["terminal"]]

    f = lambda v: " ".join(repr(float(x)) for x in np.ravel(v))
    with open(out_path, "w") as o:
        o.write(f"{ins['name']}\n{T} {nx} {nu}\n")
        o.write(f(A.T) + "\n")  # column-major
        o.write(f(B.T) + "\n")  # column-major
        o.write(f(x0) + "\n")
        o.write(f(2 * q) + "\n" + f(-2 * q * xs) + "\n")      # stages 1..T-1
        o.write(f(2 * qf) + "\n" + f(-2 * qf * xs) + "\n")    # stage T
        o.write(f(2 * r) + "\n" + f(np.zeros(nu)) + "\n")     # stages 0..T-1
        for lst in (xb, ub):
            o.write(f"{len(lst)}\n")
            for idx, lo, up, s, rho1, rho2 in lst:
                o.write(f"{idx} {lo!r} {up!r} {s} {2 * rho2!r} {float(rho1)!r}\n")
        o.write(f"{len(term)}\n")
        for idx, val in term:
            o.write(f"{idx} {val!r}\n")
    print(json.dumps({"problem": ins["name"], "x0": list(x0), "xS": list(xs)}), file=sys.stderr)


main()
