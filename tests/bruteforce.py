"""An independent, deliberately naive implementation of the synthesis semantics.

Written from docs/semantics.md without using dedsctl.synthesis: it lists every
controller, every ordered chain, every state and every outcome explicitly, and runs
the fixpoints on Python sets.  Only usable for small specs -- which is the point.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass


def _holds(expr: str, val: dict[str, bool]) -> bool:
    """Evaluate a spec expression by rewriting it to Python (tests only; inputs are generated)."""
    import re

    py = expr.replace("<->", " == ").replace("->", " <= ").replace("!", " not ").replace("&", " and ").replace("|", " or ")
    py = re.sub(r"\btrue\b", "True", py)
    py = re.sub(r"\bfalse\b", "False", py)
    # '<=' on bools is implication; '==' is iff -- but precedence differs from ours, so we parenthesise
    # at generation time (the strategies always fully parenthesise binary operators).
    return bool(eval(py, {"__builtins__": {}}, {k: bool(v) for k, v in val.items()}))  # noqa: S307


@dataclass
class Brute:
    predicates: list[str]
    controllers: list[tuple[str, tuple[str, ...], tuple[str, ...]]]
    chains: list[tuple[int, ...]]
    admissible: set[str]
    enabled: dict[str, list[tuple[int, ...]]]
    outcomes: dict[tuple[str, tuple[int, ...]], list[str]]

    @property
    def figures(self) -> dict[str, int]:
        safe_chains = {a for acts in self.enabled.values() for a in acts}
        return {
            "controllers": len(self.controllers),
            "concurrent_controllers": len(self.chains),
            "safe_controllers": len(safe_chains),
            "predicate_states": 2 ** len(self.predicates),
            "admissible_states": len(self.admissible),
            "actions": sum(len(v) for v in self.enabled.values()),
            "transitions": sum(len(self.outcomes[(x, a)]) for x, acts in self.enabled.items() for a in acts),
        }


def brute_force(data: dict) -> Brute:
    preds = list(data["predicates"])
    n = len(preds)
    laws = data["laws"]
    resources = data["resources"]
    if data.get("controllers"):
        ctrls = [(c["law"], tuple(c["input"]), tuple(c["output"])) for c in data["controllers"]]
    else:
        ctrls = []
        for p in data["predicates"].values():
            law = laws[p["law"]]
            pool = p["input"] if law["output"].get("from") == "input" else resources[law["output"]["type"]]
            for out in itertools.combinations(pool, law["output"]["size"]):
                key = (p["law"], tuple(p["input"]), tuple(out))
                if not any(c[0] == key[0] and set(c[1]) == set(key[1]) and set(c[2]) == set(key[2]) for c in ctrls):
                    ctrls.append(key)
    depth = data.get("concurrency", 1)
    chains = [ch for k in range(1, depth + 1) for ch in itertools.permutations(range(len(ctrls)), k)]

    def own(c):
        for name, p in data["predicates"].items():
            if p["law"] == c[0] and set(p["input"]) == set(c[1]):
                return name
        return None

    def affected(chain) -> set[str]:
        outs = set().union(*(set(ctrls[i][2]) for i in chain))
        res = {name for name, p in data["predicates"].items() if set(p["input"]) & outs}
        res |= {own(ctrls[i]) for i in chain} - {None}
        return res

    states = ["".join(bits) for bits in itertools.product("01", repeat=n)]

    def val(s):
        return {p: s[i] == "1" for i, p in enumerate(preds)}

    cons = data.get("constraints", {})
    dom = [s for s in states if all(_holds(e, val(s)) for e in cons.get("domain", {}).values())]
    safe = {s for s in dom if all(_holds(e, val(s)) for e in cons.get("safety", {}).values())}
    guards = {name: law.get("guard") for name, law in laws.items()}
    marked = data.get("marked")
    outcomes: dict = {}
    for x in dom:
        for ch in chains:
            aff = affected(ch)
            outs = []
            for y in dom:
                if all(x[i] == y[i] for i, p in enumerate(preds) if p not in aff):
                    outs.append(y)
            outcomes[(x, ch)] = outs

    def guard_ok(x, ch):
        return all(guards[ctrls[i][0]] is None or _holds(guards[ctrls[i][0]], val(x)) for i in ch)

    z = set(safe)
    while True:
        en = {x: [ch for ch in chains if guard_ok(x, ch) and all(y in z for y in outcomes[(x, ch)])] for x in z}
        new = {x for x in z if en[x]}
        if marked is not None:
            reach = {x for x in new if _holds(marked, val(x))}
            changed = True
            while changed:
                changed = False
                for x in new - reach:
                    if any(y in reach for ch in en[x] for y in outcomes[(x, ch)]):
                        reach.add(x)
                        changed = True
            new = reach
        if new == z:
            break
        z = new
    enabled = {x: [ch for ch in chains if guard_ok(x, ch) and all(y in z for y in outcomes[(x, ch)])] for x in z}
    return Brute(preds, ctrls, chains, z, enabled, {k: v for k, v in outcomes.items() if k[0] in z})
