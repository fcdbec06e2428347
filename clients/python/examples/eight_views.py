"""Learns the artist's hand from the shipped example scene (a mesh, its camera and a sketch
of it), printing the training's progress, then draws eight views of the mesh in that hand,
every 45° around it, as PNG files in the current folder (view-000.png … view-315.png).

    pip install ./clients/python
    ./scripts/run.sh &            # the service, on http://127.0.0.1:8080
    python3 clients/python/examples/eight_views.py

HP_URL: the service (default http://127.0.0.1:8080); HP_API_TOKEN: its token, if it has
one; HP_EXAMPLES: the repository's examples/ folder (default: ./examples, or the one of
the repository this script is in).
"""

import os
from pathlib import Path

from human_perspective import Client


def examples_folder() -> Path:
    if "HP_EXAMPLES" in os.environ:
        return Path(os.environ["HP_EXAMPLES"])
    here = Path("examples")
    return here if here.is_dir() else Path(__file__).resolve().parents[3] / "examples"


examples = examples_folder()
url = os.environ.get("HP_URL", "http://127.0.0.1:8080")
# A quick training (seconds); leave `config` out for the full one (a few minutes).
quick = {"initial": {"iterations": 300}, "augmentation": {"enabled": False}}

with Client(url, token=os.environ.get("HP_API_TOKEN")) as hp:
    scene = examples / "scene.obj", examples / "sketch.svg", examples / "camera.json"
    job = hp.train(*scene, config=quick)
    for event in job.events():  # `progress` whenever it changed, then `end`
        p = event.progress
        loss = "" if p.loss is None else f"loss {p.loss:.6f}"
        print(f"{event.event:<8} {p.status:<9} {p.stage or '':<8} {p.progress:4.0%}  {loss}")
    model = job.model()
    for azimuth in range(0, 360, 45):
        path = model.render("png", azimuth_deg=azimuth).save(f"view-{azimuth:03d}.png")
        print(f"wrote {path}")
