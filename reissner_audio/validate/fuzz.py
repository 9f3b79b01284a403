"""``fuzz``: a seeded generator (numpy PCG64, the same cases on every machine; no hypothesis) mutates the
preset's TOML dict (values, types,
keys, unit suffixes, tables, kinds, shapes; 200 × strictness scenes): each renders 32 finite frames,
or is refused by a ReissnerError naming a field, or stops with an InstabilityError; anything else
(another exception, a refusal naming no field, a non-finite sample, a case over the time box) is a
failure."""
from __future__ import annotations

import copy
import math
import queue
import re
import threading
import time
import warnings

import numpy as np

from ..errors import InstabilityError, ReissnerError
from ._context import CheckResult, Context, FUZZ_ELEMENTS, FUZZ_FRAMES, FUZZ_MAX_K, FUZZ_MAX_NODE_K, FUZZ_TIMEOUT_S, _Tally


_ENUM_WORDS = [
    "circle", "rectangle", "tube", "square", "free", "clamped", "pinned", "fixed", "strike", "hammer", "pluck",
    "force", "bow", "displacement", "velocity", "acceleration", "strain", "pressure", "e1", "e2", "e3", "e4",
    "x", "nonlinear", "linear", "lgvi", "modal", "modal-leapfrog", "intrinsic", "rk4", "auto", "peak", "none",
    "cayley", "exp", "input", "", " ", "0.5", "1e3", "0.5 m", "2 kHz", "200 GPa", "nan", "inf", "true", "é", "\n",
]  # fmt: skip
_UNIT_SWAPS = [
    ("_m", "_mm"), ("_m", "_cm"), ("_m", "_in"), ("_s", "_ms"), ("_hz", "_khz"), ("_pa", "_gpa"), ("_ns", "_ms"),
    ("_kg", "_g"), ("_kg_m3", "_g_cm3"), ("_n", "_kn"), ("_m_s", "_km_h"), ("_per_m", "_per_mm"),
]  # fmt: skip


def _paths(node: object, prefix: tuple = ()) -> tuple[list[tuple], list[tuple]]:
    """(leaf paths, table paths) of parsed TOML data; list indices are ints."""
    leaves, tables = [], []
    if isinstance(node, dict):
        tables.append(prefix)
        for k, v in node.items():
            sub_l, sub_t = _paths(v, prefix + (k,))
            leaves += sub_l
            tables += sub_t
    elif isinstance(node, list) and node and all(isinstance(x, dict) for x in node):
        for i, v in enumerate(node):
            sub_l, sub_t = _paths(v, prefix + (i,))
            leaves += sub_l
            tables += sub_t
    else:
        leaves.append(prefix)
    return leaves, tables


def _get_parent(data: dict, path: tuple) -> tuple[object, object] | None:
    node = data
    for p in path[:-1]:
        try:
            node = node[p]
        except (KeyError, IndexError, TypeError):
            return None
    if isinstance(node, dict) or (isinstance(node, list) and isinstance(path[-1], int)):
        return node, path[-1]
    return None


