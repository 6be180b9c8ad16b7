"""Exporter: walks each CasADi Function's algorithm into a JSON IR for `codegen/`.

    python -m threepiece_model.export --out generated/ir [--model wagon]

Per function one file `<model>__<function>.json` holding the input/output names and sparsity (CSC), the
instruction list, and golden vectors: CasADi's own outputs at random input points (fixed seed, so the same model gives
the same bytes). Operation codes are written by their CasADi names (`OP_ADD` -> "ADD"), never as integers, which
change between CasADi versions. Constants are written as Python `repr` strings, which round-trip exactly.

A model-level file `<model>__model.json` holds the names: state layout, parameters (with unit and constraint), track
inputs and element components.
"""

import argparse
import hashlib
import json
import os
import sys
import tomllib

import casadi as ca
import numpy as np

from . import params as P

N_GOLDEN = 20
SEED = 20260101

OP_NAMES = {}
for _n in dir(ca):
    if _n.startswith("OP_"):
        OP_NAMES.setdefault(getattr(ca, _n), _n[3:])


def sparsity(sp):
    return {
        "nrow": sp.size1(),
        "ncol": sp.size2(),
        "nnz": sp.nnz(),
        "colind": [int(v) for v in sp.colind()],
        "row": [int(v) for v in sp.row()],
    }


def algorithm(f):
    """The instruction list: [op, out_work, *in_work] / ["CONST", out, "repr"] / ["INPUT", out, i, nz] /
    ["OUTPUT", o, nz, in_work]."""
    ins = []
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        name = OP_NAMES.get(op)
        if name is None:
            raise SystemExit("exporter: CasADi operation code %d has no OP_ name in this CasADi" % op)
        o = [int(v) for v in f.instruction_output(k)]
        i = [int(v) for v in f.instruction_input(k)]
        if name == "CONST":
            ins.append([name, o[0], repr(float(f.instruction_constant(k)))])
        elif name == "INPUT":
            ins.append([name, o[0], i[0], i[1]])
        elif name == "OUTPUT":
            ins.append([name, o[0], o[1], i[0]])
        else:
            ins.append([name] + o + i)
    return ins


