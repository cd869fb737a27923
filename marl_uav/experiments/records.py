"""Experiment records: every reported row, what makes it and what scores it.

One ``Record`` per row of the leaderboard (``marl_uav.results.leaderboard``): the train
overrides (seeds apart), the seeds, where its run folders live (``sweep`` and ``subdir``,
under the runs root while they run and under ``docs/results`` once they are data), the
commit it runs at, the evaluations that score it and the rows it needs first.
``python -m marl_uav.results.reproduce`` runs them; this module imports no torch, so
``reproduce --dry-run`` reads the table and the run folders in seconds.

The two evaluations every row is compared on (docs/results.md):

- **paper**: the paper layout's 64 held-out episodes from seed 999: ``evaluation.json`` of
  a run on ``scenario=paper``; for a run trained across layouts, ``paper`` names the JSON
  that ``evaluate checkpoint=RUN scenario.resample_sns=false episodes=64 seed=999`` wrote.
- **unseen**: the 16 unseen layouts of ``marl_uav.experiments.research.generalisation``
  (8 episodes each): the JSON it wrote, ``#KEY`` choosing one method of a JSON that holds
  several.

Paths in ``overrides`` may use ``{runs}`` (the runs root) and ``{seed}``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

Kind = Literal["comparison", "ablation", "onpolicy", "distillation", "planner", "layouts"]

# The leaderboard's table under the results folder (marl_uav.results.leaderboard writes it).
LEADERBOARD = "leaderboard.csv"
# Where each sweep's finished run folders are committed, under the results folder.
SWEEP_DEST = {
    "paper_figs": "standard/runs/paper_figs",
    "ablations": "standard/runs/ablations",
    "ppo": "ppo/runs",
    "layouts": "layouts/runs",
    "onpolicy": "onpolicy/runs",
    "dagger": "dagger/runs",
    # beside dagger/runs, not in it: the DAgger summary reads every run there by method
    "bc_dip": "dagger/bc_dip/runs",
    # a chain's folder per seed (chain.json and a folder per stage)
    "chain": "dagger/chain/runs",
}
# The commits the standard sweeps ran at: their new seeds run there too (a git work tree),
# so that every seed of a row trained on the same code.
STANDARD = "70aa9e47cea6c3d904d1a7c8e7f1fc09ce8f80f5"
PPO_TUNED = "86c3a961a1"
LAYOUTS = "adda3a2"
# The DAgger runs' settings (docs/distillation.md): 48,000 labels, the student as proposal.
DAGGER = (
    "algorithm=dagger",
    "trainer.num_threads=1",
    "trainer.total_frames=48000",
    "trainer.frames_per_batch=4000",
    "trainer.eval_every_frames=4000",
    "trainer.checkpoint_every_frames=4000",
    "algorithm.student_proposal=true",
    "algorithm.bc_updates=3000",
    "algorithm.updates_per_round=1500",
)
STUDENT_EXPORT = "docs/results/policies/dagger_paper.pt"
# Issue 37's chain (docs/distillation.md) and the export of its final student.
CHAIN = "conf/experiment/chain/set_expert_iteration.yaml"
CHAIN_EXPORT = "docs/results/policies/dagger_set_chain.pt"
CHAIN_BEST = "chain_dagger"  # the chain's best stage: its student is the planner rows' proposal


@dataclass(frozen=True)
class Record:
    """One reported row.

    Attributes:
        name: the row (``reproduce NAME``, the leaderboard's ``name``).
        label: its name in tables.
        kind: which comparison it belongs to (the leaderboard groups nothing by it; the
            docs pages pick their rows by it).
        overrides: ``python -m marl_uav.train`` overrides, without the seed.
        seeds: the seeds the row reports.
        sweep: the runs root's folder of its runs and ``SWEEP_DEST``'s key.
        subdir: the run folder's name, with ``{seed}``.
        commit: the commit it runs at (a git work tree of it); ``None``: this checkout.
        paper: the paper-layout score: ``None`` reads the run's ``evaluation.json`` (a run on
            the paper layout); a path (with ``{seed}``) under the results folder is the JSON
            of its paper-layout evaluation; ``""``: not scored there.
        unseen: the unseen-layouts JSON (with ``{seed}``, or ``#KEY``) under the results
            folder, or ``""``.
        depends: rows whose runs it needs (a fine-tune's student).
        chain: a chain row's chain yaml (``marl_uav.experiments.chain``, from the checkout's
            root): the row is the stage named by ``subdir``'s last part, run by the chain app
            with ``--out`` its parent folder and ``overrides`` (and the seed) for every stage.
        unseen_args: more arguments of the unseen-layouts evaluation (the planner's budget
            and proposal for a planner row).
    """

    name: str
    label: str
    kind: Kind
    overrides: tuple[str, ...]
    seeds: tuple[int, ...]
    sweep: str
    subdir: str
    commit: str | None = None
    paper: str | None = None
    unseen: str = ""
    depends: tuple[str, ...] = field(default_factory=tuple)
    chain: str = ""
    unseen_args: tuple[str, ...] = ()

    @property
    def stage(self) -> str:
        """A chain row's stage: its run folder's name."""
        return self.subdir.rsplit("/", 1)[-1]

    def stage_overrides(self, runs: Path, seed: int) -> list[str]:
        """The train overrides of the row's run: a chain row's are its stage's (the chain's
        common ones, ``overrides``, the stage's own, its ``init_actor``), else ``overrides``."""
        own = self.train_overrides(runs, seed)
        if not self.chain:
            return own
        from marl_uav.experiments.chain import load_chain, stage_overrides

        chain = load_chain(Path(__file__).resolve().parents[2] / self.chain)
        (stage,) = [s for s in chain.stages if s.name == self.stage]
        out = self.running(runs, seed).parent
        return stage_overrides(chain, stage, out, [*own, f"seed={seed}"])

    def folder(self, seed: int) -> str:
        """The run folder of ``seed``, relative to the runs root and to ``SWEEP_DEST``."""
        return self.subdir.format(seed=seed)

    def committed(self, results: Path, seed: int) -> Path:
        """Where the run folder of ``seed`` is committed (results as data)."""
        return results / SWEEP_DEST.get(self.sweep, self.sweep) / self.folder(seed)

    def running(self, runs: Path, seed: int) -> Path:
        """Where the run of ``seed`` trains (checkpoints included; never committed)."""
        return runs / self.sweep / self.folder(seed)

    def train_overrides(self, runs: Path, seed: int | None = None) -> list[str]:
        """``overrides`` with the runs root (and the seed, when given) filled in."""
        values = {"runs": str(runs), "seed": "{seed}" if seed is None else seed}
        return [o.format(**values) for o in self.overrides]

    @property
    def evaluated_on_paper(self) -> bool:
        return self.paper != ""


def _standard(name: str, label: str, seeds: int = 3) -> Record:
    return Record(
        name,
        label,
        "comparison",
        ("experiment=paper_figs", "budget=standard", f"algorithm={name}"),
        tuple(range(seeds)),
        "paper_figs",
        f"{name}_seed{{seed}}",
        commit=STANDARD,
        unseen=(
            "generalisation/sac_tla_fixed_seed{seed}.json"
            if name == "sac_tla"
            else f"generalisation/heuristics_paper.json#{name}"
            if name in ("greedy", "static")
            else ""
        ),
    )


def _ablation(variant: str, label: str) -> Record:
    learner = variant not in ("greedy_single_bf", "static_single_bf")
    return Record(
        f"sac_tla_{variant}" if learner else variant,
        label,
        "ablation",
        ("experiment=ablations", "budget=standard", f"+experiment/ablation={variant}"),
        (0, 1, 2),
        "ablations",
        f"{variant}_seed{{seed}}",
        commit=STANDARD,
    )


def _keys(overrides: tuple[str, ...]) -> set[str]:
    return {o.partition("=")[0] for o in overrides}


def _dagger(name: str, label: str, folder: str, *extra: str, paper: str | None = None) -> Record:
    return Record(
        name,
        label,
        "distillation",
        (*(o for o in DAGGER if o.partition("=")[0] not in _keys(extra)), *extra),
        (0, 1, 2),
        "dagger",
        f"{folder}_seed{{seed}}",
        paper=paper,
        unseen=f"generalisation/{name}_resample_seed{{seed}}.json" if paper else "",
    )


def _finetune(algorithm: str, label: str, student: Record) -> Record:
    return Record(
        algorithm,
        label,
        "distillation",
        (
            f"algorithm={algorithm}",
            "budget=standard",
            "scenario=paper",
            "algorithm.init_actor={runs}/" + f"{student.sweep}/{student.subdir}",
        ),
        (0, 1, 2),
        "dagger",
        f"{algorithm}_paper_seed{{seed}}",
        depends=(student.name,),
    )


def _onpolicy(name: str, label: str, *overrides: str, **scored: str) -> Record:
    return Record(
        name, label, "onpolicy", overrides, (0, 1, 2), "onpolicy", f"{name}_seed{{seed}}", **scored
    )


def _layouts(variant: str, label: str) -> Record:
    return Record(
        f"sac_tla{'_set' if variant == 'set' else ''}_layouts",
        label,
        "layouts",
        (
            "experiment=layouts",
            "budget=standard",
            f"+experiment/layouts={variant}",
            "trainer.checkpoint_every_frames=5000",
        ),
        (0, 1, 2),
        "layouts",
        f"{variant}_seed{{seed}}",
        commit=LAYOUTS,
        paper="",
        unseen=f"generalisation/{variant}_resample_seed{{seed}}.json",
    )


def _planner(budget: str, proposal: str = "none") -> Record:
    """The privileged planner at ``budget`` (samples x horizon x iterations) on the paper
    layout, with no proposal, the flat student's export (``student``) or the chain's student
    (``chain_student``: the export of the chain's best stage, scored on the unseen layouts too)."""
    samples, _, iterations = budget.split("x")
    default = budget == "256x30x3"
    chain = proposal == "chain_student"
    source = {"none": "null", "student": STUDENT_EXPORT, "chain_student": CHAIN_EXPORT}[proposal]
    unseen = "generalisation/heuristics_paper.json#mppi" if default and proposal == "none" else ""
    if chain:
        unseen = f"generalisation/mppi_{budget}_chain_student.json#mppi"
    return Record(
        "mppi" + ("" if default else f"_{budget}") + ("" if proposal == "none" else f"_{proposal}"),
        f"MPPI {budget}"
        + ("" if proposal == "none" else f" + {proposal.replace('_', ' ')} proposal"),
        "planner",
        (
            "algorithm=mppi",
            f"algorithm.samples={samples}",
            f"algorithm.iterations={iterations}",
            f"algorithm.proposal={source}",
            "scenario=paper",
            "budget=standard",
        ),
        (0,),
        "dagger",
        f"mppi_{budget}_{proposal}_seed{{seed}}",
        unseen=unseen,
        unseen_args=(
            ("--mppi-samples", samples, "--mppi-iterations", iterations, "--mppi-proposal", source)
            if chain
            else ()
        ),
        depends=(CHAIN_BEST,) if chain else (),
    )


def _chain_stage(stage: str, label: str, *after: str) -> Record:
    """Issue 37's expert iteration: one row per stage of ``CHAIN``, scored as the set student
    (the paper layout's 64 held-out episodes and the unseen layouts)."""
    return Record(
        f"chain_{stage}",
        label,
        "distillation",
        (),
        (0, 1, 2),
        "chain",
        f"set_seed{{seed}}/{stage}",
        paper=f"dagger/paper_layout/chain_{stage}_seed{{seed}}.json",
        unseen=f"generalisation/chain_{stage}_resample_seed{{seed}}.json",
        depends=after,
        chain=CHAIN,
    )


def _chain_finetune(variant: str, label: str, *overrides: str) -> Record:
    """A fine-tune of the chain's DAgger student beside the chain's own (its stage's settings
    but for ``overrides``), seed 0, scored on the paper layout."""
    return Record(
        f"chain_finetune_{variant}",
        f"Chain 2 (set), {label}",
        "distillation",
        (
            "scenario=paper_resample",
            "model.obs_encoder=set",
            "trainer.num_threads=1",
            "algorithm=sac_critic_ln_finetune",
            "budget=standard",
            "algorithm.teacher_proposal=true",
            "algorithm.init_actor={runs}/chain/set_seed{seed}/dagger",
            *overrides,
        ),
        (0,),
        "dagger",
        f"chain_finetune_{variant}_seed{{seed}}",
        paper=f"dagger/paper_layout/chain_finetune_{variant}_seed{{seed}}.json",
        depends=("chain_dagger",),
    )


_FLAT = _dagger("dagger", "DAgger student", "paper_flat", "scenario=paper")
_TLA = _dagger("dagger_tla", "DAgger student (tla)", "paper_tla", "model=tla", "scenario=paper")
_SET = _dagger(
    "dagger_set",
    "DAgger student (set, across layouts)",
    "resample_set",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    paper="dagger/paper_layout/resample_set_seed{seed}.json",
)
# Issue 37's regret weighting (docs/distillation.md "Regret weighting"): dagger_set with each
# label's loss weighted half by the planner's predicted gain over the student's proposal.
_REGRET = _dagger(
    "dagger_set_regret",
    "DAgger (set, regret-weighted)",
    "regret_set",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    "algorithm.regret_weight=0.5",
    paper="dagger/paper_layout/regret_set_seed{seed}.json",
)
# The chain's teacher schedule: the cheap teacher for 12 rounds, then the default's.
_STRONG_TEACHER = (
    "algorithm.teacher_rounds=[0,12]",
    "algorithm.teacher_samples=[64,256]",
    "algorithm.teacher_iterations=[1,3]",
)
# The same weighting where the teacher has more to teach: the chain's DAgger schedule (12 rounds
# with the cheap 64x30x1 teacher, then the planner's default 256x30x3) for a fixed 64,000
# labels, the most the chain's stage 1 takes.
_REGRET_STRONG = _dagger(
    "dagger_set_regret_strong",
    "DAgger (set, regret-weighted, default teacher from round 12)",
    "regret_strong_set",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    "trainer.total_frames=64000",
    *_STRONG_TEACHER,
    "algorithm.regret_weight=0.5",
    paper="dagger/paper_layout/regret_strong_set_seed{seed}.json",
)
# Issue 37: more labels of the strong teacher. The chain's DAgger schedule, unweighted, for
# 128,000 labels: 80,000 of them from the default teacher (the chain's stage 1 has at most
# 16,000). Its student fits its labels, its closed loop stays below its teacher's
# (docs/distillation.md, "The student against its own teacher"): does it generalise with more?
_STRONG_128K = _dagger(
    "dagger_set_strong_128k",
    "DAgger (set, default teacher from round 12, 128k)",
    "strong_128k_set",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    "trainer.total_frames=128000",
    *_STRONG_TEACHER,
    paper="dagger/paper_layout/strong_128k_set_seed{seed}.json",
)
# Issue 37: the labels twice, for free: the chain's DAgger schedule (64,000 labels, as
# dagger_set_regret_strong) with each minibatch half mirrored in x = y, a symmetry of the
# model (marl_uav.core.symmetry). Its student errs most on states it never saw.
_MIRROR_STRONG = _dagger(
    "dagger_set_mirror_strong",
    "DAgger (set, mirrored labels)",
    "mirror_strong_set",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    "trainer.total_frames=64000",
    *_STRONG_TEACHER,
    "algorithm.mirror_labels=true",
    paper="dagger/paper_layout/mirror_strong_set_seed{seed}.json",
)
_SIZE_CHOICES = ("scenario.n_uav_choices=[2,3,4,6]", "scenario.n_sn_choices=[30,60,100]")
# Issue 38: the set student trained across fleet and field sizes (one size per batch of
# labels, the field by scenario.area_rule=density), scored at the paper's size as the others.
_SIZES = _dagger(
    "dagger_set_sizes",
    "DAgger student (set, across sizes)",
    "sizes_set",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    *_SIZE_CHOICES,
    paper="dagger/paper_layout/sizes_set_seed{seed}.json",
)
# The same with 3 rounds a size (36 rounds, 144,000 labels) and the balanced size draw
# (training.sizes.size_index): the 48,000-label runs drew each size once on average and left
# some of the 12 out; their curves still fell.
_SIZES_144K = _dagger(
    "dagger_set_sizes_144k",
    "DAgger (set, across sizes, 144k)",
    "sizes_set_144k",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    *_SIZE_CHOICES,
    "trainer.total_frames=144000",
    paper="dagger/paper_layout/sizes_set_144k_seed{seed}.json",
)
# The same with twice the element embedding (model.set_embed_dim 32 -> 64): the lever for the
# fit one network makes of twelve sizes (docs/sizing.md).
_SIZES_144K_WIDE = _dagger(
    "dagger_set_sizes_144k_wide",
    "DAgger (set, across sizes, 144k, embedding 64)",
    "sizes_set_144k_wide",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    "model.set_embed_dim=64",
    *_SIZE_CHOICES,
    "trainer.total_frames=144000",
    paper="dagger/paper_layout/sizes_set_144k_wide_seed{seed}.json",
)
# The 144k row with mirrored labels, for its students' error on unseen states (sizing.md).
_SIZES_144K_MIRROR = _dagger(
    "dagger_set_sizes_144k_mirror",
    "DAgger (set, across sizes, 144k, mirrored)",
    "sizes_set_144k_mirror",
    "scenario=paper_resample",
    "model.obs_encoder=set",
    *_SIZE_CHOICES,
    "trainer.total_frames=144000",
    "algorithm.mirror_labels=true",
    paper="dagger/paper_layout/sizes_set_144k_mirror_seed{seed}.json",
)

RECORDS: tuple[Record, ...] = (
    # The paper's comparison (docs/results.md): 200,000 frames, the standard sweep's commit.
    _standard("sac_tla", "SAC-TLA", seeds=5),
    _standard("sac_critic_ln", "SAC + critic LN", seeds=5),
    _standard("sac", "SAC"),
    _standard("td3", "TD3"),
    _standard("tqc", "TQC"),
    Record(
        "ppo",
        "PPO (tuned)",
        "comparison",
        ("experiment=paper_figs", "budget=standard", "algorithm=ppo"),
        (0, 1, 2),
        "ppo",
        "ppo_seed{seed}",
        commit=PPO_TUNED,
    ),
    _standard("greedy", "greedy"),
    _standard("static", "static"),
    _standard("random", "random"),
    # SAC-TLA's ablations and single-UAV transmission.
    _ablation("no_window", "SAC-TLA w/o window"),
    _ablation("no_layer_norm", "SAC-TLA w/o layer norm"),
    _ablation("no_attention", "SAC-TLA w/o attention"),
    _ablation("single_bf", "SAC-TLA, single-UAV BF"),
    _ablation("greedy_single_bf", "greedy, single-UAV BF"),
    _ablation("static_single_bf", "static, single-UAV BF"),
    # On-policy at scale (docs/onpolicy.md): 10M frames, 1,024 envs.
    _onpolicy("mappo", "MAPPO", "algorithm=mappo", "budget=onpolicy_10m", "trainer.num_threads=1"),
    _onpolicy("ippo", "IPPO", "algorithm=ippo", "budget=onpolicy_10m", "trainer.num_threads=1"),
    _onpolicy(
        "mappo_set",
        "MAPPO (set, across layouts)",
        "algorithm=mappo",
        "model.obs_encoder=set",
        "scenario=paper_resample",
        "budget=onpolicy_10m",
        paper="onpolicy/paper_layout/mappo_set_seed{seed}.json",
        unseen="generalisation/mappo_set_resample_seed{seed}.json",
    ),
    # Distillation from the planner (docs/distillation.md).
    _FLAT,
    _TLA,
    _SET,
    _REGRET,
    _REGRET_STRONG,
    _STRONG_128K,
    _MIRROR_STRONG,
    _SIZES,
    _SIZES_144K,
    _SIZES_144K_WIDE,
    _SIZES_144K_MIRROR,
    _finetune("sac_tla_finetune", "SAC-TLA from the tla student", _TLA),
    _finetune("sac_critic_ln_finetune", "SAC + critic LN from the flat student", _FLAT),
    # Issue 37's fading behaviour-cloning term, against none: 40,000 frames from the flat
    # student's export, evaluated every 4,000 (the forgetting dip is in the first 10-60k).
    *(
        Record(
            f"sac_critic_ln_finetune_40k{'_bc' if bc else ''}",
            f"SAC + critic LN from the flat student, 40k{', BC 1 -> 0 over 30k' if bc else ''}",
            "distillation",
            (
                "algorithm=sac_critic_ln_finetune",
                "budget=standard",
                "scenario=paper",
                "algorithm.init_actor=dagger_paper",
                "trainer.total_frames=40000",
                "trainer.eval_every_frames=4000",
                *(("algorithm.bc_coef=1.0", "algorithm.bc_frames=30000") if bc else ()),
            ),
            (0,),
            "bc_dip",
            f"sac_critic_ln_finetune_40k{'_bc' if bc else ''}_paper_seed{{seed}}",
        )
        for bc in (False, True)
    ),
    # The privileged planner, with and without the flat student's export as its proposal.
    _planner("256x30x3"),
    _planner("256x30x3", "student"),
    _planner("64x30x1"),
    _planner("64x30x1", "student"),
    _planner("16x30x1"),
    _planner("16x30x1", "student"),
    # Issue 37: expert iteration with the set student across layouts, a row per stage, and
    # the planner with its final student as the proposal at its default and a quarter budget.
    _chain_stage("dagger", "Chain 1: DAgger until flat (set)"),
    _chain_stage("finetune", "Chain 2: SAC + critic LN fine-tune (set)", "chain_dagger"),
    _chain_stage("dagger2", "Chain 3: DAgger round 2 (set)", "chain_finetune"),
    # The chain's fine-tune from its DAgger student without the behaviour-cloning term (issue
    # 37's "with the coefficient and without it", over the 60,000 frames it fades in), and
    # with the term kept on (the chain's fades to 0 at 60,000 frames, and its policy falls
    # once it has: docs/distillation.md).
    _chain_finetune("nobc", "no BC, 60k", "trainer.total_frames=60000"),
    _chain_finetune(
        "bc_constant",
        "BC kept at 1, 100k",
        "trainer.total_frames=100000",
        "algorithm.bc_coef=1.0",
        "algorithm.bc_schedule=constant",
    ),
    _planner("256x30x3", "chain_student"),
    _planner("64x30x3", "chain_student"),
    # The same quarter of the rollouts spent wide instead of deep: one iteration of 192.
    _planner("192x30x1", "chain_student"),
    # Policies for any field (docs/generalisation.md): SAC-TLA across layouts.
    _layouts("flat", "SAC-TLA (flat, across layouts)"),
    _layouts("set", "SAC-TLA (set, across layouts)"),
)


# The small policy-only exports of docs/results/policies: name -> (row, seed) they come from.
# The runner writes a missing one once that seed's run has finished (with its checkpoint).
EXPORTS: dict[str, tuple[str, int]] = {
    "sac_tla_paper": ("sac_tla", 0),
    "sac_tla_paper_seed2": ("sac_tla", 2),
    "sac_critic_ln_paper": ("sac_critic_ln", 0),
    "sac_paper": ("sac", 0),
    "ppo_paper": ("ppo", 0),
    "mappo_paper": ("mappo", 0),
    "dagger_paper": ("dagger", 0),
    "dagger_set_layouts": ("dagger_set", 0),
    "dagger_set_sizes": ("dagger_set_sizes", 0),
    # every seed of the size-trained student, for the sizing study's rows (docs/sizing.md)
    "dagger_set_sizes_seed1": ("dagger_set_sizes", 1),
    "dagger_set_sizes_seed2": ("dagger_set_sizes", 2),
    # the size-trained students with 3 rounds a size and the balanced draw
    "dagger_set_sizes_144k": ("dagger_set_sizes_144k", 0),
    "dagger_set_sizes_144k_seed1": ("dagger_set_sizes_144k", 1),
    "dagger_set_sizes_144k_seed2": ("dagger_set_sizes_144k", 2),
    "dagger_set_sizes_144k_wide": ("dagger_set_sizes_144k_wide", 0),
    "dagger_set_sizes_144k_wide_seed1": ("dagger_set_sizes_144k_wide", 1),
    "dagger_set_sizes_144k_wide_seed2": ("dagger_set_sizes_144k_wide", 2),
    "sac_tla_set_layouts": ("sac_tla_set_layouts", 0),
    # issue 37's CHAIN_EXPORT, the planner rows' proposal: the chain's best stage (its first
    # DAgger round on every seed, docs/distillation.md) from its best seed by return
    "dagger_set_chain": (CHAIN_BEST, 2),
}


def read_json(path: Path) -> dict[str, Any]:
    """A JSON file of a run folder or the results, ``{}`` when it is not there."""
    return json.loads(path.read_text()) if path.exists() else {}


def run_commit(run_dir: Path) -> str:
    """The commit(s) a run folder's code came from (``git.json``): short hashes, ``+``-joined
    when resumed on another one, ``-dirty`` for a tree with changes; ``?`` unknown."""
    git = read_json(run_dir / "git.json")
    names = []
    for entry in [git, *git.get("resumes", [])]:
        name = (entry.get("commit") or "?")[:10] + ("-dirty" if entry.get("dirty") else "")
        if name not in names:
            names.append(name)
    return "+".join(names) if git else "?"
