"""Running the method: the pipeline loop (:mod:`.pipeline`), the run folder with its checkpoint and atomic writes
(:mod:`.checkpoint`), the finished run's outputs (:mod:`.outputs`) and progress bars (:mod:`.progress`)."""
