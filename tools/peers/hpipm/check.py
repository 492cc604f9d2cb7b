#!/usr/bin/env python3
"""Check one HPIPM solution (hpipm_masses --dump) against fastmpc's own flat QP.

  check.py SPEC.toml SOLUTION.json [CODEGEN]

`fastmpc-codegen export-qp SPEC` (default parameters) gives the QP
1/2 z'Pz + q'z, l <= Az <= u over z = (u(0), x(1), ..., u(T-1), x(T), slacks).
This maps the HPIPM solution onto z, then reports
  - the objective 1/2 z'Pz + q'z (to compare with the driver's "cost"),
  - the largest violation of l <= Az <= u,
  - an independent optimality check: the rows active at the HPIPM point are
    taken as equalities, the KKT system [P A_act'; A_act 0] is solved with
    scipy (sparse LU), and the difference to the HPIPM point and the sign of
    the multipliers of the active inequality rows are reported.
"""
import json
import re
import subprocess
import sys

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl


def csc(m):
    return sp.csc_matrix((m["nzval"], m["rowval"], m["colptr"]), shape=(m["nrows"], m["ncols"]))


def main():
    spec, solfile = sys.argv[1], sys.argv[2]
    codegen = sys.argv[3] if len(sys.argv) > 3 else "target/release/fastmpc-codegen"
    qp = json.loads(subprocess.check_output([codegen, "export-qp", spec]))
    ins = json.loads(subprocess.check_output([codegen, "inspect", spec]))
    sol = json.load(open(solfile))
    states, inputs = ins["states"], ins["inputs"]
    val = {}
    for k, u in enumerate(sol["u"]):
        for i, name in enumerate(inputs):
            val[f"{name}({k})"] = u[i]
    for k, x in enumerate(sol["x"], start=1):
        for i, name in enumerate(states):
            val[f"{name}({k})"] = x[i]
    for k, entries in enumerate(sol["soft_x"], start=1):
        for idx, sl, su in entries:
            val[("lower", states[idx], k)] = sl
            val[("upper", states[idx], k)] = su
    z = np.zeros(qp["n"])
    for j, name in enumerate(qp["variables"]):
        m = re.match(r"slack \d+ \((lower|upper) bound on (\S+), stage (\d+)\)", name)
        key = (m.group(1), m.group(2), int(m.group(3))) if m else name
        z[j] = val[key]
    P, A = csc(qp["P"]), csc(qp["A"])
    q, l, u = np.array(qp["q"]), np.array(qp["l"]), np.array(qp["u"])
    obj = 0.5 * z @ (P @ z) + q @ z
    Az = A @ z
    viol = max(0.0, float(np.max(l - Az)), float(np.max(Az - u)))
    # active set at the HPIPM point
    eq = np.isclose(l, u)
    tol = 1e-6
    at_u = (~eq) & (u < 1e19) & (np.abs(Az - u) < tol)
    at_l = (~eq) & (l > -1e19) & (np.abs(Az - l) < tol)
    act = eq | at_u | at_l
    Aa = A[act]
    rhs_b = np.where(at_l[act], l[act], u[act])
    n, ma = qp["n"], Aa.shape[0]
    K = sp.bmat([[P, Aa.T], [Aa, None]], format="csc")
    rhs = np.concatenate([-q, rhs_b])
    w = spl.spsolve(K, rhs)
    z2, y = w[:n], w[n:]
    # stationarity P z + q + A' y = 0: y >= 0 on an upper-active row, <= 0 on a lower-active one
    ya = y[~eq[act]]
    sign = np.where(at_u[act][~eq[act]], 1.0, -1.0)
    wrong_sign = float(np.max(np.concatenate([[0.0], -(sign * ya)])))
    obj2 = 0.5 * z2 @ (P @ z2) + q @ z2
    print(json.dumps({
        "problem": ins["name"],
        "flat_objective": obj,
        "driver_cost": sol["cost"],
        "max_violation": viol,
        "active_inequalities": int(np.sum(at_u | at_l)),
        "kkt_objective": obj2,
        "max_abs_z_diff": float(np.max(np.abs(z2 - z))),
        "kkt_max_violation": max(0.0, float(np.max(l - A @ z2)), float(np.max(A @ z2 - u))),
        "worst_wrong_sign_multiplier": wrong_sign,
    }))


main()
