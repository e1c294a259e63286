"""What a new user waits for: ``graspgen generate`` from the shell, with the shipped model.

Each command runs as a fresh process (``python -m graspgen.cli.main ...``, what the ``graspgen``
script runs), timed by wall clock from start to exit, ``--repeats`` times; the table gives the
best and the median. Side by side, the floor every command pays: a process that only imports
torch. Commands:

- ``generate (defaults: K=4)``: ``generate --object examples/objects/mug.ply --out DIR``, no other
  argument (motion.npz, motion.png, grasps.png);
- ``generate K=1``: the same with ``--num-samples 1``;
- ``generate K=16``: the same with ``--num-samples 16``;
- ``bad argument``: ``generate --object nope.obj`` (a mesh that does not exist: reported, exit 2);
- ``import torch``: ``python -c "import torch"`` (the baseline).

It also checks, in one more process, that generating imports neither Lightning nor the
training stages.

Run: ``.venv/bin/python benchmarks/bench_startup.py [--repeats 5]`` on an idle machine.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MESH = REPO / "examples" / "objects" / "mug.ply"


def timed(cmd: list[str], expect: int) -> float:
    start = time.perf_counter()
    result = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
    seconds = time.perf_counter() - start
    if result.returncode != expect:
        raise SystemExit(f"{' '.join(cmd)} exited {result.returncode}, expected {expect}:\n{result.stderr[-2000:]}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    py = sys.executable
    with tempfile.TemporaryDirectory() as tmp:
        gen = [py, "-m", "graspgen.cli.main", "generate", "--object", str(MESH), "--out", f"{tmp}/gen"]
        commands = {
            "generate (defaults: K=4)": (gen, 0),
            "generate K=1": (gen + ["--num-samples", "1"], 0),
            "generate K=16": (gen + ["--num-samples", "16"], 0),
            "bad argument": (
                [py, "-m", "graspgen.cli.main", "generate", "--object", f"{tmp}/nope.obj", "--out", f"{tmp}/bad"],
                2,
            ),  # fmt: skip
            "import torch": ([py, "-c", "import torch"], 0),
        }
        times = {name: [] for name in commands}
        for _ in range(args.repeats):  # interleaved, so a busy moment hits every command alike
            for name, (cmd, expect) in commands.items():
                times[name].append(timed(cmd, expect))
        check = (
            "import sys; from graspgen.cli.main import main; "
            f"rc = main(['generate', '--object', {str(MESH)!r}, '--num-samples', '1', '--out', {tmp + '/chk'!r}]); "
            "print(rc, 'lightning' in sys.modules, 'graspgen.stages' in sys.modules)"
        )
        imported = subprocess.run([py, "-c", check], capture_output=True, text=True, cwd=REPO).stdout.split()[-3:]
    floor = statistics.median(times["import torch"])
    print(f"{args.repeats} runs each, wall seconds from process start to exit")
    print("| command | best (s) | median (s) | median / import torch |")
    print("|---|---|---|---|")
    for name, values in times.items():
        med = statistics.median(values)
        print(f"| {name} | {min(values):.2f} | {med:.2f} | {med / floor:.2f}x |")
    print(f"generate exit code, lightning imported, graspgen.stages imported: {' '.join(imported)}")


if __name__ == "__main__":
    main()
