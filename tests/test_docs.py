"""The commands in README.md's and docs/*.md's ```bash blocks run, as a new user would type them.

Every command is either run here — in-process through :func:`graspgen.cli.main.main`, on the tiny
synthetic build (the ``synthetic_cache_dir`` fixture, copied to ``cache/synthetic`` in the working
directory, where the example configs look), with tiny steps and a tiny pipeline bundle in place of
``demo_train_out/checkpoints`` — or listed in ``SKIPPED`` with the reason it cannot run here. A command
that is neither fails :func:`test_every_documented_command_is_run_or_skipped`, so a new command in
the docs cannot go unchecked.
"""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]

# (regular expression on the command line as written, reason it is not run here)
SKIPPED: list[tuple[str, str]] = [
    (r"^make demo$", "the whole demo (~2 min); tests/demo runs `graspgen demo` on two scenes"),
    (r"^make test$", "runs this test suite"),
    (r"^make ablation$", "the whole pretraining ablation (≤ 60 min); tests/ablation runs it at --size tiny"),
    (
        r"^graspgen ablate( |$)",
        "the pretraining ablation (minutes to an hour); tests/ablation runs `graspgen ablate --size tiny` end to end",
    ),
    (r"^pip install ", "installs packages (network)"),
    (r"^graspgen demo ", "the whole demo (~2 min); tests/demo runs it on two scenes"),
    (r"^graspgen demo-train ", "the whole training demo (~10 min); tests/demo runs it on a tiny budget"),
    (
        r"^graspgen train-default( |$)",
        "trains the shipped model (≤ 2 h); tests/models runs `train_default` with the tiny recipe",
    ),
    (
        r"^graspgen preprocess (amass|grab) ",
        "needs the licensed AMASS / GRAB and SMPL-X files; "
        "tests/data runs the preprocessors on files written in their formats",
    ),
    (
        r"^graspgen fit-body .*--smplx-dir",
        "needs the licensed SMPL-X model files; tests/fitting fits a test model in their layout",
    ),
    (
        r"^graspgen evaluate .*--data cache/grab ",
        "needs a GRAB cache (licensed); README's evaluate runs the same tool on the synthetic cache",
    ),
    (r"^graspgen fit --config examples/configs/\S+_amass\.yaml", "needs an AMASS cache (licensed) and 4 GPUs"),
    (
        r"^(\.venv/bin/)?python benchmarks/bench_configs\.py",
        "times every synthetic config (≈ 20 min on a 2-core CPU); "
        "tests/stages/test_config_costs.py checks the configs' cost lines",
    ),
    (
        r"^graspgen view (?!.*--html)",
        "serves until Ctrl-C; tests/viz/test_viewer.py starts and stops the server, tests/viz/test_viewer_browser.py "
        "opens it in Chromium",
    ),
    (
        r"^torchrun ",
        "launches 2 processes; tests/cli/test_main.py::test_single_command_ddp_launches_both_ranks runs DDP",
    ),
]

# command prefixes (first words) that can run on the built-in data
RUNNABLE = ("graspgen --help", "graspgen synth", "graspgen fit", "graspgen test", "graspgen predict",
            "graspgen evaluate", "graspgen generate", "graspgen render", "graspgen fit-body",
            "graspgen config", "graspgen export", "graspgen view")  # fmt: skip

TINY_TRAINER = [
    "--trainer.max_steps", "1", "--trainer.limit_val_batches", "1", "--trainer.limit_test_batches", "1",
    "--trainer.limit_predict_batches", "1", "--trainer.num_sanity_val_steps", "0", "--trainer.accelerator", "cpu",
    "--trainer.devices", "1", "--trainer.enable_progress_bar", "false", "--trainer.enable_model_summary", "false",
    "--data.init_args.batch_size", "2", "--data.init_args.num_workers", "0",
]  # fmt: skip


def bash_commands(path: Path) -> list[str]:
    """The commands of a Markdown file's ```bash blocks: continuation lines joined, comments and
    blank lines dropped."""
    return bash_commands_of(path.read_text())


