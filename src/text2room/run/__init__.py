"""Running the method: the pipeline loop (:mod:`.pipeline`), a run with its folder, checkpoint and outputs
(:mod:`.run`: :class:`~text2room.run.run.Run`; :mod:`.folder`, :mod:`.checkpoint`, :mod:`.outputs`), the model
backends (:mod:`.backends`) and a run's memory estimate (:mod:`.budget`)."""