def _apply_op(data: dict, op: tuple) -> None:
    from ..presets.loader import KIND_KEYS, SHAPE_KEYS

    kind = op[0]
    if kind in ("set", "scale", "delete", "unit", "table"):
        where = _get_parent(data, op[1])
        if where is None:
            return
        node, key = where
        if isinstance(node, list) and not (0 <= key < len(node)):
            return
        if isinstance(node, dict) and key not in node and kind != "set":
            return
        if kind == "set" or kind == "table":
            node[key] = op[2]
        elif kind == "scale":
            v = node[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                return
            node[key] = type(v)(v * op[2]) if isinstance(v, float) else int(round(v * op[2]))
        elif kind == "delete":
            del node[key]
        elif kind == "unit" and isinstance(node, dict) and isinstance(key, str):
            old, new = op[2]
            if key.endswith(old):
                node[key[: -len(old)] + new] = node.pop(key)
    elif kind == "unknown":  # a new key in a table: a typo of a real one, or any word
        where = _get_parent(data, op[1] + ("_",)) if op[1] else (data, "_")
        if where is None or not isinstance(where[0], dict):
            return
        table = where[0]
        word, value = op[2], op[3]
        if table and word.startswith("~"):  # a typo of an existing key
            keys = sorted(map(str, table))
            key = keys[hash(word) % len(keys)]
            i = len(word) % max(1, len(key))
            word = key[:i] + key[i + 1 :] + key[i : i + 1] if len(key) > 1 else key + "x"
        table[word] = value
    elif kind == "append":  # another excitation or pickup, copied from the first, mutated
        arr = data.get(op[1])
        if not isinstance(arr, list) or not arr or not isinstance(arr[0], dict):
            return
        new = copy.deepcopy(arr[min(op[2], len(arr) - 1)])
        if new and op[3] is not None:
            key = sorted(map(str, new))[op[2] % len(new)]
            new[key] = op[3]
        arr.append(new)
    elif kind == "kind":  # switch an excitation's kind, with its keys or not
        arr = data.get("excitation")
        if not isinstance(arr, list) or not arr or not isinstance(arr[op[1] % len(arr)], dict):
            return
        e = arr[op[1] % len(arr)]
        e["kind"] = op[2]
        if op[3] and op[2] in KIND_KEYS:
            defaults = {"impulse_ns": 1e-3, "duration_s": 2e-4, "width_m": 0.0, "mass_kg": 0.01, "speed_m_s": 1.0,
                        "stiffness": 1e8, "exponent": 2.0, "displacement_m": 1e-3, "signal": "input", "gain_n": 1.0}  # fmt: skip
            for ks in KIND_KEYS.values():
                for kk in ks:
                    e.pop(kk, None)
            for kk in KIND_KEYS[op[2]]:
                e[kk] = defaults[kk]
            if op[2] == "pluck":
                e["duration_s"] = 1e-3
    elif kind == "shape":
        sec = data.get("beam", {}).get("section") if isinstance(data.get("beam"), dict) else None
        if not isinstance(sec, dict):
            return
        sec["shape"] = op[1]
        if op[2] and op[1] in SHAPE_KEYS:
            dims = {"radius_m": 0.004, "width_m": 0.02, "thickness_m": 0.004, "outer_radius_m": 0.01, "inner_radius_m": 0.008}
            for ks in SHAPE_KEYS.values():
                for kk in ks:
                    sec.pop(kk, None)
            for kk in SHAPE_KEYS[op[1]]:
                sec[kk] = dims[kk]


_SPECIAL_NUMBERS = [0, 0.0, -0.0, 1, -1, 2, 1e-300, 5e-324, 1e300, 1.7976931348623157e308, math.inf, -math.inf,
                    math.nan, 2**63, 10**400, 0.5, 1e-9, 1e9]  # fmt: skip
_TEXT_CHARS = "abcxyzABC019_-. ~=[]{}\"'#\t\n\\é√∞Ω中\u200b\x00\x7f"
_TABLE_KEYS = ["shape", "radius_m", "kind", "position_m", "x"]
_ARRAY_KEYS = ["kind", "position_m", "quantity"]
_ODD_KEYS = ["length_mm", "elements ", "Radius_m", "loss", "t60_s", "tension", "rate_hz", "x"]


class _FuzzCases:
    """Mutations of a preset's TOML dict drawn from a seeded :class:`numpy.random.Generator`
    (PCG64: the same cases on every machine and platform; no hypothesis needed)."""

    def __init__(self, base: dict, rng: np.random.Generator) -> None:
        from ..presets.loader import KIND_KEYS, SHAPE_KEYS

        self.rng = rng
        leaves, tables = _paths(base)
        self.leaves = [p for p in leaves if p]
        self.tables = tables
        self.numeric = []
        for p in self.leaves:
            where = _get_parent(base, p)
            v = where[0][where[1]] if where else None
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                self.numeric.append(p)
        self.unit_leaves = [p for p in self.leaves if isinstance(p[-1], str) and any(p[-1].endswith(a) for a, _ in _UNIT_SWAPS)]
        self.kinds = sorted(KIND_KEYS) + ["bow", "Strike", ""]
        self.shapes = sorted(SHAPE_KEYS) + ["square", "Circle"]

    def pick(self, items):
        return items[int(self.rng.integers(len(items)))]

    def number(self) -> object:
        r = self.rng
        c = int(r.integers(4))
        if c == 0:  # any float64 bit pattern: NaNs, infinities, subnormals, huge and tiny
            return float(np.frombuffer(r.bytes(8), dtype=np.float64)[0])
        if c == 1:  # a float of a plausible magnitude
            return float(r.normal() * 10.0 ** int(r.integers(-12, 13)))
        if c == 2:  # integers up to ±2**70 (beyond int64, as TOML allows)
            return int(r.integers(-(2**62), 2**62)) * int(r.integers(1, 257))
        return self.pick(_SPECIAL_NUMBERS)

    def word(self) -> str:
        if self.rng.random() < 0.5:
            return self.pick(_ENUM_WORDS)
        return "".join(self.pick(_TEXT_CHARS) for _ in range(int(self.rng.integers(0, 11))))

    def scalar(self) -> object:
        import datetime as dt

        r = self.rng
        c = int(r.integers(6))
        if c == 0:
            return self.number()
        if c == 1:
            return self.word()
        if c == 2:
            return bool(r.integers(2))
        if c == 3:
            return dt.date(int(r.integers(1, 10000)), int(r.integers(1, 13)), int(r.integers(1, 29)))
        if c == 4:
            return dt.datetime(int(r.integers(1, 10000)), int(r.integers(1, 13)), int(r.integers(1, 29)), int(r.integers(24)))
        return dt.time(int(r.integers(24)), int(r.integers(60)), int(r.integers(60)))

    def number_or_word(self) -> object:
        return self.number() if self.rng.random() < 0.5 else self.word()

    def value(self) -> object:
        r = self.rng
        c = int(r.integers(6))
        if c == 0:
            return self.scalar()
        if c == 1:
            return [self.number_or_word() for _ in range(int(r.integers(0, 5)))]
        if c == 2:
            return [float(x) for x in r.uniform(-2.0, 2.0, 3)]
        if c == 3:
            return {self.pick(_TABLE_KEYS): self.number_or_word() for _ in range(int(r.integers(0, 4)))}
        if c == 4:
            return [{self.pick(_ARRAY_KEYS): self.number_or_word() for _ in range(int(r.integers(0, 3)))}
                    for _ in range(int(r.integers(0, 3)))]  # fmt: skip
        return None

    def op(self) -> tuple:
        r = self.rng
        makers = []
        if self.numeric:
            makers += [
                lambda: ("scale", self.pick(self.numeric), float(r.uniform(0.2, 5.0))),
                lambda: ("scale", self.pick(self.numeric), self.pick([0.0, -1.0, 1e-6, 1e6, 0.999, 1.001])),
                lambda: ("set", self.pick(self.numeric), self.number()),
            ]  # fmt: skip
        makers += [
            lambda: ("set", self.pick(self.leaves), self.value()),
            lambda: ("delete", self.pick(self.leaves + [t for t in self.tables if t])),
            lambda: ("unknown", self.pick(self.tables), "~" + self.word()[:3] if r.random() < 0.5 else self.pick(_ODD_KEYS), self.value()),
            lambda: ("table", self.pick([t for t in self.tables if t] or [("beam",)]), self.value()),
            lambda: ("append", self.pick(["excitation", "pickup"]), int(r.integers(0, 5)), None if r.random() < 0.5 else self.value()),
            lambda: ("kind", int(r.integers(0, 4)), self.pick(self.kinds), bool(r.integers(2))),
            lambda: ("shape", self.pick(self.shapes), bool(r.integers(2))),
        ]  # fmt: skip
        if self.unit_leaves:
            makers.append(lambda: ("unit", self.pick(self.unit_leaves), self.pick(_UNIT_SWAPS)))
        return self.pick(makers)()

    def ops(self) -> list[tuple]:
        return [self.op() for _ in range(int(self.rng.integers(1, 4)))]


_FIELD_RE = re.compile(r"\b(schema|name|description|beam|boundary|excitation|pickup|render)(\[\d+\])?(\.[A-Za-z_][\w-]*|\b)")


def _names_field(exc: ReissnerError) -> bool:
    f = getattr(exc, "field", None)
    if isinstance(f, str) and f.strip():
        return True
    msg = str(exc)
    if "cannot be built" in msg:  # the catch-all wrapper of presets.scene_from_dict
        return False
    return bool(_FIELD_RE.search(msg))


class _Worker:
    """One daemon thread that runs fuzz cases, so that a hang is seen (time box)."""

    def __init__(self) -> None:
        self.jobs: queue.Queue = queue.Queue()
        self.results: queue.Queue = queue.Queue()
        self.thread = threading.Thread(target=self._loop, daemon=True, name="validate-fuzz")
        self.thread.start()

    def _loop(self) -> None:
        while True:
            fn = self.jobs.get()
            if fn is None:
                return
            try:
                self.results.put(("ok", fn()))
            except BaseException as exc:  # noqa: BLE001 - classified by the caller
                self.results.put(("raised", exc))

    def run(self, fn, timeout: float):
        self.jobs.put(fn)
        return self.results.get(timeout=timeout)

    def stop(self) -> None:
        self.jobs.put(None)


def check_fuzz(ctx: Context) -> CheckResult:
    """Scenes mutated from the preset's TOML dict by a seeded generator (:class:`_FuzzCases`)."""
    n_examples = 200 * ctx.strictness
    base = copy.deepcopy(ctx.data)
    counts = {"rendered": 0, "refused": 0, "unstable": 0, "skipped (cost)": 0}
    fields: dict[str, int] = {}
    tally = _Tally()
    worker = _Worker()
    state = {"hung": False, "slowest": 0.0, "n": 0}

    def case(data: dict):
        try:
            scene = ctx.hooks.scene_from_dict(data, base_dir=ctx.base_dir, source="fuzz", default_name="fuzz")
        except ReissnerError as exc:
            return ("refused", exc)
        k = scene.oversampling()[0]
        if k > FUZZ_MAX_K or k * scene.beam.nodes > FUZZ_MAX_NODE_K:
            return ("skipped (cost)", None)
        try:
            synth = ctx.hooks.synth(scene)
            synth.prepare(scene.render.sample_rate_hz, FUZZ_FRAMES)
            y = synth.process(FUZZ_FRAMES).copy()
        except InstabilityError as exc:
            return ("unstable", exc)
        except ReissnerError as exc:
            return ("refused", exc)
        return ("rendered", y)

    def classify(ops: list, outcome) -> None:
        status, val = outcome
        desc = repr(ops)[:160]
        if status == "raised":
            tally.case(False, f"{type(val).__name__}: {str(val)[:120]} from {desc}")
            return
        kind, obj = val
        if kind == "refused":
            if tally.case(_names_field(obj), f"refused without naming a field: {str(obj)[:120]} from {desc}"):
                f = getattr(obj, "field", None) or "(message)"
                f = re.sub(r"\[\d+\]", "[i]", str(f))
                fields[f] = fields.get(f, 0) + 1
            counts["refused"] += 1
        elif kind == "rendered":
            counts["rendered"] += 1
            tally.case(bool(np.all(np.isfinite(obj))), f"non-finite audio from {desc}")
        elif kind == "unstable":
            counts["unstable"] += 1
            tally.case(math.isfinite(obj.time_s) and obj.node >= 0, f"odd InstabilityError {obj} from {desc}")
        else:
            counts["skipped (cost)"] += 1

    def one(ops):
        if state["hung"] or state["n"] >= n_examples:
            return
        state["n"] += 1
        data = copy.deepcopy(base)
        for op in ops:
            try:
                _apply_op(data, op)
            except Exception:  # a mutation that does not apply to this shape
                pass
        b = data.get("beam")
        if isinstance(b, dict):
            e = b.get("elements")
            if isinstance(e, int) and not isinstance(e, bool) and e > FUZZ_ELEMENTS:
                b["elements"] = FUZZ_ELEMENTS
        t0 = time.perf_counter()
        try:
            outcome = worker.run(lambda: case(data), FUZZ_TIMEOUT_S)
        except queue.Empty:
            state["hung"] = True
            tally.case(False, f"hang: no answer within {FUZZ_TIMEOUT_S:g} s from {repr(ops)[:160]}")
            return
        state["slowest"] = max(state["slowest"], time.perf_counter() - t0)
        classify(ops, outcome)

    cases = _FuzzCases(base, ctx.rng("fuzz"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        while state["n"] < n_examples and not state["hung"]:
            one(cases.ops())
    if not state["hung"]:
        worker.stop()
    n = state["n"]
    top = sorted(fields.items(), key=lambda kv: -kv[1])[:6]
    figure = (f"{n} scenes: {counts['rendered']} rendered finite, {counts['refused']} refused naming a field, "
              f"{counts['unstable']} unstable (guarded), {counts['skipped (cost)']} skipped (cost); "
              f"{tally.failures} other outcomes; slowest case {state['slowest']:.2f} s")  # fmt: skip
    scope = (f"seed {ctx.seed}, elements capped at {FUZZ_ELEMENTS}, {FUZZ_FRAMES} frames, render skipped when K > {FUZZ_MAX_K} "
             f"or nodes×K > {FUZZ_MAX_NODE_K}, time box {FUZZ_TIMEOUT_S:g} s")  # fmt: skip
    extra = "most refused fields: " + ", ".join(f"{k} {v}" for k, v in top) if top else ""
    return tally.result("fuzz", figure, scope, extra, skipped=counts["skipped (cost)"])
