"""`asmc export gltf` read back by Blender's own glTF importer (docs/formats.md#gltf-export): every placed
part comes back as an object with asmc's pose (graph.json, z-up, metres) within 1e-6, the wrong part and
the ghost of an error state too. Needs the render venv (render/setup.sh) and $ASMC, the asmc binary."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import unittest
from pathlib import Path

import numpy as np
from test_render import have_blender

ROOT = Path(__file__).resolve().parents[2]
# The start, a correct state with every part type, an error with its ghost, and the end.
STATES = ["S0", "S4", "E4", "S41"]


@unittest.skipUnless(os.environ.get("ASMC"), "set ASMC to the asmc binary")
@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy not installed (run render/setup.sh)")
class GltfImportTest(unittest.TestCase):
    def test_blender_imports_the_states_with_asmc_poses(self):
        import bpy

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
                bpy.ops.wm.read_factory_settings(use_empty=True)
                bpy.ops.import_scene.gltf(filepath=str(tmp / "glb" / f"{sid}.glb"))
                objects = {o.name: o for o in bpy.data.objects if o.type == "MESH"}
                parts = states[sid]["parts"]
                expected = {p["instance"]: np.array(p["pose"]) for p in parts}
                if sid == "E4":
                    # side[0] turned by 180 degrees; its ghost has side[0]'s pose in S2, where the step leads.
                    s2 = {p["instance"]: p["pose"] for p in states["S2"]["parts"]}
                    expected["side[0] (correct pose)"] = np.array(s2["side[0]"])
                self.assertEqual(sorted(objects), sorted(expected), sid)
                for name, pose in expected.items():
                    got = np.array([list(row) for row in objects[name].matrix_world])
                    self.assertLess(np.abs(got - pose).max(), 1e-6, f"{sid} {name}")


if __name__ == "__main__":
    unittest.main()