def bash_commands_of(markdown: str) -> list[str]:
    """:func:`bash_commands` of a Markdown string."""
    out = []
    for block in re.findall(r"^```bash\n(.*?)^```", markdown, re.S | re.M):
        for line in block.replace("\\\n", " ").splitlines():
            words = shlex.split(line, comments=True)
            if words:
                out.append(" ".join(words))
    return out


def _skip_reason(command: str) -> str | None:
    return next((reason for pattern, reason in SKIPPED if re.search(pattern, command)), None)


def _runnable(command: str) -> bool:
    return any(command == p or command.startswith(p + " ") for p in RUNNABLE)


def test_every_documented_command_is_run_or_skipped():
    commands = [(p.name, c) for p in DOCS for c in bash_commands(p)]
    assert len(commands) > 30 and any(c.startswith("graspgen generate") for _, c in commands)
    unchecked = [f"{name}: {c}" for name, c in commands if _skip_reason(c) is None and not _runnable(c)]
    assert not unchecked, "commands neither run by tests/test_docs.py nor in its SKIPPED list:\n" + "\n".join(unchecked)
    stale = [pattern for pattern, _ in SKIPPED if not any(re.search(pattern, c) for _, c in commands)]
    assert not stale, f"SKIPPED entries that match no documented command: {stale}"
    assert [c for _, c in commands if c.startswith("graspgen synth")]  # the parser finds the ones we run


def test_the_parser_joins_lines_and_drops_comments(tmp_path):
    md = tmp_path / "x.md"
    md.write_text(
        "text\n```bash\n# a comment\ngraspgen fit --config a.yaml \\\n    --x 1   # trailing\n\n```\n"
        "```\nnot bash\n```\n"
    )
    assert bash_commands(md) == ["graspgen fit --config a.yaml --x 1"]


# --------------------------------------------------------------------------------------------
# running them


@pytest.fixture
def bundle(tiny_bundle) -> Path:
    return tiny_bundle


@pytest.fixture
def workdir(synthetic_cache_dir, bundle, tmp_path, monkeypatch) -> Path:
    """A user's working directory: the repository's example configs, the tiny build at
    ``cache/synthetic``, a mug mesh, a start pose and a marker file."""
    import trimesh

    from graspgen.data.cache import MotionCache

    work = tmp_path / "work"
    shutil.copytree(synthetic_cache_dir, work / "cache" / "synthetic")
    (work / "examples").symlink_to(REPO / "examples")  # the configs and the example meshes
    mug = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=16)
    mug.apply_translation([0.0, 0.0, 0.85])  # a mesh in world coordinates: standing on a 0.8 m table
    mug.export(work / "mug.ply")
    clips = MotionCache.open(work / "cache" / "synthetic" / "grasp_motion")
    np.save(work / "start.npy", np.asarray(clips.joints[0], np.float32))  # (22, 3)
    np.save(work / "markers.npy", np.asarray(clips.markers[:8], np.float32))  # (T, 143, 3)
    monkeypatch.chdir(work)
    return work


def _rewrite(command: str, bundle: Path, n: int) -> list[str]:
    """The documented command with tiny sizes, temp outputs and the test's stand-ins."""
    stand_in = {"demo_train_out/checkpoints": str(bundle), "P": str(bundle / "grasp_pose.ckpt"),
                "I": str(bundle / "infilling.ckpt"), "L": str(bundle / "liftup.ckpt"),
                "L.ckpt": str(bundle / "liftup.ckpt"), "/path/to/cache_root": "cache/synthetic"}  # fmt: skip
    # what the demo writes: its bundle (the tiny one) and its synthetic data (the tiny build)
    prefixes = {"demo_train_out/checkpoints/": f"{bundle}/", "demo_train_out/data/": "cache/synthetic/"}

    def swap(word: str) -> str:
        for prefix, there in prefixes.items():
            if word.startswith(prefix):
                return there + word[len(prefix) :]
        return stand_in.get(word, word)

    words = [swap(w) for w in shlex.split(command)[1:]]
    words = [w.strip("[]") for w in words]  # optional arguments, written [--opt value]
    if words[0] == "synth":  # a fresh tiny build, not the (already finished) cache/synthetic
        words = [{"small": "tiny", "medium": "tiny"}.get(w, w) for w in words]
        words[words.index("--out") + 1] = f"synth_out/{n}"
        return [*words, "--no-progress"]
    if words[0] in ("fit", "test", "predict"):
        return [*words, *TINY_TRAINER]
    if words[0] == "evaluate":
        return [*words, "--limit", "1", "--num-samples", "2", "--no-progress"]
    if words[0] == "generate":
        return [*words, "--num-samples", "2", "--oversample", "1"]
    if words[0] == "fit-body":
        return [*words, "--quiet"]
    return words