def golden_inputs(f, rng, defaults):
    """Random input points near physical values: parameters within +-10 % of the loaded wagon's values, small
    displacements and rotations, moderate velocities, curving inputs of real tracks, speed 0-40 m/s."""
    scales = {"q": 0.01, "qd": 0.2, "track": None, "speed": None, "p": None}
    vals = []
    for j in range(f.n_in()):
        name = f.name_in(j)
        n = f.nnz_in(j)
        if name == "p":
            v = np.array(defaults) * rng.uniform(0.9, 1.1, n)
        elif name == "track":
            v = np.zeros(n)
            v[0::4] = rng.uniform(-1 / 300, 1 / 300, n // 4)
            v[1::4] = rng.uniform(-0.1, 0.1, n // 4)
            v[2::4] = rng.uniform(-2e-3, 2e-3, n // 4)
            v[3::4] = rng.uniform(-1e-4, 1e-4, n // 4)
        elif name == "speed":
            v = rng.uniform(0.0, 40.0, n)
        else:
            v = rng.uniform(-1, 1, n) * scales.get(name, 1.0)
        vals.append(v)
    return vals


def export_function(f, model, defaults, rng, fixed_points=None):
    points = []
    draws = [golden_inputs(f, rng, defaults) for _ in range(N_GOLDEN)]
    if fixed_points:
        draws = [[np.array(x, dtype=float) for x in pt] for pt in fixed_points] + draws
    for xs in draws:
        args = [ca.DM(f.sparsity_in(j), xs[j]) for j in range(f.n_in())]
        outs = f.call(args)
        points.append(
            {
                "inputs": [[float(v) for v in x] for x in xs],
                "outputs": [[float(v) for v in np.array(o.nonzeros())] for o in outs],
            }
        )
    return {
        "model": model,
        "function": f.name(),
        "casadi_version": ca.__version__,
        "n_instructions": f.n_instructions(),
        "n_work": f.sz_w(),
        "inputs": [dict(name=f.name_in(j), **sparsity(f.sparsity_in(j))) for j in range(f.n_in())],
        "outputs": [dict(name=f.name_out(j), **sparsity(f.sparsity_out(j))) for j in range(f.n_out())],
        "instructions": algorithm(f),
        "golden": points,
    }


def dump(obj, path):
    """Deterministic JSON: sorted keys, one instruction per line (readable diffs), atomic write."""
    body = dict(obj)
    instr = body.pop("instructions", None)
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    if instr is not None:
        lines = ",\n".join(json.dumps(i, separators=(",", ":")) for i in instr)
        text = text[:-1] + ',"instructions":[\n' + lines + "\n]}"
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(text + "\n")
    os.replace(tmp, path)


def sources_sha256():
    """Provenance: SHA-256 over the model package's Python sources (file names and contents, in name order)."""
    here = os.path.dirname(os.path.abspath(__file__))
    h = hashlib.sha256()
    for name in sorted(n for n in os.listdir(here) if n.endswith(".py")):
        h.update(name.encode() + b"\0")
        with open(os.path.join(here, name), "rb") as fh:
            h.update(fh.read() + b"\0")
    return h.hexdigest()


# the functions of the right-hand side's hot path that a fixed-model build folds the parameters into
FIXED_FUNCTIONS = ["forces", "elements", "elements_jac", "forces_elements"]


def load_defaults(path, names):
    with open(path, "rb") as fh:
        data = tomllib.load(fh)
    out = []
    for n in names:
        sec, key = n.split(".", 1)
        out.append(float(data[sec][key]))
    return out


def build(model):
    if model == "wagon":
        from .wagon import Wagon

        m = Wagon()
        return m.functions(), m.metadata(), P.NAMES
    if model == "opcheck":
        from .opcheck import OpCheck

        m = OpCheck()
        return m.functions(), m.metadata(), []
    if model == "wheelset":
        from .wheelset import Wheelset

        m = Wheelset()
        return m.functions(), m.metadata(), m.param_names()
    raise SystemExit("exporter: unknown model %r (known: wagon, wheelset, opcheck)" % model)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="folder for the IR files")
    ap.add_argument("--model", default="wagon", choices=["wagon", "wheelset", "opcheck"])
    ap.add_argument("--defaults", help="TOML parameter file around which golden points are drawn")
    ap.add_argument(
        "--fixed",
        action="append",
        default=[],
        help="TOML parameter file whose values the generator folds into a fixed-model build of the hot-path "
        "functions (repeatable; wagon only)",
    )
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    funcs, meta, names = build(a.model)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    defaults = []
    if names:
        defaults_path = a.defaults or os.path.join(
            root, "params", "loaded.toml" if a.model == "wagon" else a.model + ".toml"
        )
        defaults = load_defaults(defaults_path, names)
    fixed = None
    if a.model == "opcheck":
        from .opcheck import OpCheck

        fixed = OpCheck.golden_points()
    rng = np.random.default_rng(SEED)
    meta = dict(meta)
    meta["functions"] = [f.name() for f in funcs]
    meta["casadi_version"] = ca.__version__
    meta["model_sources_sha256"] = sources_sha256()
    dump(meta, os.path.join(a.out, "%s__model.json" % a.model))
    for f in funcs:
        ir = export_function(f, a.model, defaults, rng, fixed)
        dump(ir, os.path.join(a.out, "%s__%s.json" % (a.model, f.name())))
        print("exported %s.%s: %d instructions" % (a.model, f.name(), f.n_instructions()), file=sys.stderr)
    for path in a.fixed if names else []:
        # the values of a parameter file, for the generator to fold into constants (the fixed-model build)
        stem = os.path.splitext(os.path.basename(path))[0]
        rel = os.path.relpath(os.path.abspath(path), root)
        spec = {"model": a.model, "name": stem, "source": rel, "functions": FIXED_FUNCTIONS,
                "input": "p", "values": [repr(x) for x in load_defaults(path, names)]}
        dump(spec, os.path.join(a.out, "%s__fixed_%s.json" % (a.model, stem)))
        print("exported %s: fixed build of %s with %s" % (a.model, ", ".join(FIXED_FUNCTIONS), rel), file=sys.stderr)


if __name__ == "__main__":
    main()
