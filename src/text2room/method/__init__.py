"""The paper's method (Text2Room §3, Figure 3), one module per stage, in the order a frame passes through them:

- :mod:`.render`: the current mesh rendered from a pose (colour, depth, face ids);
- :mod:`.masks`: what the render leaves unseen or stretched, to inpaint;
- (the inpainter and the depth estimator: :mod:`text2room.models.ports`)
- :mod:`.depth`: the predicted depth aligned to the rendered depth (least squares, the harmonic seam correction);
- :mod:`.structure`: the world-frame priors (floor, walls, ceilings as planes) that correct frames and the mesh;
- :mod:`.fusion`: the frame triangulated, stretched faces filtered, stitched into the mesh (mesh or consensus
  fusion, behind one :class:`~text2room.method.fusion.FusionMethod`);
- :mod:`.adaptive`: the trajectories' poses moved where the mesh blocks them;
- :mod:`.completion`: the completion stage's poses that see the remaining holes (§3.3);
- :mod:`.surface`: Poisson reconstruction and cleanup (the final, watertight surface).

:mod:`text2room.run.pipeline` composes them. Each stage reads its own section of the config. A stage's numba
kernels sit beside it (:mod:`._render_kernels`, :mod:`.fusion._kernels`, :mod:`.depth._laplace_kernels`,
:mod:`._surface_kernels`); what they share (the lock, the compile-once accessor) is :mod:`text2room._numba`.
"""