def _run_file(name: str, bundle: Path, workdir: Path) -> list[str]:
    from graspgen.cli.main import main

    ran = []
    for n, command in enumerate(bash_commands(REPO / name)):
        if _skip_reason(command) is not None:
            continue
        args = _rewrite(command, bundle, n)
        code = main(args)
        assert code == 0, f"{name}: `{command}` (run as graspgen {' '.join(args)}) exited with {code}"
        ran.append(command)
    return ran


def test_pipeline_doc_commands_run(bundle, workdir):
    ran = _run_file("docs/pipeline.md", bundle, workdir)
    assert len(ran) == 4
    # the second generate uses the regressor `graspgen synth` saved in cache/synthetic/motion
    assert any("--regressor cache/synthetic/motion" in c for c in ran)
    assert (workdir / "gen" / "motion.npz").is_file() and (workdir / "gen" / "sample1.mp4").is_file()


def test_stages_and_bodies_doc_commands_run(bundle, workdir):
    ran = _run_file("docs/stages.md", bundle, workdir)
    assert len(ran) == 6  # incl. a CPU-sized twin's pretraining then its fine-tuning
    assert (workdir / "runs" / "pretrain_liftup_synthetic_cpu" / "checkpoints" / "last.ckpt").is_file()
    assert (workdir / "runs" / "stage_infilling_synthetic" / "lightning_logs").is_dir()  # logs under default_root_dir
    assert not (workdir / "lightning_logs").exists()
    assert len(_run_file("docs/bodies.md", bundle, workdir)) == 1
    assert len(_run_file("docs/pretraining.md", bundle, workdir)) == 6
    assert (
        workdir / "runs" / "pretrain_liftup_synthetic" / "checkpoints" / "last.ckpt"
    ).is_file()  # what its `test` read


@pytest.mark.slow  # ~35 s (README: a synthetic build, generate, render, fit-body, evaluate) and ~11 s
@pytest.mark.parametrize("name", ["README.md", "docs/synthetic.md"])
def test_more_doc_commands_run(name, bundle, workdir):
    ran = _run_file(name, bundle, workdir)
    assert ran
    if name == "README.md":
        assert (workdir / "synth_out").is_dir() and (workdir / "eval" / "results.json").is_file()


# --------------------------------------------------------------------------------------------
# the files the README's command-line quick start reads

# options whose value is a file or folder the command reads
INPUT_OPTIONS = ("--object", "--start-pose", "--checkpoints", "--pose-ckpt", "--infill-ckpt", "--liftup-ckpt",
                 "--regressor", "--data", "--config", "--ckpt_path", "--src", "--smplx-dir")  # fmt: skip
# what a user brings: the licensed downloads (README "Licensed assets")
USER_SUPPLIED = {"AMASS/", "GRAB/", "models/"}
# what `graspgen demo-train --out demo_train_out` writes (tests/demo/test_demo_train.py checks the
# checkpoints; demo_train_out/data is a `graspgen synth` build, whose objects
# test_quick_start_reads_only_files_it_has checks)
DEMO_WRITES = {"checkpoints", "checkpoints/grasp_pose.ckpt", "checkpoints/infilling.ckpt", "checkpoints/liftup.ckpt"}


