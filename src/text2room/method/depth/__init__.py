"""Depth alignment (§3.2): the predicted depth brought onto the rendered depth of the mesh.

- :mod:`.alignment`: least-squares scale and shift (and the registered alternatives), then the harmonic seam
  correction;
- :mod:`._laplace` / :mod:`._laplace_kernels`: the sparse Laplace solve behind the seam correction.

The paper's first stage, a depth-inpainting model conditioned on the known depth, is a depth estimator port
(:mod:`text2room.models.ports`, :mod:`text2room.models.prompt_depth`).
"""
