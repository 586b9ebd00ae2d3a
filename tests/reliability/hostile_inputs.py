"""Generators of hostile inputs for the reliability tests (issue 13), and the runner of the
cases that must not be tried without a memory limit.

Each generator stands for a class of inputs: alias bombs of any depth and width in any
value, nesting deeper than the loader's cap, integers too long to be numbers, values whose
``repr`` is unbounded (a list that contains itself 2^40 times). :func:`run_limited` runs
cases in a subprocess under ``RLIMIT_AS`` (and a CPU limit), so that a regression fails
with MemoryError instead of swapping the machine.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]

#: Memory a case may use beyond the runner's own after its imports [bytes].
HEADROOM_BYTES = 768 * 2**20


def alias_bomb(levels: int, width: int, mapping: bool = False) -> str:
    """A one-line YAML flow value: anchor ``x0`` holds ``width`` scalars, each ``x<k>`` holds
    ``width`` aliases of ``x<k-1>``; the last expands to ``width ** levels`` scalars."""
    def body(k: int) -> str:
        items = ["1"] * width if k == 0 else [f"*x{k - 1}"] * width
        if mapping:
            return "{" + ", ".join(f"k{i}: {v}" for i, v in enumerate(items)) + "}"
        return "[" + ", ".join(items) + "]"
    return "[" + ", ".join(f"&x{k} {body(k)}" for k in range(levels)) + "]"


def alias_bomb_block(levels: int, width: int) -> str:
    """The same bomb as block-style top-level keys (the classic "billion laughs")."""
    lines = [f"x0: &x0 [{', '.join(['lol'] * width)}]"]
    lines += [f"x{k}: &x{k} [{', '.join([f'*x{k - 1}'] * width)}]" for k in range(1, levels)]
    return "\n".join(lines) + "\n"


def deep_flow(depth: int, mapping: bool = False) -> str:
    """``depth`` nested flow lists (or mappings ``{a: {a: ...}}``)."""
    return ("{a: " * depth + "1" + "}" * depth) if mapping else ("[" * depth + "]" * depth)


def deep_block(depth: int) -> str:
    """``depth`` nested block mappings, one indentation step each."""
    return "".join(" " * i + "a:\n" for i in range(depth)) + " " * depth + "b: 1\n"


def long_integers(rng: random.Random, count: int) -> list[str]:
    """Integer literals of 21 to 5000 characters: decimal, signed, with underscores, hex."""
    out = ["9" * 400]                      # the case
    for _ in range(count - 1):
        digits = "".join(rng.choice("0123456789") for _ in range(rng.randint(21, 5000)))
        form = rng.choice(["plain", "signed", "underscores", "hex"])
        if form == "signed":
            digits = rng.choice("+-") + "1" + digits
        elif form == "underscores":
            digits = "1_" + "_".join(digits[i:i + 3] for i in range(0, len(digits), 3))
        elif form == "hex":
            digits = "0x1" + "".join(rng.choice("0123456789abcdef") for _ in range(rng.randint(20, 2000)))
        else:
            digits = "1" + digits
        out.append(digits)
    return out


def self_nested(depth: int) -> list:
    """A list of two references to a list of two references ... ``depth`` deep: 2^depth
    leaves, built in ``depth`` steps (an unbounded ``repr``)."""
    node: list = [0.1, 0.2]
    for _ in range(depth):
        node = [node, node]
    return node


def run_limited(cases: list[dict[str, Any]], tmp: Path, timeout_s: float = 120.0) -> list[dict[str, Any]]:
    """Run ``cases`` in one subprocess under a memory and a CPU limit.

    Case kinds (each answered with ``code``, ``stderr``, ``error``, ``crash``, ``seconds``):

    * ``{"kind": "cli", "argv": [...], "files": {name: text}}``: ``fps-qp ARGV`` in-process,
      with the files written into the case's own working directory first;
    * ``{"kind": "rig", "text": ...}``: :func:`fps_qp.rig.config.load_rig_config` of that text;
    * ``{"kind": "value", "target": "config" | "rig" | "spec", "key": ..., "depth": d}``:
      validation of :func:`self_nested` ``(d)`` given as that key's value from Python.
    """
    env = dict(os.environ, PYTHONPATH=str(REPO / "src") + os.pathsep + str(REPO),
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1", FPS_QP_NUMBA="0")
    proc = subprocess.run([sys.executable, "-m", "tests.reliability.hostile_inputs", str(tmp)],
                          input=json.dumps(cases), capture_output=True, text=True, timeout=timeout_s,
                          cwd=REPO, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def _limit_memory() -> None:
    import resource

    with open("/proc/self/status") as fh:
        vm_kb = next(int(line.split()[1]) for line in fh if line.startswith("VmSize:"))
    limit = vm_kb * 1024 + HEADROOM_BYTES
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    resource.setrlimit(resource.RLIMIT_CPU, (90, 90))


def _run_case(case: dict[str, Any], where: Path) -> dict[str, Any]:
    import time

    from fps_qp.config import load_config
    from fps_qp.errors import FpsQpError
    from fps_qp.harness.spec import spec_from_dict
    from fps_qp.rig.config import load_rig_config, rig_config_from_mapping
    from tests.reliability.helpers import CS2, cli

    answer: dict[str, Any] = {"code": None, "stderr": "", "error": None, "crash": None}
    where.mkdir(parents=True)
    start = time.perf_counter()
    try:
        if case["kind"] == "cli":
            for name, text in case.get("files", {}).items():
                (where / name).write_text(text)
            os.chdir(where)
            answer["code"], _, answer["stderr"] = cli(case["argv"])
        elif case["kind"] == "rig":
            (where / "rig.yaml").write_text(case["text"])
            load_rig_config(where / "rig.yaml")
        else:
            value, key, target = self_nested(case["depth"]), case["key"], case["target"]
            if target == "config":
                load_config(CS2, {key: value})
            elif target == "rig":
                rig_config_from_mapping({key: value}, "rig.yaml")
            else:
                spec = {"base": str(CS2), "axes": {"controller.method": ["wln"]}, key: value}
                spec_from_dict(spec, where / "spec.yaml")
    except FpsQpError as err:
        answer["error"] = str(err)
    except BaseException as err:   # noqa: BLE001 - the case's failure is the answer
        answer["crash"] = f"{type(err).__name__}: {str(err)[:300]}"
    answer["seconds"] = time.perf_counter() - start
    return answer


def _main() -> None:
    import fps_qp.cli  # noqa: F401 - imported before the limit: it bounds what a case adds
    import fps_qp.harness.spec  # noqa: F401
    import fps_qp.rig.config  # noqa: F401

    tmp = Path(sys.argv[1])
    cases = json.loads(sys.stdin.read())
    _limit_memory()
    answers = [_run_case(case, tmp / f"case{i}") for i, case in enumerate(cases)]
    os.chdir(REPO)
    print(json.dumps(answers))


if __name__ == "__main__":
    _main()
