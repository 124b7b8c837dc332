"""What users open: mesh and frame files (:mod:`.formats`: PLY, JSON, nerfstudio transforms, frame images), the
textured GLB (:mod:`.texture`), the fly-through video (:mod:`.video`), the trajectory preview (:mod:`.preview`) and
the browser viewer (:mod:`.viewer`). The texture bake's numba kernels are in :mod:`._texture_kernels`."""
