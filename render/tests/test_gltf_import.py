"""`asmc export gltf` read back by Blender's own glTF importer (docs/formats.md#gltf-export): every placed
part comes back as an object with asmc's pose (graph.json, z-up, metres) within 1e-6, the wrong part and
the ghost of an error state too. Needs the render venv (render/setup.sh) and $ASMC, the asmc binary."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import numpy as np
from test_render import have_blender

ROOT = Path(__file__).resolve().parents[2]
# The start, a correct state with every part type, an error with its ghost, and the end.
STATES = ["S0", "S4", "E4", "S41"]
# Blender's importer in a process of its own, which prints each mesh object's world matrix. bpy 4.2 as a
# module crashes at interpreter exit once the glTF add-on has run, so the process leaves with os._exit.
IMPORT = """
import json, os, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=sys.argv[1])
out = {o.name: [list(r) for r in o.matrix_world] for o in bpy.data.objects if o.type == "MESH"}
sys.stdout.write(json.dumps(out))
sys.stdout.flush()
os._exit(0)
"""


def blender_import(glb: Path) -> dict[str, np.ndarray]:
    done = subprocess.run([sys.executable, "-c", IMPORT, str(glb)], capture_output=True, text=True, check=True)
    return {name: np.array(m) for name, m in json.loads(done.stdout.splitlines()[-1]).items()}


@unittest.skipUnless(os.environ.get("ASMC"), "set ASMC to the asmc binary")
@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy not installed (run render/setup.sh)")
class GltfImportTest(unittest.TestCase):
    def test_blender_imports_the_states_with_asmc_poses(self):
        asmc = os.environ["ASMC"]
        drawer = ROOT / "examples/drawer/drawer.asm"
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            for args in (
                ["build", str(drawer), "-o", str(tmp / "build"), "--samples", "1", "--no-pictures"],
                ["export", "gltf", str(drawer), "-o", str(tmp / "glb"), "--state", ",".join(STATES)],
            ):
                subprocess.run([asmc, *args], check=True, capture_output=True)
            graph = json.loads((tmp / "build/graph.json").read_text())
            states = {s["id"]: s for s in graph["states"]}
            for sid in STATES:
                objects = blender_import(tmp / "glb" / f"{sid}.glb")
                expected = {p["instance"]: np.array(p["pose"]) for p in states[sid]["parts"]}
                if sid == "E4":
                    # side[0] turned by 180 degrees; its ghost has side[0]'s pose in S2, where the step leads.
                    s2 = {p["instance"]: p["pose"] for p in states["S2"]["parts"]}
                    expected["side[0] (correct pose)"] = np.array(s2["side[0]"])
                self.assertEqual(sorted(objects), sorted(expected), sid)
                for name, pose in expected.items():
                    self.assertLess(np.abs(objects[name] - pose).max(), 1e-6, f"{sid} {name}")


if __name__ == "__main__":
    unittest.main()
