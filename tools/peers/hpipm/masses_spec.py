#!/usr/bin/env python3
"""Reproduces masses_spec(N) of codegen/examples/budgets.rs (same text)."""
import sys

def masses_spec(nm):
    n, m = 2 * nm, nm // 2
    a = [[0] * n for _ in range(n)]
    for i in range(nm):
        a[i][nm + i] = 1
        a[nm + i][i] = -2
        if i > 0:
            a[nm + i][i - 1] = 1
        if i + 1 < nm:
            a[nm + i][i + 1] = 1
    b = [[0] * m for _ in range(n)]
    for j in range(m):
        b[nm + 2 * j][j] = 1
        b[nm + 2 * j + 1][j] = -1
    row = lambda r: "[" + ", ".join(str(x) for x in r) + "]"
    rows = lambda mat: ", ".join(row(r) for r in mat)
    names = lambda p, k: ", ".join(f'"{p}{i}"' for i in range(1, k + 1))
    states = f"{names('p', nm)}, {names('v', nm)}"
    c = [0] * n
    c[0] = 1
    return (f'name = "masses{nm}"\nhorizon = 30\n\n[model]\nkind = "continuous"\ndt = 0.5\n'
            f"a = [{rows(a)}]\nb = [{rows(b)}]\nc = [{row(c)}]\nstates = [{states}]\ninputs = [{names('u', m)}]\n\n"
            f"[cost]\nq = {row([1] * n)}\nr = {row([1] * m)}\ntracking = false\n\n"
            f"[[boxes]]\non = [{states}]\nlower = -4.0\nupper = 4.0\n\n"
            f"[[boxes]]\non = [{names('u', m)}]\nlower = -0.5\nupper = 0.5\n\n"
            f"[solver]\niterations = 5\nkappa = 0.01\n")

if __name__ == "__main__":
    for arg in sys.argv[2:]:
        N = int(arg)
        with open(f"{sys.argv[1]}/masses{N}.toml", "w") as f:
            f.write(masses_spec(N))