def _section(text: str, title: str) -> str:
    start = text.index(f"## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end >= 0 else None]


def _inputs_and_outputs(command: str) -> tuple[list[str], list[str]]:
    """The paths a documented command reads and the folders it writes."""
    words = shlex.split(command)
    inputs, outputs = [], []
    for i, w in enumerate(words[:-1]):
        if w in INPUT_OPTIONS:
            inputs.append(words[i + 1])
        if w == "--out":
            outputs.append(words[i + 1].rstrip("/"))
    if words[:2] in (["graspgen", "render"], ["graspgen", "fit-body"]):
        inputs.append(words[2])  # the motion file
    if words[:2] == ["graspgen", "fit"]:  # a training run writes under its config's default_root_dir
        import yaml

        for config in (words[i + 1] for i, w in enumerate(words[:-1]) if w == "--config"):
            root = (yaml.safe_load((REPO / config).read_text()).get("trainer") or {}).get("default_root_dir")
            if root:
                outputs.append(root.rstrip("/"))
    return inputs, outputs


def test_quick_start_reads_only_files_it_has():
    """Each file or folder a command of the README's command-line quick start reads is in the
    repository, written by an earlier command of the block (`--out`, a training run's folder, the
    demo's bundle and data) or a licensed download the user brings."""
    from graspgen.synthetic.builder import build_objects

    commands = bash_commands_of(_section((REPO / "README.md").read_text(encoding="utf-8"), "Command-line quick start"))
    assert any(c.startswith("graspgen generate ") for c in commands)
    demo_objects = {f"data/objects/{o.name}.ply" for o in build_objects(0, 1)}  # every size has instance 00
    written: list[str] = []
    unknown = []
    for command in commands:
        inputs, outputs = _inputs_and_outputs(command)
        for path in inputs:
            parent = next((w for w in written if path == w or path.startswith(w + "/")), None)
            if parent == "demo_train_out":  # only what the demo writes (not what a local folder holds)
                known = path[len("demo_train_out/") :] in DEMO_WRITES | demo_objects
            else:
                known = parent is not None or path in USER_SUPPLIED or (REPO / path).exists()
            if not known:
                unknown.append(f"{command}: {path}")
        written += outputs
    assert not unknown, "README quick-start commands read files that nothing before them creates:\n" + "\n".join(
        unknown
    )


def test_the_readme_starts_with_the_shipped_model_and_its_commands_run(workdir):
    """The README's first block installs and generates with the shipped model, without
    --checkpoints; its generate command runs here (the default model, K = 2)."""
    from graspgen.cli.main import main

    readme = (REPO / "README.md").read_text(encoding="utf-8")
    first = bash_commands_of(readme[readme.index("```bash") :].split("\n```\n", 1)[0] + "\n```\n")
    assert first[:2] == ["pip install torch", "pip install ."] and len(first) == 3
    generate = first[2]
    assert generate.startswith("graspgen generate --object ") and "--checkpoints" not in generate
    args = shlex.split(generate)[1:] + ["--num-samples", "2"]
    assert main(args) == 0
    out = workdir / args[args.index("--out") + 1]
    for name in ("motion.npz", "motion.png", "grasps.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name


# numbers of a README paragraph that are not its report's (the paper's GRAB figure; the run's sizes)
NOT_FROM_THE_REPORT = {"default-model-numbers": {"0.124"}, "ablation-numbers": {"10", "100", "3"}}
REPORTS = {
    "default-model-numbers": "docs/default-model-eval/results.md",
    "ablation-numbers": "docs/ablation/results.md",
}


@pytest.mark.parametrize("region", sorted(REPORTS))
def test_the_readme_quotes_the_committed_reports(region):
    """Every number in the README's default-model and ablation paragraphs is a number of the committed report
    it cites (to the README's precision), so the figures cannot drift from the run they come from."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    start, end = readme.index(f"<!-- {region}"), readme.index(f"<!-- /{region} -->")
    paragraph = re.sub(r"\(\S*\.(?:md|png)\S*\)|<!--.*?-->", "", readme[start:end])  # links, the markers
    quoted = set(re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?![\w.])", paragraph)) - NOT_FROM_THE_REPORT[region]
    report = (REPO / REPORTS[region]).read_text(encoding="utf-8")
    values = [float(v) for v in re.findall(r"(?<![\w.])-?\d+(?:\.\d+)?", report)]
    assert len(quoted) > 8
    missing = []
    for number in sorted(quoted):
        places = len(number.split(".")[1]) if "." in number else 0
        if not any(abs(round(abs(v), places) - float(number)) < 1e-9 for v in values):  # "3.86 cm better" of −3.86
            missing.append(number)
    assert not missing, f"README {region} not in {REPORTS[region]}: {missing}"
