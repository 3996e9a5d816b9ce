"""What people read: figures (:mod:`.plots`), renders and videos (:mod:`.render`) and the HTML
report (:mod:`.report`).

May import: :mod:`talos_sts.robot`, :mod:`talos_sts.optimize` (its results), config, errors and
io. It draws what the pipeline computed and never runs a pipeline itself.
"""
