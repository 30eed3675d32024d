"""Loading a 20-link URDF with meshes: arsmc's checked load against Pinocchio's own build.

A synthetic arm of 20 revolute joints, each link with a visual and a collision STL of
about 5000 triangles, is written to a temporary folder. Timed in the same run:

* ``pinocchio model``: ``pin.buildModelFromUrdf`` alone (no checks, no geometry);
* ``arsmc load_robot``: read, check and clean the XML, resolve every mesh, build the
  model (geometry is built only when drawn);
* ``geometry``: building the visual model afterwards (what ``arsmc view`` pays).

The target is load_robot under 1 s; the ratio against Pinocchio's model build is what
this machine's load cannot change much. Run: ``python benchmarks/bench_loading.py``.
"""

from __future__ import annotations

import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from arsmc import load_robot

LINKS = 20
TRIANGLES = 5000


def _stl(path: Path, triangles: int, rng: np.random.Generator) -> None:
    data = np.zeros(triangles, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    data["v"] = rng.uniform(-0.05, 0.05, (triangles, 3, 3))
    path.write_bytes(b"\0" * 80 + np.uint32(triangles).tobytes() + data.tobytes())


def write_arm(folder: Path) -> Path:
    rng = np.random.default_rng(0)
    (folder / "meshes").mkdir()
    parts = ['<robot name="arm20">', '<link name="base"/>']
    parent = "base"
    for i in range(1, LINKS + 1):
        for kind in ("visual", "collision"):
            _stl(folder / "meshes" / f"link{i}_{kind}.stl", TRIANGLES, rng)
        parts.append(
            f'<link name="link{i}"><inertial><origin xyz="0 0 0.05"/><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>'
            f'<visual><geometry><mesh filename="meshes/link{i}_visual.stl"/></geometry></visual>'
            f'<collision><geometry><mesh filename="meshes/link{i}_collision.stl"/></geometry>'
            "</collision></link>"
        )
        axis = "0 0 1" if i % 2 else "0 1 0"
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="link{i}"/><origin xyz="0 0 0.1"/><axis xyz="{axis}"/>'
            '<limit lower="-3" upper="3" effort="50" velocity="3"/></joint>'
        )
        parent = f"link{i}"
    parts.append("</robot>")
    path = folder / "arm20.urdf"
    path.write_text("\n".join(parts))
    return path


def best(function, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = write_arm(Path(folder))
        warnings.simplefilter("ignore")
        model = best(lambda: pin.buildModelFromUrdf(str(path)))
        load = best(lambda: load_robot(path))
        geometry = best(lambda: load_robot(path).visual_model, repeats=2) - load
        print(f"{LINKS} links, {2 * LINKS} STL meshes of {TRIANGLES} triangles")
        print(f"pinocchio model      {1e3 * model:8.1f} ms")
        print(f"arsmc load_robot     {1e3 * load:8.1f} ms  ({load / model:.1f} x Pinocchio's)")
        print(f"visual geometry      {1e3 * geometry:8.1f} ms  (built when drawn)")
        print("target: load_robot < 1000 ms:", "met" if load < 1.0 else "NOT met")


if __name__ == "__main__":
    main()
