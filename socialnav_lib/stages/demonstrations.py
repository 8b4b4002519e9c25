"""Stage demonstrations (notebook 02): the demonstrations and their quality (paper Sec. IV-A).

The demonstrator (``socialnav_lib.demos.demonstrator``) drives every configuration of the profile's
``demos`` (``dataset.collect_demonstrations``); the dataset under ``layout.demonstrations`` is
reused when its manifest was written by the same generator config (else, or with ``force``, it
is collected anew). Their quality is scored with Table I's metrics (``dataset.quality``).
Writes ``demonstrations_quality.json``, the figure ``demonstrations.png`` (every robot path
over the pedestrians' paths) and one GIF per scenario (``demonstrations_scenario<s>.gif``: the
first demonstration of the scenario with 7 pedestrians).
"""

from __future__ import annotations

from socialnav_lib.core.artefacts import Force
from socialnav_lib.core.layout import Layout
from socialnav_lib.core.results import DemonstrationsQuality
from socialnav_lib.demos import dataset as demo_data
from socialnav_lib.experiments.profiles import Profile
from socialnav_lib.figures.episodes import save_episode_gif
from socialnav_lib.figures.simulation import plot_demonstrations
from socialnav_lib.world.scenarios import SCENARIOS

FIGURE = "demonstrations.png"
"""File name of the figure of every demonstration under ``layout.figures``."""
GIF_N_PEDS = 7
"""Pedestrians of the demonstration animated per scenario."""


def gif_name(scenario: int) -> str:
    """File name under ``layout.figures`` of the GIF of scenario ``scenario``."""
    return f"demonstrations_scenario{int(scenario)}.gif"


def run(
    profile: Profile, layout: Layout, seed: int = 0, force: Force = False
) -> DemonstrationsQuality:
    """Collect (or reuse) the demonstrations of ``profile.demos`` (their seed range is
    ``profile``'s, under root ``seed``), score them, draw them; writes and returns
    ``demonstrations_quality.json``."""
    cfg, world = profile.demos, profile.world
    data_dir = layout.demonstrations
    generator = demo_data.generator_config(cfg, world)
    stored = demo_data.read_manifest(data_dir)
    reuse = not force and stored is not None and stored.get("generator") == generator
    print(
        f"profile {profile.name}: {cfg.per_sub_scenario} demonstrations per sub-scenario, "
        f"split {cfg.split}"
    )
    print(f"{'reusing' if reuse else 'collecting'} {data_dir}")
    if reuse:
        dataset = demo_data.load_dataset(data_dir)
    else:
        dataset = demo_data.collect_demonstrations(cfg, world, workers=profile.workers)
        demo_data.save_dataset(data_dir, dataset)
    print(f"{len(dataset.records)} demonstrations, collected in {dataset.collection_seconds} s")
    print({name: len(getattr(dataset, name)) for name in demo_data.SPLITS})

    quality = demo_data.quality(list(dataset.records), dataset.ending)
    results = DemonstrationsQuality(**quality, collection_seconds=dataset.collection_seconds)
    path = results.write(layout)
    print(f"wrote {path.resolve()}")

    written = plot_demonstrations(world, dataset.records, layout.figure(FIGURE))
    print(f"wrote {written.resolve()}")
    for s in SCENARIOS:
        shown = next(
            (r for r in dataset.records if r.scenario == s and r.n_peds == GIF_N_PEDS), None
        )
        if shown is None:
            raise ValueError(
                f"{data_dir}: no demonstration of scenario {s} with {GIF_N_PEDS} pedestrians "
                "to animate (profile field 'demos.sub_scenarios')"
            )
        gif = save_episode_gif(world, shown, layout.figure(gif_name(s)))
        print(f"wrote {gif.resolve()} (seed {shown.seed}, {gif.stat().st_size / 1e6:.2f} MB)")
    return results
