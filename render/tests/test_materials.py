"""Parts' materials (docs/formats.md#render-jobs, render/README.md "Materials"): read from the jobs, and drawn
by Blender in the part's colour, with its texture, without changing the object-index pass the labels come from.
Tiny renders: 64x64, one sample. Needs the render venv (render/setup.sh)."""

from __future__ import annotations

import colorsys
import json
import os
import tempfile
import unittest
from pathlib import Path

import numpy as np
from test_render import have_blender, write_stl

from asmc_render.camera import Intrinsics, look_at
from asmc_render.jobs import JobError, Material, parse_scene
from asmc_render.sampling import Light, Lighting

WOOD = Path(__file__).resolve().parents[2] / "examples" / "drawer" / "textures" / "wood.png"


def parse_object(material, build: Path, line: int = 2):
    (build / "meshes").mkdir(exist_ok=True)
    write_stl(build / "meshes" / "a.stl", (0.1, 0.1, 0.1))
    (o,) = parse_scene(scene_line(material), line, build).objects
    return o


def scene_line(material) -> str:
    obj = {"instance": "a", "mesh": "meshes/a.stl", "pose": np.eye(4).tolist(), "role": "assembly"}
    if material is not None:
        obj["material"] = material
    scene = {
        "state": "S0",
        "class": 0,
        "image": {"width": 64, "height": 64},
        "camera": {"K": [[80, 0, 32], [0, 80, 32], [0, 0, 1]], "width": 64, "height": 64},
        "objects": [obj],
        "min_visible_px": 0,
    }
    return json.dumps({"scene": scene})


class MaterialJobTests(unittest.TestCase):
    def setUp(self):
        tmp = tempfile.TemporaryDirectory()
        self.addCleanup(tmp.cleanup)
        self.build = Path(tmp.name)

    def test_a_material_is_read_with_linear_colour_and_resolved_images(self):
        o = parse_object({"colour": "#ff8000", "roughness": 0.25, "texture": "textures/a.png"}, self.build)
        self.assertEqual(o.material.roughness, 0.25)
        self.assertEqual(o.material.texture, self.build / "textures" / "a.png")
        self.assertIsNone(o.material.normal_map)
        np.testing.assert_allclose(o.material.colour, (1.0, 0.2158605, 0.0), atol=1e-6)

    def test_without_a_material_the_renderer_chooses(self):
        self.assertEqual(parse_object(None, self.build).material, Material())

    def test_a_bad_material_names_the_line_and_field(self):
        for material, says in (
            ({"colour": "brown"}, "objects[0].material.colour must be an sRGB colour"),
            ({"roughness": 2}, "objects[0].material.roughness must be 0 to 1"),
            ({"normal_map": "n.tga"}, "objects[0].material.normal_map must be the path of a PNG or JPEG"),
            ("wood", "objects[0].material must be an object"),
        ):
            with self.assertRaises(JobError) as e:
                parse_object(material, self.build, line=7)
            self.assertIn("jobs line 7", str(e.exception))
            self.assertIn(says, str(e.exception))


def render(scene, mesh: Path, look: Material, out: Path) -> tuple[np.ndarray, np.ndarray]:
    """A box's front face seen head-on under white light, drawn as a frame of the reused `scene`:
    (linear RGB, object index) per pixel."""
    scene.begin_frame()
    scene.add_part("a", mesh, np.eye(4), 1, "a", 0.5, look)
    k = Intrinsics(80.0, 80.0, 32.0, 32.0, 64, 64)
    scene.set_camera(k, look_at([0.0, -0.4, 0.0], [0.0, 0.0, 0.0], [0, 0, 1], 0.0), 0.01, 10.0)
    white = (1.0, 1.0, 1.0)
    key = Light(np.array([0.0, -1.0, 0.0]), white, 3.0, 5.0)  # from behind the camera: the face lit evenly
    scene.set_lighting(Lighting(key, Light(np.array([0.0, 0.0, 1.0]), white, 0.0, 30.0), (0.2,) * 3))
    scene.end_frame()
    rgba, index, _ = scene.render(out)
    return rgba.reshape(64, 64, 4)[..., :3], index.reshape(64, 64)


@unittest.skipUnless(have_blender() or os.environ.get("CI"), "bpy/OpenEXR not installed (run render/setup.sh)")
class MaterialRenderTests(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        cls.mesh = Path(cls.tmp.name) / "box.stl"
        write_stl(cls.mesh, (0.2, 0.05, 0.12))
        from asmc_render.blender import Scene

        # One scene for all draws, as the renderer reuses it: each frame's material must replace the last's.
        cls.scene = Scene(width=64, height=64, samples=1, seed=0, threads=1, quiet=True)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def draw(self, name: str, look: Material):
        return render(self.scene, self.mesh, look, Path(self.tmp.name) / f"{name}.exr")

    def test_a_part_renders_in_its_colour(self):
        for hex_colour, hue in (("#c02020", 0.0), ("#2050c0", 0.62)):
            rgb, index = self.draw(hex_colour[1:], Material(colour=srgb(hex_colour), roughness=0.8))
            part = index == 1
            self.assertGreater(part.sum(), 200, "the box fills much of the image")
            h, s, _ = colorsys.rgb_to_hsv(*rgb[part].mean(axis=0))
            self.assertLess(min(abs(h - hue), 1 - abs(h - hue)), 0.05, f"{hex_colour}: hue {h:.3f}")
            self.assertGreater(s, 0.5, f"{hex_colour}: saturation {s:.3f}")

    def test_a_texture_shows_and_leaves_the_labels_alone(self):
        plain_rgb, plain_index = self.draw("plain", Material(colour=srgb("#d6b080"), roughness=0.6))
        wood_rgb, wood_index = self.draw("wood", Material(roughness=0.6, texture=WOOD))
        np.testing.assert_array_equal(plain_index, wood_index)
        part = plain_index == 1
        # The grain lines run across the face: they step the brightness from row to row, far more than the
        # noise of one sample does once a row's pixels are averaged.
        steps = [row_steps(rgb, part) for rgb in (plain_rgb, wood_rgb)]
        self.assertGreater(steps[1], 2 * steps[0], f"plain {steps[0]:.4f}, wood {steps[1]:.4f}")


def row_steps(rgb: np.ndarray, part: np.ndarray) -> float:
    """How much the mean brightness of the part's rows changes from one row to the next."""
    full = part.sum(axis=1) > 10
    rows = (rgb.mean(axis=2) * part).sum(axis=1)[full] / part.sum(axis=1)[full]
    return float(np.diff(rows).std())


def srgb(hex_colour: str) -> tuple[float, float, float]:
    from asmc_render.jobs import srgb_to_linear

    return tuple(srgb_to_linear(int(hex_colour[i : i + 2], 16) / 255) for i in (1, 3, 5))


if __name__ == "__main__":
    unittest.main()
