"""Experiment profiles: the one place where sizes live.

- ``smoke``: the whole pipeline at toy size, minutes on a CPU (CI).
- ``default``: the paper's protocol sized to a 2-core CPU (the committed results).
- ``paper``: the paper's model sizes (Diffusion Policy with about 67M parameters), for a GPU.

Each stage's config class lives beside the code it configures (its defaults are the ``default``
profile); a :class:`Profile` bundles one of each. Notebooks select a profile by name and never
restate a size.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from socialnav_lib.core.seeding import VALIDATION_SEED_BASE, seed_range
from socialnav_lib.demos.dataset import DemoConfig
from socialnav_lib.experiments.choice_study import ChoiceStudyConfig
from socialnav_lib.experiments.crowd_scaling import CrowdScalingConfig
from socialnav_lib.experiments.evaluation import EvalConfig
from socialnav_lib.experiments.real_world_setup import RealWorldConfig, smoke_real_world
from socialnav_lib.methods.bc.model import BCConfig
from socialnav_lib.methods.cnmp.model import CNMPConfig
from socialnav_lib.methods.diffusion.model import DiffusionConfig
from socialnav_lib.methods.gfae.model import GFAEConfig
from socialnav_lib.methods.kernel.model import KernelConfig
from socialnav_lib.methods.table import METHODS
from socialnav_lib.world.sim.world import WorldConfig

PROFILE_NAMES = ("smoke", "default", "paper")


@dataclass(frozen=True)
class Profile:
    """All sizes of one replication run."""

    name: str
    """Profile name, one of :data:`PROFILE_NAMES`."""
    n_runs: int = 5
    """Independent runs (seeds 0..n_runs-1) of every trained thing; the paper uses 5."""
    ablation_runs: int = 3
    """Runs 0..ablation_runs-1 of the GE+CNMP ablations of Table I (``MethodSpec.ablation``;
    at most ``n_runs``): rows beyond the paper, sized to the hour the whole replication may
    take, as the crowd retraining's 3 runs (``CrowdScalingConfig.retrain_runs``)."""
    workers: int = 2
    """Local worker processes for independent jobs (runs x methods)."""
    world: WorldConfig = field(default_factory=WorldConfig)
    """The simulated warehouse of the demonstrations and of Table I (its ``n_max`` = 7
    pedestrian slots is the models' N_max)."""
    demos: DemoConfig = field(default_factory=DemoConfig)
    """Demonstration dataset: 10 per sub-scenario, split 7/1/2 (paper Sec. IV-A)."""
    gfae: GFAEConfig = field(default_factory=lambda: GFAEConfig(max_epochs=50, patience=8))
    """GFAE size and training of the Table II ablation and the main GFAE (sized so the 45
    default trainings take at most 15 min on 2 CPU cores with 2 workers)."""
    gfae_stride: int = 4
    """Every ``gfae_stride``-th control step of a demonstration is a GFAE training/val/test graph
    (steps 0.1 s apart are nearly the same crowd; embeddings z_t are still made for every step).
    4 since the demonstrations end on the goal and hold there (about 390 steps each, was 265 to
    the success circle at stride 3): about as many graphs as before, and the 45 trainings of
    the ablation keep their budget."""
    tsne_points: int = 3000
    """States in the t-SNE figure and its clustering numbers (``gfae_study.TSNEConfig``)."""
    cnmp: CNMPConfig = field(
        default_factory=lambda: CNMPConfig(
            hidden=128, n_targets=10, iterations=5000, eval_every=250, n_val_tasks=256
        )
    )
    """GE+CNMP and its ablations: 5-layer MLPs as the paper, width 128 (paper: about 800K
    parameters, width 256), 10 targets per sample and 5000 iterations (at 3500 the best
    validation step was often the last)."""
    bc: BCConfig = field(default_factory=lambda: BCConfig(hidden=128, epochs=30))
    """BC and GE+BC: 5-layer MLP of width 128, 30 epochs."""
    diffusion: DiffusionConfig = field(
        default_factory=lambda: DiffusionConfig(
            down_dims=(32, 64), step_embed_dim=32, epochs=16, lr=1e-3, lr_warmup_steps=50
        )
    )
    """Diffusion Policy: Chi et al.'s U-Net with FiLM at a CPU size (two levels of 32, 64
    channels; Chi et al.: (256, 512, 1024)), 16 epochs (2000 to 2800 steps by the hold time of
    its demonstrations; at 5 epochs the validation loss was still falling) at a larger learning
    rate (1e-3, warm-up 50 steps; Chi et al.: 1e-4 over hundreds of epochs). The 30 trainings
    of stage ``train_policies`` take about 20 min on 2 idle cores."""
    kernel: KernelConfig = field(default_factory=KernelConfig)
    """The Kernel regression reference: which demonstration steps it keeps (nothing is learnt;
    its bandwidths are picked on validation episodes)."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Simulation protocol of Table I: 10 fresh configurations per sub-scenario, 60 s limit."""
    choices: ChoiceStudyConfig = field(default_factory=ChoiceStudyConfig)
    """The validation study of the choices the paper leaves open: run 0 of each candidate on
    10 validation configurations per sub-scenario (``choices``)."""
    crowd_scaling: CrowdScalingConfig = field(default_factory=CrowdScalingConfig)
    """Navigation against crowd size (issue 14): Table I's models on 4 configurations per
    crowd sub-scenario (N = 8, 10, 12, 20, 30; ``crowd_scaling``), and way (b): 3 runs of the
    GFAEs and policies retrained with N_max = 30 (``crowd_retraining``)."""
    real_world: RealWorldConfig = field(default_factory=RealWorldConfig)
    """Real-world stage (Table III, Fig. 6): windows, GFAE / GE+CNMP / BC sizes, replay limit
    (sized so both datasets x 5 runs take at most 8 min on 2 cores)."""

    def __post_init__(self) -> None:
        for name in ("n_runs", "ablation_runs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"Profile.{name}: expected an integer >= 1, got {value!r}")

    def seeded(self, root: int) -> Profile:
        """This profile under root seed ``root``: the seed ranges of the demonstrations, Table
        I's and the validation configurations shifted to root ``root``'s
        (``seeding.seed_range``; root 0 keeps the base ranges). With the run seeds
        (``seeding.run_seed``) and the crowd ranges, which follow Table I's and the
        demonstrations' root, every stochastic step of a run draws from its root seed."""
        choices_eval = replace(
            self.choices.eval, seed_base=seed_range(self.choices.eval.seed_base, root)
        )
        return replace(
            self,
            demos=replace(self.demos, seed_base=seed_range(self.demos.seed_base, root)),
            eval=replace(self.eval, seed_base=seed_range(self.eval.seed_base, root)),
            choices=replace(self.choices, eval=choices_eval),
        )

    def runs_of(self, method: str) -> int:
        """How many runs (0..k-1) of ``method`` (a key of ``table.METHODS``) are trained and
        evaluated: ``ablation_runs`` (at most ``n_runs``) for an ablation, else ``n_runs``."""
        return min(self.n_runs, self.ablation_runs) if METHODS[method].ablation else self.n_runs

    @property
    def models(self) -> dict[str, Any]:
        """The model config of every method family, by family name (``registry.FAMILIES``):
        what ``training.training_jobs`` trains each method with."""
        return {
            "cnmp": self.cnmp,
            "bc": self.bc,
            "diffusion": self.diffusion,
            "kernel": self.kernel,
        }


def _profiles() -> dict[str, Profile]:
    default = Profile(name="default")
    return {
        "smoke": replace(
            default,
            name="smoke",
            n_runs=2,
            demos=DemoConfig(per_sub_scenario=3, split=(1, 1, 1)),
            gfae=GFAEConfig(hidden=16, decoder_hidden=32, max_epochs=3, patience=2),
            gfae_stride=10,
            tsne_points=1000,
            cnmp=CNMPConfig(hidden=32, iterations=200, eval_every=100, n_val_tasks=64),
            bc=BCConfig(hidden=32, epochs=3),
            diffusion=DiffusionConfig(
                down_dims=(16, 32), step_embed_dim=16, epochs=1, lr_warmup_steps=10
            ),
            eval=EvalConfig(per_sub_scenario=1, latency_calls=3),
            choices=ChoiceStudyConfig(
                runs=(0,), eval=EvalConfig(per_sub_scenario=1, seed_base=VALIDATION_SEED_BASE)
            ),
            crowd_scaling=CrowdScalingConfig(per_sub_scenario=1, retrain_runs=2),
            real_world=smoke_real_world(),
        ),
        "default": default,
        "paper": replace(
            default,
            name="paper",
            gfae=GFAEConfig(hidden=128, decoder_hidden=128, max_epochs=300, patience=20),
            gfae_stride=1,
            cnmp=CNMPConfig(),
            bc=BCConfig(),
            diffusion=DiffusionConfig.paper(),
        ),
    }


def get_profile(name: str, seed: int = 0) -> Profile:
    """The profile called ``name`` under root seed ``seed`` (:meth:`Profile.seeded`);
    ValueError naming the known profiles otherwise."""
    profiles = _profiles()
    if name not in profiles:
        raise ValueError(f"unknown profile {name!r}; expected one of {', '.join(PROFILE_NAMES)}")
    return profiles[name].seeded(seed)
