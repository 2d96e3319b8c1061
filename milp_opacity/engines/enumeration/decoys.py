"""The enumeration baseline's decoy side: synthesizer cycles -> product cycles -> ratio filter -> decoy runs xi."""

from __future__ import annotations

import math
from typing import Any

from milp_opacity.engines.enumeration.search import (
    MAX_DECOYS_PER_TARGET,
    Budget,
    Decoy,
    NoTracker,
    Search,
    SetTracker,
    Target,
    min_rotation,
    path_to,
    prefix_search,
)
from milp_opacity.runs.lasso import Lasso, primitive_root_length
from milp_opacity.runs.semantics import loop_weight, observed_word
from milp_opacity.synthesizer.bipartite import build_synthesizer
from milp_opacity.ts.instance import Instance


def _max_gaps(inst: Instance, loop: list[str], aps: tuple[str, ...]) -> list[float]:
    """``J`` of the loop for each AP in one pass (the filter runs on every threaded cycle, so it must be cheap)."""
    n = len(loop)
    t = 0
    first: list[int | None] = [None] * len(aps)
    last = [0] * len(aps)
    best = [0] * len(aps)
    for i in range(n):
        lab = inst.label(loop[i])
        for a, ap in enumerate(aps):
            if ap in lab:
                f = first[a]
                if f is None:
                    first[a] = t
                else:
                    best[a] = max(best[a], t - last[a])
                last[a] = t
        t += inst.weight(loop[i], loop[(i + 1) % n])
    out: list[float] = []
    for a in range(len(aps)):
        f = first[a]
        out.append(math.inf if f is None else max(best[a], t - last[a] + f))
    return out


def decoys_for_gamma(inst: Instance, gamma: str, budget: Budget, search: Search, max_len: int | None,
                      laps: int, index: dict[tuple[int, Target], list[Decoy]]) -> None:
    synth = build_synthesizer(inst, gamma)
    prod = synth.product
    pi = inst.optimize
    st: dict[str, Any] = search.stats["per_gamma"][gamma]
    st.update(product=prod.sizes(), synthesizer=synth.sizes(), synthesizer_cycles=0, threaded_cycles=0,
              silent_cycles=0, accepting_decoy_loops=0, ratio_filter_passed=0, decoy_targets=0)
    obs = [inst.observed(q) for q, _ in prod.nodes]
    seen: set[tuple[int, ...]] = set()
    reach: dict[int, list[tuple[frozenset[str], Any]]] | None = None
    parent: dict[tuple[int, Any], tuple[int, Any] | None] = {}
    if inst.observation == "set":
        # ξ's prefix is free: every observable set a prefix can collect on the way to the loop is an option.
        dist, parent = prefix_search(inst, prod, SetTracker(None))
        reach = {}
        for (v, s) in sorted(dist, key=lambda k: (dist[k], k[0], sorted(k[1]))):
            reach.setdefault(v, []).append((s, (v, s)))
    else:
        # sequence model: ξ takes the cheapest prefix to each entry state of its loop (a baseline shortcut)
        dist, parent = prefix_search(inst, prod, NoTracker())
        plain: dict[int, tuple[int, Any]] = {v: (v, t) for v, t in dist}

    def handle(pc: tuple[int, ...]) -> None:
        pc = pc[: primitive_root_length(pc)]  # an unrolled lap may go round a product cycle twice
        key = min_rotation(pc)
        if key in seen:
            return
        seen.add(key)
        if not any(v in prod.accepting for v in pc):
            return
        st["accepting_decoy_loops"] += 1
        loop = [prod.ts_state(v) for v in pc]
        jp, jg = _max_gaps(inst, loop, (pi, gamma))
        if math.isinf(jp) or math.isinf(jg) or jp % jg != 0:
            return
        st["ratio_filter_passed"] += 1
        k = int(jp // jg)
        d = primitive_root_length(loop)
        per = loop_weight(inst, loop[:d])
        loop_obs = [obs[v] for v in pc]
        options: list[tuple[Target, Lasso]] = []
        for pos, v in enumerate(pc):
            if pc.index(v) != pos:
                continue
            rot = loop[pos:] + loop[:pos]
            if reach is not None:
                for s, rkey in reach.get(v, []):
                    e = s.union(*loop_obs)
                    if all(e != t for t, _ in options):
                        path = path_to(parent, rkey)
                        options.append((e, Lasso([prod.ts_state(u) for u in path[:-1]], rot)))
            elif v in plain:
                path = path_to(parent, plain[v])
                xi = Lasso([prod.ts_state(u) for u in path[:-1]], rot)
                w = observed_word(inst, xi)
                if all(w != t for t, _ in options):
                    options.append((w, xi))
        for target, xi in options:
            lst = index.setdefault((per, target), [])
            if len(lst) < MAX_DECOYS_PER_TARGET:
                lst.append(Decoy(gamma, xi, per, k))
                st["decoy_targets"] += 1

    for cyc in synth.cycles(length_bound=max_len):
        budget.tick()
        st["synthesizer_cycles"] += 1
        for pc in synth.threaded_cycles(cyc, length_bound=max_len, laps=laps, include_silent=True):
            budget.tick()
            if not any(obs[v] for v in pc):
                continue  # stays in one Z-state: counted with the silent cycles below
            st["threaded_cycles"] += 1
            handle(pc)
    for pc in synth.silent_cycles(length_bound=max_len):
        budget.tick()
        st["silent_cycles"] += 1
        handle(pc)
