"""How faithful and how small mesh.glb is, against the run's full-resolution mesh.ply: PSNR over 10 random in-room
views at 256² (the project's renderer, texture sampled vs vertex colours), and the file size ratio. Prints
figures; asserts nothing. Needs a synthetic run (its run.json room and ground_truth.ply place the views).

    python bench/glb_fidelity.py RUN_DIR
"""
import json
import os
import sys

import numpy as np

import text2room
from text2room.evaluate import load_mesh, psnr, random_views_inside, room_sampler
from text2room.exports.texture import read_glb
from text2room.mesh import Mesh
from text2room.method.render import MeshRenderer

run = sys.argv[1]
full = load_mesh(f"{run}/mesh.ply")
g = read_glb(f"{run}/mesh.glb")
room = json.load(open(f"{run}/run.json"))["room"]
views = random_views_inside(room_sampler(room), n=10,
                            intrinsics=text2room.Intrinsics.from_fov(55, 256, 256), seed=0,
                            avoid=load_mesh(f"{run}/ground_truth.ply"))
rt = MeshRenderer(Mesh(g.vertices, np.zeros_like(g.vertices), g.faces), uvs=g.uvs, texture=g.texture)
rf = MeshRenderer(full)
ps = [psnr(a.rgb, b.rgb, mask=~a.mask & ~b.mask) for a, b in ((rf.render(v), rt.render(v)) for v in views)]
print("faces glb", g.n_faces, "full", full.n_faces, "texture", g.texture.shape)
print("PSNR per view", np.round(ps, 1), "mean", round(float(np.mean(ps)), 2), "min", round(float(np.min(ps)), 2))
a, b = os.path.getsize(f"{run}/mesh.glb"), os.path.getsize(f"{run}/mesh.ply")
print(f"size glb {a/1e6:.2f} MB, ply {b/1e6:.2f} MB, ratio {a/b:.3f}")
